//! Every node's parameters for the app's Parameters panel (the `parameters` capability), named as
//! `foxglove_bridge` names them, `NODE.PARAMETER` (`/world.horizon`). They are read once from each node's
//! parameter services when `ros_discovery_info` first names the node: the AERIS nodes' parameters are
//! read-only, so they do not change while a node runs. A client's set changes nothing and is answered with
//! the values as they are.

use aeris_ros::param_client::ParameterClient;
use aeris_ros::ros2_client::ParameterValue as RosValue;
use foxglove::websocket::{AnyClient, GetParametersResponder, Parameter, ParameterHandler, SetParametersResponder};
use std::collections::BTreeMap;
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

/// How many parameters one `get_parameters` call asks for.
const NAMES_PER_CALL: usize = 8;

/// The parameters read so far, by their Foxglove name.
#[derive(Default)]
pub struct NodeParameters {
    values: Mutex<BTreeMap<String, Parameter>>,
}

impl NodeParameters {
    fn lock(&self) -> MutexGuard<'_, BTreeMap<String, Parameter>> {
        self.values.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    /// The parameters named (all of them for no name), those known.
    fn named(&self, names: &[String]) -> Vec<Parameter> {
        let values = self.lock();
        match names {
            [] => values.values().cloned().collect(),
            names => names.iter().filter_map(|n| values.get(n).cloned()).collect(),
        }
    }

    /// Reads `client`'s node's parameters (a few tries: its services may not be matched yet).
    pub async fn fetch(&self, client: ParameterClient) -> Result<usize, aeris_ros::RosError> {
        let wait = Duration::from_secs(3);
        let mut tries = 0;
        let names = loop {
            tries += 1;
            match client.names(wait).await {
                Ok(names) => break names,
                Err(e) if tries >= 5 => return Err(e),
                Err(_) => {}
            }
        };
        // A few names a call: one reply of every value of a node (the world's are many) was not answered.
        let mut read: Vec<Parameter> = Vec::with_capacity(names.len());
        for chunk in names.chunks(NAMES_PER_CALL) {
            let values = client.values(chunk.to_vec(), wait).await?;
            let named = chunk.iter().zip(values);
            read.extend(
                named.filter_map(|(name, value)| foxglove_parameter(&format!("{}.{name}", client.target()), value)),
            );
        }
        let count = read.len();
        self.lock().extend(read.into_iter().map(|p| (p.name.clone(), p)));
        Ok(count)
    }
}

/// A ROS 2 parameter value as the Foxglove protocol carries it (None: not set).
pub fn foxglove_parameter(name: &str, value: RosValue) -> Option<Parameter> {
    use foxglove::websocket::ParameterValue as Value;
    // Arrays of booleans and strings have no constructor of their own: an untyped array.
    let array = |values: Vec<Value>| Parameter { name: name.into(), r#type: None, value: Some(Value::Array(values)) };
    Some(match value {
        RosValue::NotSet => return None,
        RosValue::Boolean(b) => Parameter::bool(name, b),
        RosValue::Integer(i) => Parameter::integer(name, i),
        RosValue::Double(d) => Parameter::float64(name, d),
        RosValue::String(s) => Parameter::string(name, s),
        RosValue::ByteArray(bytes) => Parameter::byte_array(name, &bytes),
        RosValue::IntegerArray(v) => Parameter::integer_array(name, v),
        RosValue::DoubleArray(v) => Parameter::float64_array(name, v),
        RosValue::BooleanArray(v) => array(v.into_iter().map(Value::Bool).collect()),
        RosValue::StringArray(v) => array(v.into_iter().map(Value::String).collect()),
    })
}

impl ParameterHandler for NodeParameters {
    fn get(&self, _: AnyClient, names: Vec<String>, _: Option<String>, responder: GetParametersResponder) {
        responder.respond(self.named(&names));
    }

    fn set(&self, _: AnyClient, parameters: Vec<Parameter>, _: Option<String>, responder: SetParametersResponder) {
        let names: Vec<String> = parameters.into_iter().map(|p| p.name).collect();
        tracing::warn!("a client tried to set {names:?}: the nodes' parameters are read-only");
        responder.respond(self.named(&names));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foxglove::websocket::ParameterValue as Value;

    #[test]
    fn ros_values_become_the_protocols_and_unset_ones_are_left_out() {
        let horizon = foxglove_parameter("/world.horizon", RosValue::Integer(200)).unwrap();
        assert_eq!((horizon.name.as_str(), horizon.value), ("/world.horizon", Some(Value::Integer(200))));
        let gain = foxglove_parameter("/world.gain", RosValue::Double(1.5)).unwrap();
        assert_eq!(gain.value, Some(Value::Float64(1.5)));
        let flags = foxglove_parameter("/x.flags", RosValue::BooleanArray(vec![true, false])).unwrap();
        assert_eq!(flags.value, Some(Value::Array(vec![Value::Bool(true), Value::Bool(false)])));
        assert!(foxglove_parameter("/x.unset", RosValue::NotSet).is_none());
    }
}
