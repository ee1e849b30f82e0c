//! `player`: replays a rosbag2 MCAP bag onto its topics, like `ros2 bag play`: each topic with the QoS its
//! recorder offered (from metadata.yaml), in log-time order at a rate factor (`-r`), optionally publishing
//! `/clock` from the bag's time, looping, filtered by topic, paused and resumed with Enter on stdin.
//! Messages are decoded as their type and published as that type, so what arrives is byte for byte what
//! was recorded (the CDR encoding is canonical); topics of types this player does not know are skipped
//! and named.

use aeris_bag::metadata::{QosField, QosProfile as BagQos};
use aeris_bag::reader::{Bag, RawMessage, ReadMode};
use aeris_msgs::contract::{Topic, TopicVisitor};
use aeris_msgs::{from_cdr, Clock, RosMessage};
use aeris_ros::ros2_client::qos::{Durability, History};
use aeris_ros::ros2_client::{Publisher, QosProfile};
use aeris_ros::{parse_command_line, qos, RosNode, Shutdown};
use anyhow::{bail, Context, Result};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(name = "player", version, about = "AERIS player node: replays a rosbag2 MCAP bag onto its topics")]
struct Flags {
    /// A bag folder or a lone .mcap file.
    bag: PathBuf,
    /// Rate factor: 2 plays twice as fast.
    #[arg(short = 'r', long, default_value_t = 1.0)]
    rate: f64,
    /// Publish /clock (rosgraph_msgs/Clock) from the bag's log time before each message.
    #[arg(long)]
    clock: bool,
    /// Start again from the beginning when the bag ends (until SIGINT).
    #[arg(long = "loop")]
    looping: bool,
    /// Play only these topics (comma-separated).
    #[arg(long, value_delimiter = ',')]
    topics: Vec<String>,
    /// Play only topics matching this regex.
    #[arg(long)]
    regex: Option<String>,
    /// Wait this long for subscribers to be discovered before the first message (volatile topics do not
    /// keep messages for late readers).
    #[arg(long, default_value_t = 1.0)]
    delay_s: f64,
    /// Start paused; Enter on stdin toggles pause.
    #[arg(long)]
    start_paused: bool,
    /// Read a damaged bag as far as it goes.
    #[arg(long)]
    salvage: bool,
}

trait Replay {
    fn publish(&self, data: &[u8]) -> Result<()>;
}

struct Typed<M: RosMessage> {
    publisher: Publisher<M>,
    topic: String,
}

impl<M: RosMessage> Replay for Typed<M> {
    fn publish(&self, data: &[u8]) -> Result<()> {
        // A state recorded in an older layout (bags until 2026-12-25) is played in today's.
        let decoded = aeris_msgs::in_todays_layout(&M::type_name(), data).and_then(|today| from_cdr(&today));
        let msg: M =
            decoded.with_context(|| format!("{}: a message that does not decode as {}", self.topic, M::type_name()))?;
        self.publisher.publish(msg).map_err(|e| anyhow::anyhow!("{}: publish failed: {e:?}", self.topic))
    }
}

/// The recorded QoS of a topic (metadata v9 list or v8 YAML text), else the AERIS contract.
fn recorded_qos(bag: &Bag, topic: &str) -> QosProfile {
    let offered = bag
        .metadata
        .as_ref()
        .and_then(|m| {
            m.rosbag2_bagfile_information.topics_with_message_count.iter().find(|t| t.topic_metadata.name == topic)
        })
        .map(|t| &t.topic_metadata.offered_qos_profiles);
    let first: Option<BagQos> = match offered {
        Some(QosField::List(list)) => list.first().and_then(|v| serde_yaml::from_value(v.clone()).ok()),
        Some(QosField::Text(text)) => serde_yaml::from_str::<Vec<BagQos>>(text).ok().and_then(|v| v.into_iter().next()),
        None => None,
    };
    match first {
        Some(q) => {
            let base = if q.reliability == "best_effort" {
                QosProfile::publisher_default().reliability_best_effort()
            } else {
                qos::reliable_volatile()
            };
            let durability =
                if q.durability == "transient_local" { Durability::TransientLocal } else { Durability::Volatile };
            let history = if q.history == "keep_all" {
                History::KeepAll
            } else {
                History::KeepLast { depth: q.depth.max(1) as usize }
            };
            base.durability(durability).history(history)
        }
        None => Topic::parse_namespaced(topic).map_or(qos::reliable_volatile(), |(_, t)| qos::profile(t.qos())),
    }
}

