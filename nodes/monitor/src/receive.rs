//! What `echo` and `hz` share: an AERIS topic named as the user named it, subscribed with its message
//! type, each message handed to the subcommand's [`Sink`] until a count, a timeout or Ctrl-C.

use aeris_msgs::contract::{Topic, TopicVisitor, KNOWN};
use aeris_msgs::RosMessage;
use aeris_ros::{qos, RosNode, Shutdown};
use anyhow::{bail, Result};
use futures::StreamExt;
use std::time::{Duration, Instant};

/// What a subcommand does with each message of the topic.
pub trait Sink {
    fn take<M: serde::Serialize>(&mut self, msg: &M) -> Result<()>;
}

/// The contract topic `topic` names in any fleet namespace (`/fleet_a/uav0/action`), or relative to this
/// node's namespace (`uav0/action`); else the AERIS topic whose message type the graph advertises for that
/// name (a remapped or replayed topic), waiting up to `wait` for discovery, as ros2 learns a topic's type.
pub fn topic_of(node: &RosNode, topic: &str, wait: Duration) -> Result<Topic> {
    let absolute = if topic.starts_with('/') { topic.to_string() } else { format!("/{topic}") };
    if let Some((_, known)) = Topic::parse_namespaced(&absolute) {
        return Ok(known);
    }
    let dds_name = format!("rt{absolute}");
    let deadline = Instant::now() + wait;
    let advertised = loop {
        match node.context.discovered_topics().into_iter().find(|t| t.name == dds_name) {
            Some(t) => break crate::list::ros_type_name(&t.type_name),
            None if Instant::now() >= deadline => bail!(
                "`{topic}` is not an AERIS topic, and the graph advertised no topic of that name within {:.0?} \
                 (AERIS topics: {KNOWN}; /rosout, /parameter_events)",
                wait
            ),
            None => std::thread::sleep(Duration::from_millis(100)),
        }
    };
    Topic::of_type(&advertised).ok_or_else(|| {
        anyhow::anyhow!(
            "`{topic}` carries {advertised}, which aeris-topic cannot decode (it decodes the AERIS types, and \
             rcl_interfaces' Log and ParameterEvent on /rosout and /parameter_events)"
        )
    })
}

/// Subscribes to one AERIS topic with its message type and hands each message to a [`Sink`].
pub struct Receive<'a, S> {
    pub node: &'a mut RosNode,
    /// The topic as the user named it (resolved in this node's namespace).
    pub name: &'a str,
    pub count: Option<usize>,
    pub timeout: Option<Duration>,
    pub sink: S,
}

impl<S: Sink> TopicVisitor for Receive<'_, S> {
    type Output = Result<()>;
    fn visit<M: RosMessage + 'static>(self, _: Topic) -> Result<()> {
        receive::<M, S>(self.node, self.name, self.count, self.timeout, self.sink)
    }
}

fn receive<M: RosMessage + 'static, S: Sink>(
    node: &mut RosNode,
    topic: &str,
    count: Option<usize>,
    timeout: Option<Duration>,
    sink: S,
) -> Result<()> {
    // A volatile reader matches both volatile and latched writers.
    let sub = node.subscription::<M>(topic, qos::reliable_volatile())?;
    drain(node, sub, &M::type_name(), count, timeout, sink)
}

/// `/rosout` (`rcl_interfaces/msg/Log`, which every node with rosout on publishes): read transient-local,
/// as `ros2 topic echo` matches the writers' durability, so each node's latest record arrives too.
pub fn receive_rosout<S: Sink>(
    node: &mut RosNode,
    count: Option<usize>,
    timeout: Option<Duration>,
    sink: S,
) -> Result<()> {
    let topic = node.context.get_rosout_topic();
    let qos = qos::profile(aeris_msgs::contract::TopicQos::latched());
    let sub = node.node.create_subscription::<aeris_ros::ros2_client::Log>(&topic, Some(qos))?;
    drain(node, sub, "rcl_interfaces/msg/Log", count, timeout, sink)
}

/// `/parameter_events` as `rcl_interfaces/msg/ParameterEvent`, with ros2's field names (ros2-client's own
/// type names the value's fields `ptype`, `int_value`, ...): the same bytes, so `ros2 topic echo`'s output.
pub mod parameter_event {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct ParameterEvent {
        pub stamp: aeris_msgs::Time,
        pub node: String,
        pub new_parameters: Vec<Parameter>,
        pub changed_parameters: Vec<Parameter>,
        pub deleted_parameters: Vec<Parameter>,
    }

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct Parameter {
        pub name: String,
        pub value: ParameterValue,
    }

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct ParameterValue {
        #[serde(rename = "type")]
        pub kind: u8,
        pub bool_value: bool,
        pub integer_value: i64,
        pub double_value: f64,
        pub string_value: String,
        pub byte_array_value: Vec<u8>,
        pub bool_array_value: Vec<bool>,
        pub integer_array_value: Vec<i64>,
        pub double_array_value: Vec<f64>,
        pub string_array_value: Vec<String>,
    }
}

/// `/parameter_events`, which a node publishes when one of its parameters is set (reliable, volatile).
pub fn receive_parameter_events<S: Sink>(
    node: &mut RosNode,
    count: Option<usize>,
    timeout: Option<Duration>,
    sink: S,
) -> Result<()> {
    let topic = node.context.get_parameter_events_topic();
    let sub =
        node.node.create_subscription::<parameter_event::ParameterEvent>(&topic, Some(qos::reliable_volatile()))?;
    drain(node, sub, "rcl_interfaces/msg/ParameterEvent", count, timeout, sink)
}

/// Hands each message of `sub` to `sink` until a count, a timeout or Ctrl-C.
fn drain<M: serde::Serialize + serde::de::DeserializeOwned + 'static, S: Sink>(
    node: &mut RosNode,
    sub: aeris_ros::ros2_client::Subscription<M>,
    type_name: &str,
    count: Option<usize>,
    timeout: Option<Duration>,
    mut sink: S,
) -> Result<()> {
    let spinner = node.spinner()?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    let started = Instant::now();
    smol::block_on(executor.run(async {
        let mut stream = std::pin::pin!(sub.async_stream());
        let mut seen = 0;
        // `echo` may watch a fleet for hours.
        let mut release_memory = aeris_ros::memory::ReleaseEvery::new(Duration::from_secs(1));
        loop {
            release_memory.tick();
            if count.is_some_and(|c| seen >= c) || Shutdown::requested() {
                return Ok(());
            }
            let left = timeout.map(|t| t.saturating_sub(started.elapsed()));
            if left == Some(Duration::ZERO) {
                return Ok(());
            }
            let wait = left.unwrap_or(Duration::from_millis(200)).min(Duration::from_millis(200));
            let next = smol::future::or(async { Some(stream.next().await) }, async {
                smol::Timer::after(wait).await;
                None
            });
            match next.await {
                None => continue,
                Some(None) => return Ok(()),
                Some(Some(Ok((msg, _)))) => {
                    sink.take(&msg)?;
                    seen += 1;
                }
                Some(Some(Err(e))) => eprintln!("undecodable {type_name}: {e:?}"),
            }
        }
    }))
}
