//! `aeris-bridge`: the fleet's topics, live, in the Foxglove app, for a team without a ROS install.
//!
//! It subscribes to the contract topics of its namespace over DDS, as the recorder does, and serves them
//! with the official Foxglove SDK's WebSocket server (the Foxglove WebSocket protocol v1, which the SDK
//! negotiates as `foxglove.sdk.v1`, formerly `foxglove.websocket.v1`): one channel per topic,
//! `cdr` messages with the `ros2msg` schema text the bag writer embeds, so the app decodes a live fleet as
//! it decodes a recorded bag. What a ROS 2 user of `foxglove_bridge` expects holds here too:
//! - a client that subscribes to a latched topic (transient local: observations, episode summaries,
//!   recorder status) gets its last sample at once, as a late-joining ROS 2 reader would;
//! - the SDK gives every client its own bounded queue and drops the oldest messages when a client is too
//!   slow, and the bridge is a process of its own, so a slow or vanished client cannot slow the lockstep;
//! - a client sending garbage gets an error status and one log line; the others are not affected;
//! - the server offers the `time` capability and sends the fleet's `/clock` (simulated time, 1 s a slot)
//!   as the server time, as `foxglove_bridge` does with `use_sim_time`: the app's timeline follows the
//!   simulation, and every message's log time is the simulated time it was bridged at (before the first
//!   `/clock`, its publication time);
//! - the server offers the `connectionGraph` capability: the app's topic graph shows which nodes publish
//!   and subscribe to each topic and provide each service (see [`graph`]);
//! - and the `parameters` capability: every node's parameters, read-only (see [`parameters`]).

mod graph;
mod parameters;

use aeris_bag::topic_spec;
use aeris_msgs::contract::{Durability, Topic};
use aeris_ros::ros2_client::builtin_topics::ros_discovery;
use aeris_ros::ros2_client::dds::rustdds::TopicKind;
use aeris_ros::ros2_client::entities_info::ParticipantEntitiesInfo;
use aeris_ros::ros2_client::{Gid, Subscription};
use aeris_ros::tap::{contract_tap_qos, tap, Tap};
use aeris_ros::{parse_command_line, RateLimitedLog, RosNode, Shutdown};
use anyhow::{Context as _, Result};
use clap::Parser;
use foxglove::websocket::{Capability, ChannelView, Client, ServerListener};
use foxglove::{
    ChannelBuilder, ChannelId, Context, PartialMetadata, RawChannel, Schema, WebSocketServer, WebSocketServerHandle,
};
use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    name = "aeris-bridge",
    version,
    about = "AERIS Foxglove bridge: the fleet's topics over the Foxglove WebSocket protocol"
)]
struct Flags {
    /// The address to listen on (`0.0.0.0`: every interface, as foxglove_bridge does).
    #[arg(long, default_value = "0.0.0.0")]
    address: String,
    /// The WebSocket port (0: any free port; the one taken is printed).
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// Subscribe to the topics of an N-UAV fleet at once, before discovery sees them.
    #[arg(long)]
    uavs: Option<usize>,
    /// Messages queued per client before its oldest are dropped.
    #[arg(long, default_value_t = 1024)]
    backlog: usize,
}

/// Each latched topic's last sample, by channel, so a client that subscribes late gets it at once.
#[derive(Default)]
struct LatchedSamples {
    last: Mutex<HashMap<ChannelId, Latched>>,
}

struct Latched {
    channel: Arc<RawChannel>,
    cdr: Vec<u8>,
    log_time: u64,
}

impl LatchedSamples {
    /// The lock also orders a new sample against a subscription's replay: a client gets the last sample
    /// before any newer one.
    fn lock(&self) -> MutexGuard<'_, HashMap<ChannelId, Latched>> {
        self.last.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

impl ServerListener for LatchedSamples {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if let Some(latched) = self.lock().get(&channel.id()) {
            let meta = PartialMetadata { log_time: Some(latched.log_time) };
            latched.channel.log_with_meta_to_sink(&latched.cdr, meta, client.sink_id());
        }
    }

    fn on_client_connect(&self) {
        tracing::info!("a client connected");
    }

    fn on_client_disconnect(&self) {
        tracing::info!("a client disconnected");
    }
}

