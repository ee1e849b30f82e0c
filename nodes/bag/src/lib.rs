//! rosbag2 bags with MCAP storage, as ROS 2 Jazzy writes them (docs/bags.md "Bags"), and the offline dataset they hold
//! (built by `aeris-dataset`).

pub mod dataset;
pub mod metadata;
pub mod reader;
pub mod rihs;
mod sqlite;
pub mod writer;

use aeris_msgs::contract::{Durability, Topic, TopicVisitor};
pub use aeris_msgs::EpisodeSummary;
pub use dataset::{load_dataset, Dataset, DatasetReport, Episode};
pub use reader::{Bag, RawMessage, ReadMode, ReadReport, Storage};
pub use writer::{BagWriter, TopicId, TopicSpec, WriterOptions};

#[derive(Debug, thiserror::Error)]
pub enum BagError {
    // The cause is part of the message and not also the error's source, so that a report that prints
    // the chain (anyhow's `{:#}`) names it once.
    #[error("{path}: {cause}")]
    Io { path: String, cause: std::io::Error },
    #[error("{path}: damaged after {messages} messages, at byte {offset}: {reason}")]
    Corrupt { path: String, offset: u64, messages: usize, reason: String },
    #[error("cannot write {path}: {reason}")]
    Write { path: String, reason: String },
    #[error("unsupported bag: {0}")]
    Unsupported(String),
    #[error("{0}")]
    Dataset(#[from] aeris_dataset::DatasetError),
}

/// An AERIS topic ([`aeris_msgs::contract`]) as the bag records it: its fully qualified `name` (the
/// contract's names are namespace-relative), type and the QoS its publishers offer.
pub fn topic_spec(topic: Topic, name: &str) -> TopicSpec {
    struct Spec<'a>(&'a str);
    impl TopicVisitor for Spec<'_> {
        type Output = TopicSpec;
        fn visit<M: aeris_msgs::RosMessage + 'static>(self, topic: Topic) -> TopicSpec {
            let qos = topic.qos();
            let latched = qos.durability == Durability::TransientLocal;
            TopicSpec::of::<M>(self.0, metadata::QosProfile::reliable(qos.depth as u32, latched))
        }
    }
    topic.visit(Spec(name))
}

/// [`topic_spec`] of a fully qualified topic name, if it is an AERIS topic in some namespace.
pub fn aeris_topic_spec(name: &str) -> Option<TopicSpec> {
    Topic::parse_namespaced(name).map(|(_, topic)| topic_spec(topic, name))
}
