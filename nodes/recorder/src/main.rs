//! `recorder`: subscribes to the fleet's topics and writes a ROS 2 Jazzy rosbag2 bag (MCAP storage).
//! Chunks are closed and handed to the OS every 50 messages or 50 ms, so SIGKILL loses at most that (the
//! bag then lacks its summary and metadata.yaml, and the reader's salvage mode recovers the rest); SIGINT or
//! SIGTERM finishes the bag (summary, metadata.yaml) and exits 0.

use aeris_bag::{topic_spec, BagWriter, TopicId, WriterOptions};
use aeris_msgs::contract::{self, Topic};
use aeris_ros::tap::{contract_tap_qos, drain, tap, StatusTally, Tap, TAP_QOS};
use aeris_ros::{parse_command_line, RateLimitedLog, RosNode, Shutdown};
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
    /// Also record /world/markers and, on road scenes, /world/roads (visualization_msgs/MarkerArray) for
    /// RViz2/Foxglove replay; discovery leaves them out otherwise.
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

/// A topic being recorded: its reader and its bag channel.
struct Recorded {
    tap: Box<dyn Tap>,
    id: TopicId,
}

impl Recorded {
    /// Writes every sample waiting into the bag and the tally; returns how many.
    fn drain(&self, bag: &mut BagWriter, tally: &mut StatusTally, log: &mut RateLimitedLog) -> Result<usize> {
        Ok(drain(self.tap.as_ref(), tally, log, |s| bag.write(self.id, s.received_ns, s.published_ns, &s.cdr))?)
    }
}

/// On SIGINT/SIGTERM the recorder keeps taking samples until none arrived for `SHUTDOWN_QUIET`, for at most
/// `SHUTDOWN_DRAIN_MAX`.
const SHUTDOWN_QUIET: Duration = Duration::from_millis(300);
const SHUTDOWN_DRAIN_MAX: Duration = Duration::from_secs(3);

/// A recorder that runs for hours gives its freed heap back this often (`aeris_ros::memory`).
const RELEASE_MEMORY_EVERY: Duration = Duration::from_secs(1);

/// Starts recording `topic` (in the recorder's namespace) into `bag`.
fn subscribe(node: &mut RosNode, bag: &mut BagWriter, tally: &mut StatusTally, topic: Topic) -> Result<Recorded> {
    // The street graph is published once: a recorder that starts after it still takes it, as a latched
    // topic; every other topic is recorded as it is published while the recorder runs.
    let qos = if topic == Topic::Roads { contract_tap_qos(topic) } else { TAP_QOS };
    let tap = tap(node, topic, qos)?;
    let id = bag.add_topic(topic_spec(topic, tap.topic()))?;
    tally.recording(tap.topic());
    Ok(Recorded { tap, id })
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
        flush_every: aeris_bag::writer::RECORDER_FLUSH_EVERY,
        flush_interval: aeris_bag::writer::RECORDER_FLUSH_INTERVAL,
    };
    let mut bag = BagWriter::create(&flags.out, options)?;
    let mut wanted: Vec<Topic> = Vec::new();
    for t in &flags.topics {
        let known = node.contract_topic(t);
        wanted.push(known.with_context(|| format!("`{t}` is not an AERIS topic (known: {})", contract::KNOWN))?);
    }
    if let Some(m) = flags.uavs {
        wanted.extend(Topic::fleet(m));
    }
    if flags.markers {
        wanted.extend([Topic::Markers, Topic::Roads]);
    }
    let mut tally = StatusTally::new(&mut node, &flags.out.display().to_string())?;
    let mut recorded: Vec<Recorded> = Vec::new();
    for topic in wanted {
        recorded.push(subscribe(&mut node, &mut bag, &mut tally, topic)?);
    }
    let discover = flags.topics.is_empty();
    let mut log = RateLimitedLog::new(Duration::from_secs(2));
    let spinner = node.spinner()?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    tracing::info!("recording into {}", flags.out.display());
    let started = Instant::now();
    let mut total = 0usize;
    let mut last_discovery = Instant::now() - Duration::from_secs(1);
    let mut release_memory = aeris_ros::memory::ReleaseEvery::new(RELEASE_MEMORY_EVERY);
    smol::block_on(executor.run(async {
        loop {
            let mut n = 0;
            for r in &recorded {
                n += r.drain(&mut bag, &mut tally, &mut log)?;
            }
            total += n;
            bag.tick()?;
            tally.tick();
            release_memory.tick();
            if Shutdown::requested() || flags.duration_s.is_some_and(|d| started.elapsed().as_secs_f64() >= d) {
                // Samples of the publishers' last moments may still be in flight or in the socket: take
                // what arrives until the domain has been quiet for a while, then stop.
                let mut quiet_since = Instant::now();
                let give_up = Instant::now() + SHUTDOWN_DRAIN_MAX;
                while quiet_since.elapsed() < SHUTDOWN_QUIET && Instant::now() < give_up {
                    let mut late = 0;
                    for r in &recorded {
                        late += r.drain(&mut bag, &mut tally, &mut log)?;
                    }
                    tally.tick();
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
                for (t, topic) in node.discovered_contract_topics() {
                    // The scene markers are most of a bag's bytes and no training input: only on request.
                    // A recording node's status is about the bag, not in it.
                    let unwanted = match topic {
                        Topic::Markers | Topic::Roads => !flags.markers,
                        Topic::RecorderStatus => true,
                        _ => false,
                    };
                    if unwanted
                        || recorded.iter().any(|r| r.tap.topic() == t)
                        || !filter.as_ref().is_none_or(|f| f.is_match(&t))
                    {
                        continue;
                    }
                    recorded.push(subscribe(&mut node, &mut bag, &mut tally, topic)?);
                    tracing::info!("recording {t}");
                }
            }
            if n == 0 {
                smol::Timer::after(Duration::from_millis(1)).await;
            }
        }
    }))?;
    let meta = bag.finish()?;
    tally.finish();
    tracing::info!("bag {} finished: {} messages", flags.out.display(), meta.rosbag2_bagfile_information.message_count);
    drop(recorded);
    drop(node);
    Ok(())
}
