//! `aeris-topic`: `list` the topics seen on the domain (`-t`: with their ROS types) like `ros2 topic list`,
//! `echo` one AERIS topic as YAML documents in the style of `ros2 topic echo`, `hz` its rate, `node list`
//! the nodes, and `param list|get` a node's parameters.

use aeris_msgs::contract::CLOCK;
use aeris_msgs::contract::{Publisher, Topic, TopicVisitor};
use aeris_msgs::RosMessage;
use aeris_ros::ros2_client::{Name, NodeEvent, ParameterValue, ServiceMapping, ServiceTypeName};
use aeris_ros::{parse_command_line, qos, RosNode, Shutdown};
use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use futures::StreamExt;
use std::time::{Duration, Instant};

/// `println!` that ends the program quietly when stdout is closed (`aeris-topic echo … | head`), as the
/// `ros2` CLI does, instead of panicking.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($arg)*).is_err() {
            std::process::exit(0);
        }
    }};
}

#[derive(Parser, Debug)]
#[command(
    name = "aeris-topic",
    version,
    about = "List and echo ROS 2 topics of an AERIS fleet (domain from ROS_DOMAIN_ID)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Each node's SROS2 enclave and the DDS topics it may publish (the topic contract's publishers), one
    /// line per node: `ENCLAVE TOPIC...`; launch_scripts/security.sh writes the permissions from it.
    Enclaves {
        #[arg(long, default_value_t = 3)]
        uavs: usize,
    },
    /// Topics seen on the domain by ROS name, like `ros2 topic list` (services' request/reply topics hidden).
    List {
        /// Print each topic's type after its name.
        #[arg(short = 't', long)]
        show_types: bool,
        /// How long to listen for discovery before printing.
        #[arg(long, default_value_t = 2.0)]
        wait_s: f64,
    },
    /// The rate of one topic, like `ros2 topic hz`: once a second, the mean rate and the min / max / standard
    /// deviation of the gaps between messages over the last `--window` messages.
    Hz {
        topic: String,
        #[arg(long, default_value_t = 100)]
        window: usize,
        /// Stop after this many seconds.
        #[arg(long)]
        timeout_s: Option<f64>,
    },
    /// The nodes on the domain, like `ros2 node list`: from the `ros_discovery_info` each participant
    /// publishes (latched), so nodes of any ROS 2 implementation are listed.
    Node {
        #[command(subcommand)]
        action: NodeAction,
    },
    /// A node's parameters through its parameter services, like `ros2 param list|get`.
    Param {
        #[command(subcommand)]
        action: ParamAction,
        /// How long to wait for the node's parameter services.
        #[arg(long, default_value_t = 10.0, global = true)]
        wait_s: f64,
    },
    /// Print the messages of one topic as YAML documents separated by `---`.
    Echo {
        topic: String,
        /// Stop after this many messages.
        #[arg(long)]
        count: Option<usize>,
        /// Stop after this many seconds.
        #[arg(long)]
        timeout_s: Option<f64>,
    },
}

#[derive(Subcommand, Debug)]
enum NodeAction {
    /// Fully qualified names of the nodes seen, sorted, once each (this tool's own node hidden).
    List {
        /// How long to listen for discovery before printing.
        #[arg(long, default_value_t = 2.0)]
        wait_s: f64,
    },
}

#[derive(Subcommand, Debug)]
enum ParamAction {
    /// The names of NODE's parameters (e.g. `/world`, `/uav0/actor`).
    List { node: String },
    /// The value of NODE's parameter NAME.
    Get { node: String, name: String },
}

/// `pkg::msg::dds_::Type_` → `pkg/msg/Type`.
fn ros_type_name(dds: &str) -> String {
    match dds.split("::").collect::<Vec<_>>().as_slice() {
        [pkg, "msg", "dds_", ty] => format!("{pkg}/msg/{}", ty.trim_end_matches('_')),
        _ => dds.to_string(),
    }
}

