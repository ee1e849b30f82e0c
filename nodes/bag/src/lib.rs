//! rosbag2 bags with MCAP storage, as ROS 2 Jazzy writes them (SPEC §3), and the offline dataset they hold.

pub mod dataset;
pub mod metadata;
pub mod reader;
pub mod rihs;
pub mod writer;

use aeris_msgs::contract::{Durability, Topic, TopicVisitor};
pub use aeris_msgs::EpisodeSummary;
pub use dataset::{load_dataset, Dataset, DatasetReport, Episode};
pub use reader::{Bag, RawMessage, ReadMode, ReadReport};
pub use writer::{BagWriter, TopicId, TopicSpec, WriterOptions};

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: damaged after {messages} messages, at byte {offset}: {reason}")]
    Corrupt { path: String, offset: u64, messages: usize, reason: String },
    #[error("cannot write {path}: {reason}")]
    Write { path: String, reason: String },
    #[error("unsupported bag: {0}")]
    Unsupported(String),
}

/// An AERIS topic ([`aeris_msgs::contract`]) as the bag records it: name, type and the QoS its publishers offer.
pub fn topic_spec(topic: Topic) -> TopicSpec {
    struct Spec;
    impl TopicVisitor for Spec {
        type Output = TopicSpec;
        fn visit<M: aeris_msgs::RosMessage + 'static>(self, topic: Topic) -> TopicSpec {
            let qos = topic.qos();
            let latched = qos.durability == Durability::TransientLocal;
            TopicSpec::of::<M>(&topic.name(), metadata::QosProfile::reliable(qos.depth as u32, latched))
        }
    }
    topic.visit(Spec)
}

/// [`topic_spec`] of a topic name, if it is an AERIS topic.
pub fn aeris_topic_spec(name: &str) -> Option<TopicSpec> {
    Topic::parse(name).map(topic_spec)
}

/// Runs `episodes` in-process episodes (seeded like the world node) and logs them into `writer` with the
/// very messages the world node would publish: for tests, benchmarks and sample bags without DDS.
/// Times are the simulation stamps (ns).
pub fn record_in_process(
    writer: &mut BagWriter,
    world: &mut isac::World,
    policies: &mut [Box<dyn isac::Policy>],
    run_seed: u64,
    episodes: std::ops::Range<u64>,
) -> Result<Vec<isac::EpisodeReport>, Box<dyn std::error::Error>> {
    use aeris_msgs::{to_cdr, UavAction};
    let m = world.num_uavs();
    let obs_topics: Vec<TopicId> =
        (0..m).map(|u| writer.add_topic(topic_spec(Topic::Observation(u)))).collect::<Result<_, _>>()?;
    let act_topics: Vec<TopicId> =
        (0..m).map(|u| writer.add_topic(topic_spec(Topic::Action(u)))).collect::<Result<_, _>>()?;
    let state_topic = writer.add_topic(topic_spec(Topic::State))?;
    let episode_topic = writer.add_topic(topic_spec(Topic::Episode))?;
    let mut reports = Vec::new();
    for episode in episodes {
        let mut run = isac::EpisodeRun::start(world, run_seed, episode);
        for p in policies.iter_mut() {
            p.reset();
        }
        while !run.is_done() {
            let mut joint = Vec::with_capacity(m);
            for (uav, p) in policies.iter_mut().enumerate() {
                let obs = isac::messages::observation_message(run.world(), uav, episode);
                let t = obs.header.stamp.as_nanos() as u64;
                writer.write(obs_topics[uav], t, t, &to_cdr(&obs)?)?;
                let action = p.act(&obs.features)?;
                let msg = UavAction {
                    header: obs.header.clone(),
                    episode: obs.episode,
                    slot: obs.slot,
                    uav_id: uav as u32,
                    action: action.to_vec(),
                };
                writer.write(act_topics[uav], t, t, &to_cdr(&msg)?)?;
                joint.push(action);
            }
            let global_state = run.world().global_state();
            let (world, outcome) = run.step(&joint, None)?;
            let state = isac::messages::state_message(world, episode, global_state, outcome, &outcome.status);
            let t = state.header.stamp.as_nanos() as u64;
            writer.write(state_topic, t, t, &to_cdr(&state)?)?;
        }
        let report = run.finish();
        let header = isac::messages::stamp(world.config(), episode + 1, 0);
        let t = header.stamp.as_nanos() as u64;
        writer.write(episode_topic, t, t, &to_cdr(&report.to_msg(header))?)?;
        reports.push(report);
    }
    Ok(reports)
}