fn publisher_for(node: &mut RosNode, topic: &str, type_name: &str, qos: QosProfile) -> Result<Option<Box<dyn Replay>>> {
    struct Publish<'a> {
        node: &'a mut RosNode,
        topic: &'a str,
        qos: QosProfile,
    }
    impl TopicVisitor for Publish<'_> {
        type Output = Result<Box<dyn Replay>>;
        // The bag's own topic name, whatever topic of the contract has this type.
        fn visit<M: RosMessage + 'static>(self, _: Topic) -> Self::Output {
            let publisher = self.node.publisher::<M>(self.topic, self.qos)?;
            Ok(Box::new(Typed::<M> { publisher, topic: self.topic.to_string() }))
        }
    }
    let Some(of_type) = Topic::of_type(type_name) else { return Ok(None) };
    Ok(Some(of_type.visit(Publish { node, topic, qos })?))
}

/// Where a recorded topic is played (before `-r` remaps): its recorded name, like `ros2 bag play`; but a
/// player in a namespace (`-r __ns:=/fleet_b`) moves a recorded fleet's contract topics into it, so a bag
/// of `/fleet_a` can drive `/fleet_b`.
fn played_name(node: &RosNode, recorded: &str) -> String {
    match Topic::parse_namespaced(recorded) {
        Some((_, topic)) if !node.namespace.trim_end_matches('/').is_empty() => topic.relative_name(),
        _ => recorded.to_string(),
    }
}

fn main() {
    aeris_ros::init_logging();
    aeris_ros::exit_on_error("player", run().map_err(|e| format!("{e:#}")));
}

fn run() -> Result<()> {
    let (flags, ros) = parse_command_line::<Flags>()?;
    if !(flags.rate.is_finite() && flags.rate > 0.0) {
        bail!("-r must be a positive rate factor, got {}", flags.rate);
    }
    let filter = flags.regex.as_deref().map(regex::Regex::new).transpose().context("bad --regex")?;
    Shutdown::install()?;
    let bag = Bag::open(&flags.bag).with_context(|| format!("opening {}", flags.bag.display()))?;
    let messages = selected_messages(&flags, &bag, filter.as_ref())?;
    let mut node = RosNode::new("/", "player", &ros)?;
    let publishers = publishers_for(&mut node, &bag, &messages)?;
    let clock = match flags.clock {
        true => Some(node.publisher::<Clock>(&Topic::Clock.relative_name(), qos::CLOCK)?),
        false => None,
    };
    let spinner = node.spinner()?;
    std::thread::spawn(move || smol::block_on(spinner));
    let paused = Arc::new(AtomicBool::new(flags.start_paused));
    toggle_pause_on_enter(paused.clone());
    std::thread::sleep(Duration::from_secs_f64(flags.delay_s.max(0.0)));

    let playable: Vec<&RawMessage> = messages.iter().filter(|m| publishers.contains_key(&m.topic)).collect();
    let played = play(&flags, &playable, &publishers, clock.as_ref(), &paused)?;
    // Let reliable readers fetch the last samples before the participant leaves.
    std::thread::sleep(Duration::from_millis(500));
    let t0 = playable.first().map_or(0, |m| m.log_time);
    let bag_span = playable.last().map_or(0, |m| m.log_time - t0) as f64 / 1e9;
    let wall_span = played.wall_span_s();
    eprintln!(
        "player: published {} messages of {} topics; bag span {bag_span:.3} s played in {wall_span:.3} s \
            (rate {:.4}, asked {})",
        played.published,
        publishers.len(),
        if wall_span > 0.0 { bag_span / wall_span } else { f64::NAN },
        flags.rate
    );
    Ok(())
}