/// `ros2 topic list` lines from DDS topics (name, DDS type): ROS topics only (`rt/` prefix dropped; `rq/`/`rr/`
/// service topics hidden), sorted, once each; with `show_types` each name is followed by its types.
fn topic_list(dds_topics: impl IntoIterator<Item = (String, String)>, show_types: bool) -> Vec<String> {
    let mut types: std::collections::BTreeMap<String, std::collections::BTreeSet<String>> = Default::default();
    for (dds_name, dds_type) in dds_topics {
        let Some(name) = dds_name.strip_prefix("rt") else { continue };
        let ty = ros_type_name(&dds_type);
        // ros2-client's spinner in every node reads /clock as builtin_interfaces/Time: not a topic of the
        // graph, and it would list /clock twice.
        if name == CLOCK && ty == "builtin_interfaces/msg/Time" {
            continue;
        }
        types.entry(name.to_string()).or_default().insert(ty);
    }
    types
        .into_iter()
        .map(
            |(name, tys)| {
                if show_types {
                    format!("{name} [{}]", tys.into_iter().collect::<Vec<_>>().join(", "))
                } else {
                    name
                }
            },
        )
        .collect()
}

fn main() {
    aeris_ros::init_logging();
    aeris_ros::exit_on_error("aeris-topic", run().map_err(|e| format!("{e:#}")));
}

fn run() -> Result<()> {
    let (cli, ros) = parse_command_line::<Cli>()?;
    if let Command::Enclaves { uavs } = cli.command {
        // The contract alone: no DDS participant.
        for node in Publisher::fleet(uavs) {
            out!("{} {}", node.enclave(), node.dds_topics(uavs).join(" "));
        }
        return Ok(());
    }
    Shutdown::install()?;
    let mut node = RosNode::new("/", &format!("aeris_topic_{}", std::process::id()), &ros)?;
    match cli.command {
        Command::List { show_types, wait_s } => {
            let spinner = node.spinner()?;
            let executor = smol::Executor::new();
            executor.spawn(spinner).detach();
            smol::block_on(executor.run(smol::Timer::after(Duration::from_secs_f64(wait_s))));
            let discovered = node.context.discovered_topics().into_iter().map(|t| (t.name, t.type_name));
            for line in topic_list(discovered, show_types) {
                out!("{line}");
            }
            Ok(())
        }
        Command::Node { action: NodeAction::List { wait_s } } => {
            for name in node_list(&mut node, Duration::from_secs_f64(wait_s))? {
                out!("{name}");
            }
            Ok(())
        }
        Command::Param { action, wait_s } => param(&mut node, action, Duration::from_secs_f64(wait_s)),
        Command::Echo { topic, count, timeout_s } => {
            let timeout = timeout_s.map(Duration::from_secs_f64);
            known_topic(&topic)?.visit(Receive { node: &mut node, name: &topic, count, timeout, what: Receiver::Echo })
        }
        Command::Hz { topic, window, timeout_s } => {
            let timeout = timeout_s.map(Duration::from_secs_f64);
            let what = Receiver::Hz { window: window.max(2), arrivals: Vec::new(), last_report: Instant::now() };
            known_topic(&topic)?.visit(Receive { node: &mut node, name: &topic, count: None, timeout, what })
        }
        // Answered above, before the node.
        Command::Enclaves { .. } => Ok(()),
    }
}

/// Listens to `ros_discovery_info` for `wait` and returns the nodes seen (each participant's latest
/// composition replaces its earlier one, so a node that left in the meantime is not listed).
fn node_list(node: &mut RosNode, wait: Duration) -> Result<Vec<String>> {
    let spinner = node.spinner()?;
    let events = node.node.status_receiver().ok_or_else(|| anyhow::anyhow!("the node has no spinner"))?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    let mut participants = std::collections::BTreeMap::new();
    smol::block_on(executor.run(async {
        let deadline = Instant::now() + wait;
        loop {
            let timer = futures::FutureExt::map(smol::Timer::at(deadline), |_| None);
            match smol::future::or(futures::FutureExt::map(events.recv(), Result::ok), timer).await {
                Some(NodeEvent::ParticipantEntities(info)) => {
                    let names: Vec<String> = info.nodes().iter().map(|n| n.fully_qualified_name()).collect();
                    participants.insert(info.gid(), names);
                }
                Some(NodeEvent::Graph(_)) => {}
                None if Instant::now() >= deadline => break,
                None => {}
            }
        }
    }));
    Ok(node_names(participants.into_values(), &node.node.fully_qualified_name()))
}

/// Sorted, deduplicated node names from each participant's list, without `own`.
fn node_names(per_participant: impl IntoIterator<Item = Vec<String>>, own: &str) -> Vec<String> {
    let names: std::collections::BTreeSet<String> =
        per_participant.into_iter().flatten().filter(|n| n != own).collect();
    names.into_iter().collect()
}

