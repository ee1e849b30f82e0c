//! `metadata.yaml` of a rosbag2 bag (`rosbag2_bagfile_information`), version 9 as ROS 2 Jazzy writes it,
//! read leniently for the older versions (4–8) other writers leave.

use serde::{Deserialize, Serialize};

/// RMW's "infinite" duration, as rosbag2 writes it.
pub const INFINITE: Duration = Duration { sec: 9_223_372_036, nsec: 854_775_807 };

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    pub sec: i64,
    pub nsec: u32,
}

/// One offered QoS profile, with the enum names of v9.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QosProfile {
    pub history: String,
    pub depth: u32,
    pub reliability: String,
    pub durability: String,
    pub deadline: Duration,
    pub lifespan: Duration,
    pub liveliness: String,
    pub liveliness_lease_duration: Duration,
    pub avoid_ros_namespace_conventions: bool,
}

impl QosProfile {
    /// Reliable, keep-last `depth`, the given durability, everything else default (infinite).
    pub fn reliable(depth: u32, transient_local: bool) -> Self {
        QosProfile {
            history: "keep_last".into(),
            depth,
            reliability: "reliable".into(),
            durability: if transient_local { "transient_local".into() } else { "volatile".into() },
            deadline: INFINITE,
            lifespan: INFINITE,
            liveliness: "automatic".into(),
            liveliness_lease_duration: INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }
}

/// `offered_qos_profiles` as text: what the MCAP channel metadata holds, and must equal metadata.yaml's.
pub fn qos_text(profiles: &[QosProfile]) -> String {
    if profiles.is_empty() {
        return String::new();
    }
    serde_yaml::to_string(profiles).unwrap_or_default().trim_end().to_string()
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: String,
    /// A list in v9; older versions store a YAML string.
    #[serde(default)]
    pub offered_qos_profiles: QosField,
    #[serde(default)]
    pub type_description_hash: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum QosField {
    List(Vec<serde_yaml::Value>),
    Text(String),
}

impl Default for QosField {
    fn default() -> Self {
        QosField::List(Vec::new())
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TopicInfo {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FileInfo {
    pub path: String,
    pub starting_time: StartingTime,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StartingTime {
    pub nanoseconds_since_epoch: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagInfo {
    pub version: u32,
    pub storage_identifier: String,
    #[serde(default)]
    pub duration: Option<Nanoseconds>,
    #[serde(default)]
    pub starting_time: Option<StartingTime>,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicInfo>,
    #[serde(default)]
    pub compression_format: String,
    #[serde(default)]
    pub compression_mode: String,
    pub relative_file_paths: Vec<String>,
    #[serde(default)]
    pub files: Vec<FileInfo>,
    #[serde(default)]
    pub custom_data: Option<std::collections::BTreeMap<String, String>>,
    #[serde(default)]
    pub ros_distro: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metadata {
    pub rosbag2_bagfile_information: BagInfo,
}
