//! ROS 2 plumbing shared by the AERIS nodes, on ros2-client (real DDS, no ROS install): the command-line and
//! parameter conventions, the topic and QoS contract of docs/ros2.md "The ROS 2 graph", node start-up with the domain
//! id from `ROS_DOMAIN_ID`, and clean shutdown on SIGINT/SIGTERM.

pub mod args;
pub mod logging;
pub mod memory;
pub mod param_client;
pub mod params;
pub mod tap;

pub use args::{split_ros_args, RosArgs};
pub use logging::init_logging;
pub use ros2_client;

use aeris_msgs::contract::Topic;
use aeris_msgs::RosMessage;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, RosoutRaw,
    Subscription,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;
use std::time::Duration;

/// The process's own flags (parsed by clap, `--help` included) and its `--ros-args`.
pub fn parse_command_line<F: clap::Parser>() -> Result<(F, RosArgs), args::ArgsError> {
    let mut argv = std::env::args();
    let program = argv.next().unwrap_or_default();
    let (own, ros) = args::split_ros_args(argv)?;
    logging::apply_log_levels(&ros.log_levels)?;
    Ok((F::parse_from(std::iter::once(program).chain(own)), ros))
}

#[derive(Debug, thiserror::Error)]
pub enum RosError {
    #[error("ROS_DOMAIN_ID `{0}` is not a domain id (0 to 232)")]
    DomainId(String),
    #[error("bad ROS name `{name}`: {reason}")]
    Name { name: String, reason: String },
    #[error("DDS: {0}")]
    Dds(String),
    #[error("cannot install the SIGINT/SIGTERM handler: {0}")]
    Signal(String),
    #[error("DDS Security: {0}")]
    Security(String),
    #[error("parameters: {0}")]
    Params(String),
}

/// DDS Security the SROS2 way: `ROS_SECURITY_ENABLE=true` turns it on, `ROS_SECURITY_KEYSTORE` is the
/// keystore (`launch_scripts/security.sh` makes one), the node's enclave is `--ros-args --enclave E` or
/// `ROS_SECURITY_ENCLAVE_OVERRIDE`, else its fully qualified name, and its files are in
/// `KEYSTORE/enclaves/E`. `ROS_SECURITY_STRATEGY=Enforce` refuses to start without them; the default,
/// Permissive, warns and runs unsecured, as ROS 2 does.
pub mod security {
    use super::RosError;
    use std::path::PathBuf;

    /// The enclave's directory when security is on and its files exist; `None` when security is off.
    pub fn enclave_dir(enclave: &str) -> Result<Option<PathBuf>, RosError> {
        let on = std::env::var("ROS_SECURITY_ENABLE").is_ok_and(|v| v.eq_ignore_ascii_case("true"));
        if !on {
            return Ok(None);
        }
        let enforce = std::env::var("ROS_SECURITY_STRATEGY").is_ok_and(|v| v.eq_ignore_ascii_case("enforce"));
        let enclave = std::env::var("ROS_SECURITY_ENCLAVE_OVERRIDE").unwrap_or_else(|_| enclave.to_string());
        let problem = match std::env::var("ROS_SECURITY_KEYSTORE") {
            Err(_) => "ROS_SECURITY_ENABLE=true but ROS_SECURITY_KEYSTORE is not set".to_string(),
            Ok(keystore) => {
                let dir = PathBuf::from(keystore).join("enclaves").join(enclave.trim_start_matches('/'));
                const FILES: [&str; 6] = [
                    "identity_ca.cert.pem",
                    "cert.pem",
                    "key.pem",
                    "permissions_ca.cert.pem",
                    "governance.p7s",
                    "permissions.p7s",
                ];
                match FILES.iter().find(|f| !dir.join(f).is_file()) {
                    None => return Ok(Some(dir)),
                    Some(f) => format!("enclave {enclave}: {} is missing", dir.join(f).display()),
                }
            }
        };
        if enforce {
            return Err(RosError::Security(problem));
        }
        tracing::warn!("{problem}: running WITHOUT DDS Security (ROS_SECURITY_STRATEGY=Enforce refuses instead)");
        Ok(None)
    }
}

/// The domain from `ROS_DOMAIN_ID` (0 when unset), as every ROS 2 node reads it.
pub fn domain_id_from_env() -> Result<u16, RosError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => s.trim().parse::<u16>().ok().filter(|d| *d <= 232).ok_or(RosError::DomainId(s)),
    }
}