/// The fleet's simulated time as `/clock` last said, sent to the clients as the server time.
struct SimClock<'a> {
    server: &'a WebSocketServerHandle,
    now_ns: Option<u64>,
}

impl SimClock<'_> {
    fn tick(&mut self, cdr: &[u8]) -> Result<(), aeris_msgs::MsgError> {
        let clock: aeris_msgs::Clock = aeris_msgs::from_cdr(cdr)?;
        // The world's clock starts at 0 and only grows; a negative second is a foreign publisher's garbage.
        let ns = u64::try_from(clock.clock.sec).unwrap_or(0) * 1_000_000_000 + u64::from(clock.clock.nanosec);
        self.now_ns = Some(ns);
        self.server.broadcast_time(ns);
        Ok(())
    }
}

/// A topic being served: its DDS reader and its Foxglove channel.
struct Bridged {
    tap: Box<dyn Tap>,
    channel: Arc<RawChannel>,
    latched: bool,
    is_clock: bool,
}

impl Bridged {
    fn new(node: &mut RosNode, context: &Arc<Context>, topic: Topic) -> Result<Bridged> {
        // A latched topic is read transient local, so a bridge started after the world still gets it.
        let latched = topic.qos().durability == Durability::TransientLocal;
        let tap = tap(node, topic, contract_tap_qos(topic))?;
        let spec = topic_spec(topic, tap.topic());
        let schema = Schema::new(spec.type_name, "ros2msg", spec.schema_text.into_bytes());
        let channel = ChannelBuilder::new(tap.topic())
            .message_encoding("cdr")
            .schema(schema)
            .context(context)
            .build_raw()
            .with_context(|| format!("a Foxglove channel for {}", tap.topic()))?;
        Ok(Bridged { tap, channel, latched, is_clock: topic == Topic::Clock })
    }

    /// Forwards every sample waiting; returns how many.
    fn forward(&self, latched: &LatchedSamples, clock: &mut SimClock, log: &mut RateLimitedLog) -> usize {
        let mut n = 0;
        loop {
            match self.tap.take() {
                Ok(Some(sample)) => {
                    if self.is_clock {
                        if let Err(e) = clock.tick(&sample.cdr) {
                            log.warn(|| format!("undecodable {}: {e}", self.tap.topic()));
                        }
                    }
                    let log_time = clock.now_ns.unwrap_or(sample.published_ns);
                    let meta = PartialMetadata { log_time: Some(log_time) };
                    if self.latched {
                        let mut last = latched.lock();
                        self.channel.log_with_meta(&sample.cdr, meta);
                        let entry = Latched { channel: self.channel.clone(), cdr: sample.cdr, log_time };
                        last.insert(self.channel.id(), entry);
                    } else {
                        self.channel.log_with_meta(&sample.cdr, meta);
                    }
                    n += 1;
                }
                Ok(None) => return n,
                Err(e) => log.warn(|| e),
            }
        }
    }
}

/// A reader of `ros_discovery_info` (transient local: every participant's latest composition arrives),
/// which names the nodes of each participant. Read here rather than from the spinner's node events, which
/// are dropped when their small queue is full.
fn ros_discovery_reader(node: &mut RosNode) -> Result<Subscription<ParticipantEntitiesInfo>> {
    let qos = ros_discovery::QOS_SUB.clone();
    let topic = node
        .context
        .domain_participant()
        .create_topic(
            ros_discovery::TOPIC_NAME.to_string(),
            ros_discovery::TYPE_NAME.to_string(),
            &qos,
            TopicKind::NoKey,
        )
        .map_err(|e| anyhow::anyhow!("the ros_discovery_info topic: {e:?}"))?;
    node.node.create_subscription(&topic, None).map_err(|e| anyhow::anyhow!("a ros_discovery_info reader: {e:?}"))
}

/// Reads a node's parameters into `into`, saying how it went in one line.
async fn read_parameters(into: Arc<parameters::NodeParameters>, client: aeris_ros::param_client::ParameterClient) {
    let node = client.target().to_string();
    match into.fetch(client).await {
        Ok(count) => tracing::info!("serving {count} parameters of {node}"),
        Err(e) => tracing::warn!("the parameters of {node} not read: {e}"),
    }
}

