//! `recorder`: subscribes to the fleet's topics and writes a ROS 2 Jazzy rosbag2 bag (MCAP storage).
//! Chunks are closed and handed to the OS every 50 messages or 50 ms, so SIGKILL loses at most that (the
//! bag then lacks its summary and metadata.yaml, and the reader's salvage mode recovers the rest); SIGINT or
//! SIGTERM finishes the bag (summary, metadata.yaml) and exits 0.

use aeris_bag::{topic_spec, BagWriter, TopicId, WriterOptions};
use aeris_msgs::contract::{Topic, TopicVisitor};
use aeris_msgs::{to_cdr, RosMessage};
use aeris_ros::ros2_client::qos::{Durability, History};
use aeris_ros::ros2_client::Subscription;
use aeris_ros::{parse_command_line, qos, RosNode, Shutdown};
use anyhow::{Context, Result};
use clap::Parser;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(name = "recorder", version, about = "AERIS recorder node: the fleet's topics into a rosbag2 MCAP bag")]
struct Flags {
    /// The bag folder to create (must not exist, or be empty).
    #[arg(long, short)]
    out: PathBuf,
    /// Record exactly these topics (comma-separated).
    #[arg(long, value_delimiter = ',')]
    topics: Vec<String>,
    /// Record the AERIS topics seen on the domain whose name matches this regex (default: all of them).
    #[arg(long)]
    regex: Option<String>,
    /// Subscribe to the topics of an N-UAV fleet at once, before discovery sees them.
    #[arg(long)]
    uavs: Option<usize>,
    /// Also record /world/markers (visualization_msgs/MarkerArray) for RViz2/Foxglove replay; discovery
    /// leaves it out otherwise.
    #[arg(long)]
    markers: bool,
    /// zstd chunk compression.
    #[arg(long)]
    compress: bool,
    /// Start a new storage file every this many MB.
    #[arg(long)]
    split_mb: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long)]
    duration_s: Option<f64>,
}

trait Recorded {
    fn topic(&self) -> &str;
    /// Writes every message waiting on the subscription; returns how many.
    fn drain(&self, bag: &mut BagWriter) -> Result<usize>;
}

struct Recording<M: RosMessage + 'static> {
    topic: String,
    sub: Subscription<M>,
    id: TopicId,
}

impl<M: RosMessage + 'static> Recorded for Recording<M> {
    fn topic(&self) -> &str {
        &self.topic
    }

    fn drain(&self, bag: &mut BagWriter) -> Result<usize> {
        let mut n = 0;
        while let Ok(Some((msg, info))) = self.sub.take() {
            let now =
                std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
            let received = info.received_timestamp().map_or(now, |t| t.to_nanos().max(0) as u64);
            let published = info.source_timestamp().map_or(received, |t| t.to_nanos().max(0) as u64);
            bag.write(self.id, received, published, &to_cdr(&msg)?)?;
            n += 1;
        }
        Ok(n)
    }
}

/// The recorder's readers keep a deep queue so bursts are not overwritten before they are written.
const RECORD_QOS: aeris_ros::ros2_client::QosProfile =
    qos::reliable_volatile().durability(Durability::Volatile).history(History::KeepLast { depth: 1000 });

/// On SIGINT/SIGTERM the recorder keeps taking samples until none arrived for `SHUTDOWN_QUIET`, for at most
/// `SHUTDOWN_DRAIN_MAX`.
const SHUTDOWN_QUIET: Duration = Duration::from_millis(300);
const SHUTDOWN_DRAIN_MAX: Duration = Duration::from_secs(3);

fn subscribe(node: &mut RosNode, bag: &mut BagWriter, topic: &str) -> Result<Option<Box<dyn Recorded>>> {
    let Some(topic) = Topic::parse(topic) else { return Ok(None) };
    struct Subscribe<'a> {
        node: &'a mut RosNode,
        id: TopicId,
    }
    impl TopicVisitor for Subscribe<'_> {
        type Output = Result<Box<dyn Recorded>>;
        fn visit<M: RosMessage + 'static>(self, topic: Topic) -> Self::Output {
            let name = topic.name();
            let sub = self.node.subscription::<M>(&name, RECORD_QOS)?;
            Ok(Box::new(Recording::<M> { topic: name, sub, id: self.id }))
        }
    }
    let id = bag.add_topic(topic_spec(topic))?;
    Ok(Some(topic.visit(Subscribe { node, id })?))
}