/// The ros2-client QoS of the AERIS topics ([`aeris_msgs::contract`]): reliable (a full writer waits up to
/// 100 ms), keep-last, volatile or transient-local as the contract says.
pub mod qos {
    use super::*;
    use aeris_msgs::contract::{self, Topic, TopicQos};

    pub const fn profile(q: TopicQos) -> QosProfile {
        let durability = match q.durability {
            contract::Durability::Volatile => Durability::Volatile,
            contract::Durability::TransientLocal => Durability::TransientLocal,
        };
        QosProfile::publisher_default()
            .reliability_reliable(WhenFull::Wait(Duration::from_millis(100)))
            .durability(durability)
            .history(History::KeepLast { depth: q.depth })
    }

    pub const fn reliable_volatile() -> QosProfile {
        profile(TopicQos::volatile())
    }

    pub const OBSERVATION: QosProfile = profile(Topic::Observation(0).qos());
    pub const ACTION: QosProfile = profile(Topic::Action(0).qos());
    pub const STATE: QosProfile = profile(Topic::State.qos());
    pub const EPISODE: QosProfile = profile(Topic::Episode.qos());
    /// `/clock`: ROS 2 publishes it best-effort-compatible; reliable readers and writers both match this.
    pub const CLOCK: QosProfile = profile(Topic::Clock.qos());
    /// `/world/markers`: what RViz2's MarkerArray display subscribes with by default.
    pub const MARKERS: QosProfile = profile(Topic::Markers.qos());
    pub const TRAINER_PROGRESS: QosProfile = profile(Topic::TrainerProgress.qos());
    pub const RECORDER_STATUS: QosProfile = profile(Topic::RecorderStatus.qos());
}

/// Namespaces of the contract's topics.
pub mod topics {
    /// The UAV index of a namespace like `/uav3`.
    pub fn uav_of_namespace(ns: &str) -> Option<usize> {
        ns.trim_end_matches('/').rsplit('/').next()?.strip_prefix("uav")?.parse().ok()
    }
}

/// A ROS 2 node on its own DDS participant in the domain of `ROS_DOMAIN_ID`.
pub struct RosNode {
    pub context: Context,
    pub node: Node,
    pub namespace: String,
    pub name: String,
    remaps: RosArgs,
}

impl RosNode {
    /// `namespace`/`name` unless the `--ros-args` remap them (`__ns`, `__node`), declaring no parameters.
    pub fn new(default_namespace: &str, default_name: &str, ros: &RosArgs) -> Result<RosNode, RosError> {
        RosNode::with_parameters(default_namespace, default_name, ros, &())
    }

    /// A node that declares every setting of `settings` as a read-only ROS parameter
    /// ([`params::ros_parameters`]), so `ros2 param list|get` (and `aeris-topic param`) answer through the
    /// standard parameter services. Read-only because a node applies its settings once, at start; a set
    /// request is refused with that reason. (ros2-client's describe service has no descriptions.)
    pub fn with_parameters<P: serde::Serialize>(
        default_namespace: &str,
        default_name: &str,
        ros: &RosArgs,
        settings: &P,
    ) -> Result<RosNode, RosError> {
        let namespace = ros.namespace.clone().unwrap_or_else(|| default_namespace.to_string());
        let name = ros.node_name.clone().unwrap_or_else(|| default_name.to_string());
        let domain = domain_id_from_env()?;
        let mut options = ContextOptions::new().domain_id(domain);
        let enclave = ros.enclave.clone().unwrap_or_else(|| ros.fully_qualified_name(&namespace, &name));
        if let Some(dir) = security::enclave_dir(&enclave)? {
            tracing::info!("DDS Security on: enclave {enclave} ({})", dir.display());
            options = options.enable_security(&dir, String::new());
        }
        let context = Context::with_options(options).map_err(|e| RosError::Dds(format!("{e:?}")))?;
        let node_name = NodeName::new(&namespace, &name)
            .map_err(|e| RosError::Name { name: format!("{namespace}/{name}"), reason: format!("{e:?}") })?;
        let rosout = ros.rosout.unwrap_or(true);
        let mut options = NodeOptions::new().enable_rosout(rosout);
        let declared = params::ros_parameters(settings).map_err(|e| RosError::Params(e.to_string()))?;
        let declared: Vec<_> = declared.into_iter().filter(|p| !p.name.is_empty()).collect();
        let values: std::collections::HashMap<String, ros2_client::ParameterValue> =
            declared.iter().map(|p| (p.name.clone(), p.value.clone())).collect();
        for p in declared {
            options = options.declare_parameter(&p.name, p.value);
        }
        // The validator also sees the declarations: their own value passes, any other is refused.
        let options =
            options.parameter_validator(Box::new(move |name: &str, value: &ros2_client::ParameterValue| match values
                .get(name)
            {
                Some(declared) if declared != value => {
                    Err(format!("parameter `{name}` is read-only: the node applies its settings at start; restart it"))
                }
                _ => Ok(()),
            }));
        let node = context.new_node(node_name, options).map_err(|e| RosError::Dds(format!("{e:?}")))?;
        if rosout {
            // rcl's logger name: the fully qualified node name with dots, without the leading one.
            let logger = ros.fully_qualified_name(&namespace, &name).trim_start_matches('/').replace('/', ".");
            logging::publish_rosout(node.logging_handle().rosout_writer(), logger);
        }
        Ok(RosNode { context, node, namespace, name, remaps: ros.clone() })
    }