/// Sends the connection graph of what discovery knows now, when it changed.
fn publish_graph(node: &RosNode, graph: &mut graph::Graph, server: &WebSocketServerHandle, log: &mut RateLimitedLog) {
    let participant = node.context.domain_participant();
    let writers: Vec<(String, Gid)> = participant
        .discovered_writers()
        .into_iter()
        .map(|w| (w.publication_topic_data.topic_name().clone(), Gid::from(w.writer_proxy.remote_writer_guid)))
        .collect();
    let readers: Vec<(String, Gid)> = participant
        .discovered_readers()
        .into_iter()
        .map(|r| (r.subscription_topic_data.topic_name().clone(), Gid::from(r.reader_proxy.remote_reader_guid)))
        .collect();
    if let Some(changed) = graph.changed(graph.snapshot(&writers, &readers)) {
        if let Err(e) = server.publish_connection_graph(changed) {
            log.warn(|| format!("connection graph: {e}"));
        }
    }
}

fn main() {
    aeris_ros::init_logging();
    aeris_ros::exit_on_error("aeris-bridge", run().map_err(|e| format!("{e:#}")));
}

fn run() -> Result<()> {
    let (flags, ros) = parse_command_line::<Flags>()?;
    Shutdown::install()?;
    let context = Context::new();
    let latched = Arc::new(LatchedSamples::default());
    let node_parameters = Arc::new(parameters::NodeParameters::default());
    let server = WebSocketServer::new()
        .name("aeris-bridge")
        .bind(flags.address.clone(), flags.port)
        .message_backlog_size(flags.backlog)
        .capabilities([Capability::Time, Capability::ConnectionGraph, Capability::Parameters])
        .parameter_handler(node_parameters.clone())
        .listener(latched.clone())
        .context(&context)
        .start_blocking()
        .with_context(|| format!("cannot serve on {}:{}", flags.address, flags.port))?;
    // The line a user (and the tests) read to know where to connect.
    tracing::info!("serving ws://{}:{} (Foxglove WebSocket protocol, foxglove.sdk.v1)", flags.address, server.port());
    let mut node = RosNode::new("/", "foxglove_bridge", &ros)?;
    let mut bridged: Vec<Bridged> = Vec::new();
    for topic in flags.uavs.map(Topic::fleet).unwrap_or_default() {
        bridged.push(Bridged::new(&mut node, &context, topic)?);
    }
    let mut log = RateLimitedLog::new(Duration::from_secs(2));
    let discovery_info = ros_discovery_reader(&mut node)?;
    let mut graph = graph::Graph::default();
    let mut asked = std::collections::HashSet::from([node.fully_qualified_name()]);
    let spinner = node.spinner()?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    let mut last_discovery = Instant::now() - Duration::from_secs(1);
    let mut clock = SimClock { server: &server, now_ns: None };
    smol::block_on(executor.run(async {
        while !Shutdown::requested() {
            let n: usize = bridged.iter().map(|b| b.forward(&latched, &mut clock, &mut log)).sum();
            if last_discovery.elapsed() >= Duration::from_millis(200) {
                last_discovery = Instant::now();
                for (name, topic) in node.discovered_contract_topics() {
                    if !bridged.iter().any(|b| b.tap.topic() == name) {
                        bridged.push(Bridged::new(&mut node, &context, topic)?);
                        tracing::info!("serving {name}");
                    }
                }
                while let Ok(Some((info, _))) = discovery_info.take() {
                    graph.on_participant(&info);
                    for name in info.nodes().iter().map(|n| n.fully_qualified_name()) {
                        if asked.insert(name.clone()) {
                            let client = aeris_ros::param_client::ParameterClient::new(&mut node.node, &name)?;
                            executor.spawn(read_parameters(node_parameters.clone(), client)).detach();
                        }
                    }
                }
                publish_graph(&node, &mut graph, &server, &mut log);
            }
            if n == 0 {
                smol::Timer::after(Duration::from_millis(1)).await;
            }
        }
        Ok::<(), anyhow::Error>(())
    }))?;
    server.stop().wait_blocking();
    Ok(())
}
