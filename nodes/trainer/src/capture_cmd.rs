//! `trainer capture`: builds the training dataset from live topics — a running fleet, or any ROS 2 system
//! replaying a bag (`ros2 bag play`, the player node) — with the same dataset layer that reads bag files,
//! and saves the messages it used as an MCAP bag that `trainer train --bag` reads. The same messages give
//! the same dataset (its digest is printed, as `trainer inspect` prints a bag's).

use aeris_bag::dataset::DatasetBuilder;
use aeris_bag::{topic_spec, BagWriter, TopicId, WriterOptions};
use aeris_msgs::contract::{Topic, TopicVisitor};
use aeris_msgs::{to_cdr, RosMessage};
use aeris_ros::ros2_client::qos::{Durability, History};
use aeris_ros::ros2_client::Subscription;
use aeris_ros::{qos, RosArgs, RosNode, Shutdown};
use anyhow::{Context, Result};
use std::path::Path;
use std::time::{Duration, Instant};

/// Deep reader queues, volatile so they match latched and volatile writers alike.
const CAPTURE_QOS: aeris_ros::ros2_client::QosProfile =
    qos::reliable_volatile().durability(Durability::Volatile).history(History::KeepLast { depth: 1000 });

trait Source {
    /// Takes every message waiting: (topic, CDR bytes, receive time ns).
    fn drain(&mut self, out: &mut Vec<(TopicId, String, Vec<u8>)>);
}

struct Captured<M: RosMessage> {
    name: String,
    id: TopicId,
    sub: Subscription<M>,
}

impl<M: RosMessage + 'static> Source for Captured<M> {
    fn drain(&mut self, out: &mut Vec<(TopicId, String, Vec<u8>)>) {
        while let Ok(Some((msg, _))) = self.sub.take() {
            if let Ok(bytes) = to_cdr(&msg) {
                out.push((self.id, self.name.clone(), bytes));
            }
        }
    }
}

/// A reader of `topic` whose messages also go into `bag`.
fn source(node: &mut RosNode, bag: &mut BagWriter, topic: Topic) -> Result<Box<dyn Source>> {
    struct Subscribe<'a> {
        node: &'a mut RosNode,
        id: TopicId,
    }
    impl TopicVisitor for Subscribe<'_> {
        type Output = Result<Box<dyn Source>>;
        fn visit<M: RosMessage + 'static>(self, topic: Topic) -> Self::Output {
            let name = topic.name();
            let sub = self.node.subscription::<M>(&name, CAPTURE_QOS)?;
            Ok(Box::new(Captured::<M> { name, id: self.id, sub }))
        }
    }
    let id = bag.add_topic(topic_spec(topic))?;
    topic.visit(Subscribe { node, id })
}

pub fn run(out: &Path, uavs: usize, episodes: Option<usize>, idle_timeout_s: f64, ros: &RosArgs) -> Result<String> {
    // One reader per UAV topic: a fleet no world could fly is refused before any is made.
    isac::WorldConfig { num_uavs: uavs, ..Default::default() }.validate()?;
    Shutdown::install()?;
    let mut node = RosNode::new("/", "trainer_capture", ros)?;
    let mut bag =
        BagWriter::create(out, WriterOptions::default()).with_context(|| format!("creating {}", out.display()))?;
    // What the dataset is built from: the world's state and summaries and each UAV's observations.
    let used = [Topic::State, Topic::Episode].into_iter().chain((0..uavs).map(Topic::Observation));
    let mut sources = used.map(|t| source(&mut node, &mut bag, t)).collect::<Result<Vec<_>>>()?;
    let spinner = node.spinner()?;
    std::thread::spawn(move || smol::block_on(spinner));
    let mut builder = DatasetBuilder::default();
    let started = Instant::now();
    let mut last_message = None::<Instant>;
    let mut batch = Vec::new();
    let mut received = 0usize;
    let mut reported = 0usize;
    loop {
        batch.clear();
        for s in sources.iter_mut() {
            s.drain(&mut batch);
        }
        for (id, name, bytes) in &batch {
            let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_nanos()
                as u64;
            bag.write(*id, now, now, bytes)?;
            builder.push(name, bytes);
        }
        received += batch.len();
        if !batch.is_empty() {
            last_message = Some(Instant::now());
        }
        let finished = builder.finished_episodes();
        if finished > reported {
            eprintln!("capture: {finished} episode(s) complete, {received} messages");
            reported = finished;
        }
        if episodes.is_some_and(|n| finished >= n) || Shutdown::requested() {
            break;
        }
        let idle = last_message.map_or(started.elapsed(), |t| t.elapsed());
        if idle.as_secs_f64() > idle_timeout_s {
            eprintln!("capture: nothing for {idle_timeout_s} s, stopping");
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    bag.finish()?;
    let dataset = builder.finish(false)?;
    Ok(format!(
        "captured {received} messages into {}: {} complete episodes, {} transitions, {} incomplete dropped\ndataset \
            digest: {}",
        out.display(),
        dataset.episodes.len(),
        dataset.transitions(),
        dataset.report.incomplete.len(),
        dataset.digest()
    ))
}