/// The contract topic `topic` names in any fleet namespace (`/fleet_a/uav0/action`), or relative to this
/// node's namespace (`uav0/action`), for its message type.
fn known_topic(topic: &str) -> Result<Topic> {
    let absolute = if topic.starts_with('/') { topic.to_string() } else { format!("/{topic}") };
    Topic::parse_namespaced(&absolute)
        .map(|(_, t)| t)
        .ok_or_else(|| anyhow::anyhow!("`{topic}` is not an AERIS topic (known: {})", aeris_msgs::contract::KNOWN))
}

/// The gaps between consecutive arrivals: (mean rate in Hz, min, max, standard deviation in seconds).
fn rate_stats(arrivals: &[Instant]) -> Option<(f64, f64, f64, f64)> {
    let gaps: Vec<f64> = arrivals.windows(2).map(|w| (w[1] - w[0]).as_secs_f64()).collect();
    if gaps.is_empty() {
        return None;
    }
    let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
    let var = gaps.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / gaps.len() as f64;
    let (min, max) = gaps.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &g| (lo.min(g), hi.max(g)));
    Some((1.0 / mean, min, max, var.sqrt()))
}

/// What to do with each message of a topic.
enum Receiver {
    Echo,
    Hz { window: usize, arrivals: Vec<Instant>, last_report: Instant },
}

impl Receiver {
    fn take<M: serde::Serialize>(&mut self, msg: &M) -> Result<()> {
        match self {
            Receiver::Echo => out!("{}---", serde_yaml::to_string(msg)?),
            Receiver::Hz { window, arrivals, last_report } => {
                arrivals.push(Instant::now());
                if arrivals.len() > *window + 1 {
                    arrivals.remove(0);
                }
                if last_report.elapsed() >= Duration::from_secs(1) {
                    *last_report = Instant::now();
                    if let Some((rate, min, max, std)) = rate_stats(arrivals) {
                        let n = arrivals.len() - 1;
                        out!("average rate: {rate:.3}\n\tmin: {min:.3}s max: {max:.3}s std dev: {std:.5}s window: {n}");
                    }
                }
            }
        }
        Ok(())
    }
}

/// Calls NODE's `list_parameters` or `get_parameters` service.
fn param(node: &mut RosNode, action: ParamAction, wait: Duration) -> Result<()> {
    use aeris_ros::ros2_client::rcl_interfaces::{
        GetParametersRequest, GetParametersResponse, ListParametersRequest, ListParametersResponse,
    };
    let (target, service, type_name) = match &action {
        ParamAction::List { node, .. } => (node.clone(), "list_parameters", "ListParameters"),
        ParamAction::Get { node, .. } => (node.clone(), "get_parameters", "GetParameters"),
    };
    let name = Name::parse(&format!("{}/{service}", target.trim_end_matches('/')))
        .map_err(|e| anyhow::anyhow!("`{target}` is not a node name: {e:?}"))?;
    let qos = aeris_ros::ros2_client::QosProfile::publisher_default()
        .history(aeris_ros::ros2_client::qos::History::KeepLast { depth: 1 });
    let service_type = ServiceTypeName::new("rcl_interfaces", type_name);
    let spinner = node.spinner()?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    macro_rules! call {
        ($req:ty, $resp:ty, $request:expr) => {{
            let client = node
                .node
                .create_client::<$req, $resp>(ServiceMapping::Enhanced, &name, &service_type, qos.clone(), qos.clone())
                .map_err(|e| anyhow::anyhow!("parameter client for {target}: {e:?}"))?;
            smol::block_on(executor.run(async {
                let found = smol::future::or(
                    async {
                        client.wait_for_service(&node.node).await;
                        true
                    },
                    async {
                        smol::Timer::after(wait).await;
                        false
                    },
                );
                if !found.await {
                    bail!("node `{target}` answers no {service} service within {wait:?} (is it running?)");
                }
                let call = smol::future::or(async { Some(client.async_call_service($request).await) }, async {
                    smol::Timer::after(wait).await;
                    None
                });
                match call.await {
                    Some(Ok(response)) => Ok(response),
                    Some(Err(e)) => bail!("{service} on {target} failed: {e:?}"),
                    None => bail!("{service} on {target}: no answer within {wait:?}"),
                }
            }))?
        }};
    }
    match action {
        ParamAction::List { .. } => {
            let request = ListParametersRequest { prefixes: Vec::new(), depth: 0 };
            let response: ListParametersResponse = call!(ListParametersRequest, ListParametersResponse, request);
            let mut names = response.result.names;
            names.sort();
            for n in names {
                out!("  {n}");
            }
        }
        ParamAction::Get { name: parameter, .. } => {
            let request = GetParametersRequest { names: vec![parameter.clone()] };
            let response: GetParametersResponse = call!(GetParametersRequest, GetParametersResponse, request);
            let Some(raw) = response.values.into_iter().next() else {
                bail!("{target} returned no value for `{parameter}`")
            };
            match ParameterValue::from(raw) {
                ParameterValue::NotSet => bail!("parameter `{parameter}` of {target} is not set (or not declared)"),
                ParameterValue::Boolean(b) => out!("Boolean value is: {b}"),
                ParameterValue::Integer(i) => out!("Integer value is: {i}"),
                ParameterValue::Double(d) => out!("Double value is: {d}"),
                ParameterValue::String(t) => out!("String value is: {t}"),
                other => out!("{other:?}"),
            }
        }
    }
    Ok(())
}