fn main() {
    aeris_ros::init_logging();
    aeris_ros::exit_on_error("recorder", run().map_err(|e| format!("{e:#}")));
}

fn run() -> Result<()> {
    let (flags, ros) = parse_command_line::<Flags>()?;
    let filter = flags.regex.as_deref().map(regex::Regex::new).transpose().context("bad --regex")?;
    Shutdown::install()?;
    let mut node = RosNode::new("/", "recorder", &ros)?;
    let options = WriterOptions {
        compress: flags.compress,
        split_bytes: flags.split_mb.map(|mb| mb * 1_000_000),
        flush_every: 50,
        flush_interval: Duration::from_millis(50),
    };
    let mut bag = BagWriter::create(&flags.out, options)?;
    let mut wanted: Vec<String> = flags.topics.clone();
    if let Some(m) = flags.uavs {
        wanted.extend(Topic::fleet(m).into_iter().map(Topic::name));
    }
    if flags.markers {
        wanted.push(Topic::Markers.name());
    }
    let mut recorded: Vec<Box<dyn Recorded>> = Vec::new();
    for t in &wanted {
        match subscribe(&mut node, &mut bag, t)? {
            Some(r) => recorded.push(r),
            None => anyhow::bail!("`{t}` is not an AERIS topic (known: {})", aeris_msgs::contract::KNOWN),
        }
    }
    let discover = flags.topics.is_empty();
    let spinner = node.spinner()?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    tracing::info!("recording into {}", flags.out.display());
    let started = Instant::now();
    let mut total = 0usize;
    let mut last_discovery = Instant::now() - Duration::from_secs(1);
    smol::block_on(executor.run(async {
        loop {
            let mut n = 0;
            for r in &recorded {
                n += r.drain(&mut bag)?;
            }
            total += n;
            bag.tick()?;
            if Shutdown::requested() || flags.duration_s.is_some_and(|d| started.elapsed().as_secs_f64() >= d) {
                // Samples of the publishers' last moments may still be in flight or in the socket: take
                // what arrives until the domain has been quiet for a while, then stop.
                let mut quiet_since = Instant::now();
                let give_up = Instant::now() + SHUTDOWN_DRAIN_MAX;
                while quiet_since.elapsed() < SHUTDOWN_QUIET && Instant::now() < give_up {
                    let mut late = 0;
                    for r in &recorded {
                        late += r.drain(&mut bag)?;
                    }
                    if late > 0 {
                        total += late;
                        quiet_since = Instant::now();
                    }
                    smol::Timer::after(Duration::from_millis(5)).await;
                }
                return Ok::<(), anyhow::Error>(());
            }
            if discover && last_discovery.elapsed() >= Duration::from_millis(200) {
                last_discovery = Instant::now();
                let mut seen: Vec<String> = node
                    .context
                    .discovered_topics()
                    .into_iter()
                    .filter_map(|t| t.name.strip_prefix("rt").map(String::from))
                    .collect();
                seen.sort();
                seen.dedup();
                for t in seen {
                    // The scene markers are most of a bag's bytes and no training input: only on request.
                    let unwanted_markers = Topic::parse(&t) == Some(Topic::Markers) && !flags.markers;
                    if unwanted_markers
                        || recorded.iter().any(|r| r.topic() == t)
                        || !filter.as_ref().is_none_or(|f| f.is_match(&t))
                    {
                        continue;
                    }
                    if let Some(r) = subscribe(&mut node, &mut bag, &t)? {
                        tracing::info!("recording {t}");
                        recorded.push(r);
                    }
                }
            }
            if n == 0 {
                smol::Timer::after(Duration::from_millis(1)).await;
            }
        }
    }))?;
    let meta = bag.finish()?;
    tracing::info!("bag {} finished: {} messages", flags.out.display(), meta.rosbag2_bagfile_information.message_count);
    drop(recorded);
    drop(node);
    Ok(())
}