    /// `/ns/name`, the key of this node's section in a params file.
    pub fn fully_qualified_name(&self) -> String {
        self.remaps.fully_qualified_name(&self.namespace, &self.name)
    }

    /// The fully qualified name of a contract topic for this node: the contract's names are relative, so a
    /// world (or recorder, player, monitor) in namespace `/fleet_a` uses `/fleet_a/world/state`.
    pub fn topic_name(&self, topic: Topic) -> String {
        self.resolve_topic(&topic.relative_name())
    }

    /// The contract topic `name` is in this node's namespace (a relative name is taken as in it).
    pub fn contract_topic(&self, name: &str) -> Option<Topic> {
        match name.strip_prefix('/') {
            Some(_) => Topic::parse_in(&self.namespace, name),
            None => Topic::parse(&format!("/{name}")),
        }
    }

    /// The contract topics of this node's namespace that discovery has seen so far, by fully qualified
    /// name, sorted and without repeats (DDS names carry ROS 2's `rt` prefix; other topics are left out).
    pub fn discovered_contract_topics(&self) -> Vec<(String, Topic)> {
        let mut seen: Vec<String> = self
            .context
            .discovered_topics()
            .into_iter()
            .filter_map(|t| t.name.strip_prefix("rt").map(String::from))
            .collect();
        seen.sort();
        seen.dedup();
        seen.into_iter().filter_map(|name| self.contract_topic(&name).map(|topic| (name, topic))).collect()
    }

    /// Resolves a topic (relative names live in the node's namespace), then applies `-r` remaps.
    pub fn resolve_topic(&self, topic: &str) -> String {
        let absolute = if topic.starts_with('/') {
            topic.to_string()
        } else {
            format!("{}/{}", self.namespace.trim_end_matches('/'), topic)
        };
        self.remaps.remap(&absolute)
    }

    fn topic<M: RosMessage>(
        &mut self,
        topic: &str,
        qos: &QosProfile,
    ) -> Result<ros2_client::dds::rustdds::Topic, RosError> {
        let resolved = self.resolve_topic(topic);
        let name =
            Name::parse(&resolved).map_err(|e| RosError::Name { name: resolved.clone(), reason: format!("{e:?}") })?;
        self.node
            .create_topic(&name, MessageTypeName::new(M::PACKAGE, M::NAME), qos)
            .map_err(|e| RosError::Dds(format!("topic {resolved}: {e:?}")))
    }

    pub fn publisher<M: RosMessage>(&mut self, topic: &str, qos: QosProfile) -> Result<Publisher<M>, RosError> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node.create_publisher(&t, Some(qos)).map_err(|e| RosError::Dds(format!("publisher {topic}: {e:?}")))
    }

    pub fn subscription<M: RosMessage + 'static>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>, RosError> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node.create_subscription(&t, Some(qos)).map_err(|e| RosError::Dds(format!("subscription {topic}: {e:?}")))
    }

    /// A subscription on `M`'s topic that yields a message that does not decode as [`Decoded::Undecodable`]
    /// with its sample info, instead of an error without it: a node that must say who sent what (the
    /// world's ledger) can name the publisher and sample of every message it got, garbage included.
    pub fn lenient_subscription<M: RosMessage + 'static>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Subscription<Decoded<M>>, RosError> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node.create_subscription(&t, Some(qos)).map_err(|e| RosError::Dds(format!("subscription {topic}: {e:?}")))
    }

    /// The spinner future; it must run (for discovery) while the node is used.
    pub fn spinner(&mut self) -> Result<impl std::future::Future<Output = ()> + Send + use<>, RosError> {
        let spinner = self.node.spinner().map_err(|e| RosError::Dds(format!("spinner: {e:?}")))?;
        Ok(async move {
            if let Err(e) = spinner.spin().await {
                tracing::warn!("spinner stopped: {e:?}");
            }
        })
    }
}