struct Receive<'a> {
    node: &'a mut RosNode,
    /// The topic as the user named it (resolved in this node's namespace).
    name: &'a str,
    count: Option<usize>,
    timeout: Option<Duration>,
    what: Receiver,
}

impl TopicVisitor for Receive<'_> {
    type Output = Result<()>;
    fn visit<M: RosMessage + 'static>(self, _: Topic) -> Result<()> {
        receive::<M>(self.node, self.name, self.count, self.timeout, self.what)
    }
}

fn receive<M: RosMessage + 'static>(
    node: &mut RosNode,
    topic: &str,
    count: Option<usize>,
    timeout: Option<Duration>,
    mut what: Receiver,
) -> Result<()> {
    // A volatile reader matches both volatile and latched writers.
    let sub = node.subscription::<M>(topic, qos::reliable_volatile())?;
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
                    what.take(&msg)?;
                    seen += 1;
                }
                Some(Some(Err(e))) => eprintln!("undecodable {}: {e:?}", M::type_name()),
            }
        }
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_stats_are_those_of_the_gaps() {
        let t0 = Instant::now();
        let at = |ms: u64| t0 + Duration::from_millis(ms);
        let (rate, min, max, std) = rate_stats(&[at(0), at(100), at(300), at(400)]).unwrap();
        assert!(
            (rate - 7.5).abs() < 1e-9 && (min - 0.1).abs() < 1e-9 && (max - 0.2).abs() < 1e-9,
            "{rate} {min} {max}"
        );
        assert!((std - (0.02f64 / 9.0).sqrt()).abs() < 1e-9, "{std}");
        assert_eq!(rate_stats(&[t0]), None);
    }

    #[test]
    fn node_list_is_sorted_once_each_without_this_tool() {
        let seen = [
            vec!["/world".to_string()],
            vec!["/uav1/actor".to_string(), "/aeris_topic_7".to_string()],
            vec!["/uav0/actor".to_string(), "/world".to_string()],
        ];
        assert_eq!(node_names(seen, "/aeris_topic_7"), ["/uav0/actor", "/uav1/actor", "/world"]);
    }

    #[test]
    fn topic_list_prints_ros_names_like_ros2_topic_list() {
        let dds = [
            ("rt/uav0/action", "aeris_msgs::msg::dds_::UavAction_"),
            ("rq/world/list_parametersRequest", "rcl_interfaces::srv::dds_::ListParameters_Request_"),
            ("rr/world/list_parametersReply", "rcl_interfaces::srv::dds_::ListParameters_Response_"),
            ("rt/clock", "rosgraph_msgs::msg::dds_::Clock_"),
            ("rt/clock", "builtin_interfaces::msg::dds_::Time_"),
            ("rt/uav0/action", "aeris_msgs::msg::dds_::UavAction_"),
            ("ros_discovery_info", "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"),
        ]
        .map(|(n, t)| (n.to_string(), t.to_string()));
        assert_eq!(topic_list(dds.clone(), false), ["/clock", "/uav0/action"]);
        assert_eq!(
            topic_list(dds, true),
            ["/clock [rosgraph_msgs/msg/Clock]", "/uav0/action [aeris_msgs/msg/UavAction]"]
        );
    }
}
