//! A client of another node's parameter services (`rcl_interfaces`' `list_parameters` and
//! `get_parameters`), as `ros2 param` calls them: `aeris-topic param` and the Foxglove bridge use it.

use crate::RosError;
use ros2_client::rcl_interfaces::{
    GetParametersRequest, GetParametersResponse, ListParametersRequest, ListParametersResponse,
};
use ros2_client::{Client, Name, Node, ParameterValue, ServiceMapping, ServiceTypeName};
use std::future::Future;
use std::time::Duration;

/// The parameter services of one node (`/world`, `/uav0/actor`, ...).
pub struct ParameterClient {
    target: String,
    list: Client<ListParametersRequest, ListParametersResponse>,
    get: Client<GetParametersRequest, GetParametersResponse>,
}

/// `future`'s output, or None once `wait` passed.
async fn within<T>(wait: Duration, future: impl Future<Output = T>) -> Option<T> {
    smol::future::or(async { Some(future.await) }, async {
        smol::Timer::after(wait).await;
        None
    })
    .await
}

impl ParameterClient {
    pub fn new(node: &mut Node, target: &str) -> Result<Self, RosError> {
        let target = target.trim_end_matches('/').to_string();
        let qos =
            ros2_client::QosProfile::publisher_default().history(ros2_client::qos::History::KeepLast { depth: 1 });
        let service = |name: &str| {
            Name::parse(&format!("{target}/{name}"))
                .map_err(|e| RosError::Name { name: target.clone(), reason: format!("not a node name: {e:?}") })
        };
        let dds = |e| RosError::Dds(format!("parameter client for {target}: {e:?}"));
        let list_type = ServiceTypeName::new("rcl_interfaces", "ListParameters");
        let get_type = ServiceTypeName::new("rcl_interfaces", "GetParameters");
        let enhanced = ServiceMapping::Enhanced;
        let list = node.create_client(enhanced, &service("list_parameters")?, &list_type, qos.clone(), qos.clone());
        let get = node.create_client(enhanced, &service("get_parameters")?, &get_type, qos.clone(), qos);
        Ok(ParameterClient { list: list.map_err(dds)?, get: get.map_err(dds)?, target })
    }

    pub fn target(&self) -> &str {
        &self.target
    }

    /// Whether the node's parameter services are matched within `wait` (needs `node`'s spinner running).
    pub async fn wait_for_services(&self, node: &Node, wait: Duration) -> bool {
        within(wait, async {
            self.list.wait_for_service(node).await;
            self.get.wait_for_service(node).await;
        })
        .await
        .is_some()
    }

    /// The names of every parameter the node has.
    pub async fn names(&self, wait: Duration) -> Result<Vec<String>, RosError> {
        let request = ListParametersRequest { prefixes: Vec::new(), depth: 0 };
        let response = self.answer("list_parameters", wait, self.list.async_call_service(request)).await?;
        Ok(response.result.names)
    }

    /// The values of `names`, in their order (`ParameterValue::NotSet` for one the node does not have).
    pub async fn values(&self, names: Vec<String>, wait: Duration) -> Result<Vec<ParameterValue>, RosError> {
        let request = GetParametersRequest { names };
        let response = self.answer("get_parameters", wait, self.get.async_call_service(request)).await?;
        Ok(response.values.into_iter().map(ParameterValue::from).collect())
    }

    async fn answer<T, E: std::fmt::Debug>(
        &self,
        service: &str,
        wait: Duration,
        call: impl Future<Output = Result<T, E>>,
    ) -> Result<T, RosError> {
        match within(wait, call).await {
            Some(Ok(response)) => Ok(response),
            Some(Err(e)) => Err(RosError::Dds(format!("{service} on {} failed: {e:?}", self.target))),
            None => Err(RosError::Dds(format!("{service} on {}: no answer within {wait:?}", self.target))),
        }
    }
}