/// The bag's messages on the selected topics, in log-time order (a damaged bag is read as far as
/// `--salvage` allows, and what was lost is said).
fn selected_messages(flags: &Flags, bag: &Bag, filter: Option<&regex::Regex>) -> Result<Vec<RawMessage>> {
    let mode = ReadMode::salvaging(flags.salvage);
    let (mut messages, report) = bag.read_all(mode).with_context(|| format!("reading {}", flags.bag.display()))?;
    if !report.is_complete() {
        eprintln!("player: {}", report.describe());
    }
    messages.retain(|m| {
        (flags.topics.is_empty() || flags.topics.contains(&m.topic)) && filter.is_none_or(|r| r.is_match(&m.topic))
    });
    messages.sort_by_key(|m| m.log_time);
    if messages.is_empty() {
        bail!("{}: no messages to play (check --topics / --regex)", flags.bag.display());
    }
    Ok(messages)
}

/// A publisher per recorded topic with the recorded QoS; topics of a type this player does not know are
/// skipped, each said once.
fn publishers_for(node: &mut RosNode, bag: &Bag, messages: &[RawMessage]) -> Result<BTreeMap<String, Box<dyn Replay>>> {
    let mut publishers: BTreeMap<String, Box<dyn Replay>> = BTreeMap::new();
    let mut skipped: BTreeMap<String, String> = BTreeMap::new();
    for m in messages {
        if publishers.contains_key(&m.topic) || skipped.contains_key(&m.topic) {
            continue;
        }
        let target = played_name(node, &m.topic);
        match publisher_for(node, &target, &m.type_name, recorded_qos(bag, &m.topic))? {
            Some(p) => {
                publishers.insert(m.topic.clone(), p);
            }
            None => {
                skipped.insert(m.topic.clone(), m.type_name.clone());
            }
        }
    }
    for (topic, ty) in &skipped {
        eprintln!("player: skipping {topic}: type `{ty}` is not one this player knows");
    }
    Ok(publishers)
}

/// Each line on stdin (Enter) pauses or resumes the playback.
fn toggle_pause_on_enter(paused: Arc<AtomicBool>) {
    std::thread::spawn(move || {
        let mut line = String::new();
        while std::io::stdin().read_line(&mut line).is_ok_and(|n| n > 0) {
            let now = !paused.load(Ordering::SeqCst);
            paused.store(now, Ordering::SeqCst);
            eprintln!("player: {}", if now { "paused (Enter resumes)" } else { "playing" });
            line.clear();
        }
    });
}

/// What a playback sent, and when its first and last message left.
#[derive(Default)]
struct Played {
    published: u64,
    first_sent: Option<Instant>,
    last_sent: Option<Instant>,
}

impl Played {
    fn wall_span_s(&self) -> f64 {
        match (self.first_sent, self.last_sent) {
            (Some(a), Some(b)) => (b - a).as_secs_f64(),
            _ => 0.0,
        }
    }
}

/// Publishes `playable` on the bag's time line scaled by `-r` (with `/clock` at each message's log time
/// when asked), once or with `--loop` until shutdown; a pause shifts the time line by its length.
fn play(
    flags: &Flags,
    playable: &[&RawMessage],
    publishers: &BTreeMap<String, Box<dyn Replay>>,
    clock: Option<&Publisher<Clock>>,
    paused: &AtomicBool,
) -> Result<Played> {
    let bar = ProgressBar::new(playable.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} messages {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let t0 = playable.first().map_or(0, |m| m.log_time);
    let mut played = Played::default();
    'outer: loop {
        bar.set_position(0);
        let mut start = Instant::now();
        for m in playable {
            while paused.load(Ordering::SeqCst) {
                if Shutdown::requested() {
                    break 'outer;
                }
                let before = Instant::now();
                std::thread::sleep(Duration::from_millis(20));
                start += before.elapsed();
            }
            if Shutdown::requested() {
                break 'outer;
            }
            let due = Duration::from_secs_f64((m.log_time - t0) as f64 / 1e9 / flags.rate);
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            if let Some(c) = clock {
                let (sec, nanosec) = ((m.log_time / 1_000_000_000) as i32, (m.log_time % 1_000_000_000) as u32);
                if let Err(e) = c.publish(Clock { clock: aeris_msgs::Time { sec, nanosec } }) {
                    tracing::warn!("publishing /clock failed: {e:?}");
                }
            }
            publishers[&m.topic].publish(&m.data)?;
            played.first_sent.get_or_insert_with(Instant::now);
            played.last_sent = Some(Instant::now());
            played.published += 1;
            bar.inc(1);
        }
        if !flags.looping {
            break;
        }
    }
    bar.finish_with_message(format!("{} published", played.published));
    Ok(played)
}