impl Drop for RosNode {
    fn drop(&mut self) {
        // The rosout writer must not outlive the participant it belongs to.
        logging::stop_rosout();
    }
}

/// A message as it came off the wire: decoded, or the reason its payload is not an `M`.
#[derive(Debug, Clone, PartialEq)]
pub enum Decoded<M> {
    Message(M),
    Undecodable(String),
}

impl<'de, M: serde::Deserialize<'de>> serde::Deserialize<'de> for Decoded<M> {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        // The failure becomes a value, so the reader still hands over the sample's info (its publisher).
        Ok(match M::deserialize(deserializer) {
            Ok(message) => Decoded::Message(message),
            Err(e) => Decoded::Undecodable(e.to_string()),
        })
    }
}

/// Set by SIGINT/SIGTERM; nodes finish the slot in hand, drop their participant (so peers see them
/// leave) and exit.
pub struct Shutdown;

static SHUTDOWN: AtomicBool = AtomicBool::new(false);
static SHUTDOWN_SIGNAL: OnceLock<(smol::channel::Sender<()>, smol::channel::Receiver<()>)> = OnceLock::new();

impl Shutdown {
    pub fn install() -> Result<(), RosError> {
        let (tx, _) = SHUTDOWN_SIGNAL.get_or_init(|| smol::channel::bounded(1));
        let tx = tx.clone();
        ctrlc::set_handler(move || {
            SHUTDOWN.store(true, Ordering::SeqCst);
            let _ = tx.try_send(());
        })
        .map_err(|e| RosError::Signal(e.to_string()))
    }

    pub fn requested() -> bool {
        SHUTDOWN.load(Ordering::SeqCst)
    }

    /// Resolves when a shutdown signal arrives (never, if no handler was installed).
    pub async fn wait() {
        if Self::requested() {
            return;
        }
        let (_, rx) = SHUTDOWN_SIGNAL.get_or_init(|| smol::channel::bounded(1));
        let _ = rx.recv().await;
    }
}

/// Ends the process the way a command-line tool should: on error, one line naming the problem (with its
/// causes) on stderr and exit status 1; no backtrace, no panic.
pub fn exit_on_error<E: std::fmt::Display>(program: &str, result: Result<(), E>) {
    if let Err(e) = result {
        eprintln!("{program}: error: {e}");
        std::process::exit(1);
    }
}

/// Logs at most once per `every` for one kind of event, counting what it skipped (bad input must not flood
/// the log).
pub struct RateLimitedLog {
    every: Duration,
    last: Option<std::time::Instant>,
    suppressed: u64,
}

impl RateLimitedLog {
    pub fn new(every: Duration) -> Self {
        RateLimitedLog { every, last: None, suppressed: 0 }
    }

    pub fn warn(&mut self, message: impl FnOnce() -> String) {
        let now = std::time::Instant::now();
        if self.last.is_some_and(|t| now.duration_since(t) < self.every) {
            self.suppressed += 1;
            return;
        }
        let skipped = std::mem::take(&mut self.suppressed);
        if skipped > 0 {
            tracing::warn!("{} ({skipped} similar messages suppressed)", message());
        } else {
            tracing::warn!("{}", message());
        }
        self.last = Some(now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_payload_that_does_not_decode_is_a_value_naming_why() {
        use ros2_client::dds::rustdds::cdr_encoding;
        let action =
            aeris_msgs::UavAction { episode: 2, slot: 9, uav_id: 1, action: vec![0.5; 6], ..Default::default() };
        let body = &aeris_msgs::to_cdr(&action).unwrap()[4..];
        let decoded: Decoded<aeris_msgs::UavAction> =
            cdr_encoding::from_bytes::<_, byteorder::LittleEndian>(body).unwrap().0;
        assert_eq!(decoded, Decoded::Message(action));
        let garbage: Decoded<aeris_msgs::UavAction> =
            cdr_encoding::from_bytes::<_, byteorder::LittleEndian>(&[3, 0, 0, 0, 0xff, 0xff, 0xff]).unwrap().0;
        assert!(matches!(garbage, Decoded::Undecodable(ref why) if !why.is_empty()), "{garbage:?}");
    }

    #[test]
    fn uav_index_from_namespace() {
        assert_eq!(topics::uav_of_namespace("/uav3"), Some(3));
        assert_eq!(topics::uav_of_namespace("/fleet/uav12/"), Some(12));
        assert_eq!(topics::uav_of_namespace("/world"), None);
    }
}
