//! The AERIS topic contract, the one place that says which topics a fleet has: each topic's name, message
//! type and QoS. The nodes (through `aeris_ros::qos`), the recorder, player, monitor, bag writer, dataset
//! builder and trainer capture all read it, so a new topic is one new variant here.
//!
//! Names are relative to a fleet's namespace: a world node in `/fleet_a` publishes `/fleet_a/world/state`
//! and `/fleet_a/uav0/observation`, its actors live in `/fleet_a/uavN`, so two fleets share a domain
//! without crosstalk. The constants and [`Topic::name`] are the names in the root namespace.

use crate::{
    Clock, EpisodeCommit, EpisodeSummary, MarkerArray, RecorderStatus, RosMessage, TrainerProgress, UavAction,
    UavObservation, WorldState,
};

pub const STATE: &str = "/world/state";
pub const EPISODE: &str = "/world/episode";
pub const COMMIT: &str = "/world/commit";
pub const CLOCK: &str = "/clock";
pub const MARKERS: &str = "/world/markers";
pub const ROADS: &str = "/world/roads";
pub const TRAINER_PROGRESS: &str = "/trainer/progress";
pub const RECORDER_STATUS: &str = "/recorder/status";

/// History depth of every AERIS topic.
pub const DEPTH: usize = 10;

/// Every AERIS topic is reliable with keep-last [`DEPTH`]; durability is what differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Durability {
    Volatile,
    /// A late joiner gets the last sample (a restarted actor its current observation at once).
    TransientLocal,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicQos {
    pub depth: usize,
    pub durability: Durability,
}

impl TopicQos {
    pub const fn volatile() -> Self {
        TopicQos { depth: DEPTH, durability: Durability::Volatile }
    }

    pub const fn latched() -> Self {
        TopicQos { depth: DEPTH, durability: Durability::TransientLocal }
    }
}

/// One AERIS topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Topic {
    /// `/uavN/observation` (`UavObservation`): the world's local observation for UAV N, latched.
    Observation(usize),
    /// `/uavN/action` (`UavAction`): UAV N's actor's answer.
    Action(usize),
    /// `/world/state` (`WorldState`): the global state, joint action and reward of each slot.
    State,
    /// `/world/episode` (`EpisodeSummary`): one per episode, latched so a late monitor sees the last one.
    Episode,
    /// `/world/commit` (`EpisodeCommit`): which attempt of an episode counts, once the recorders hold it;
    /// latched.
    Commit,
    /// `/clock` (`rosgraph_msgs/Clock`): simulated time, for `use_sim_time` consumers.
    Clock,
    /// `/world/markers` (`visualization_msgs/MarkerArray`): the scene, for RViz2 and Foxglove.
    Markers,
    /// `/world/roads` (`visualization_msgs/MarkerArray`): a road scene's street graph as one `LINE_LIST`
    /// in the same frame, published once and latched, so a viewer that starts late still draws it.
    Roads,
    /// `/trainer/progress` (`TrainerProgress`): an offline training run's progress.
    TrainerProgress,
    /// `/recorder/status` (`RecorderStatus`): what a recording node has written, per topic and publisher;
    /// latched, so a world that asks late gets the last count.
    RecorderStatus,
}

/// Generic code over the message type of a topic: [`Topic::visit`] calls `visit::<M>` with the topic's type.
pub trait TopicVisitor {
    type Output;
    fn visit<M: RosMessage + 'static>(self, topic: Topic) -> Self::Output;
}

impl Topic {
    /// The topics a world node with `uavs` UAVs publishes or reads (markers only on request).
    /// The topics besides [`Topic::fleet`]'s: the scene for viewers, and what training and recording nodes
    /// report.
    pub const OPTIONAL: [Topic; 4] = [Topic::Markers, Topic::Roads, Topic::TrainerProgress, Topic::RecorderStatus];

    pub fn fleet(uavs: usize) -> Vec<Topic> {
        let per_uav = (0..uavs).flat_map(|u| [Topic::Observation(u), Topic::Action(u)]);
        per_uav.chain([Topic::State, Topic::Episode, Topic::Commit, Topic::Clock]).collect()
    }

    pub fn name(self) -> String {
        match self {
            Topic::Observation(u) => format!("/uav{u}/observation"),
            Topic::Action(u) => format!("/uav{u}/action"),
            Topic::State => STATE.into(),
            Topic::Episode => EPISODE.into(),
            Topic::Commit => COMMIT.into(),
            Topic::Clock => CLOCK.into(),
            Topic::Markers => MARKERS.into(),
            Topic::Roads => ROADS.into(),
            Topic::TrainerProgress => TRAINER_PROGRESS.into(),
            Topic::RecorderStatus => RECORDER_STATUS.into(),
        }
    }

    /// The name relative to a fleet namespace: `uav0/observation`, `world/state`, `clock`.
    pub fn relative_name(self) -> String {
        self.name().split_off(1)
    }

    /// The topic a fully qualified name is in fleet namespace `namespace`, if it is an AERIS topic there.
    pub fn parse_in(namespace: &str, name: &str) -> Option<Topic> {
        Topic::parse(name.strip_prefix(namespace.trim_end_matches('/'))?)
    }

    /// The topic a (fully qualified) name is in the root namespace, if it is an AERIS topic.
    pub fn parse(name: &str) -> Option<Topic> {
        let uav_topic = |suffix: &str| -> Option<usize> {
            let index = name.strip_prefix("/uav")?.strip_suffix(suffix)?;
            // Canonical indices only: `/uav01/action` is not UAV 1's topic.
            index.parse().ok().filter(|u: &usize| u.to_string() == index)
        };
        Some(match name {
            STATE => Topic::State,
            EPISODE => Topic::Episode,
            COMMIT => Topic::Commit,
            CLOCK => Topic::Clock,
            MARKERS => Topic::Markers,
            ROADS => Topic::Roads,
            TRAINER_PROGRESS => Topic::TrainerProgress,
            RECORDER_STATUS => Topic::RecorderStatus,
            _ => match (uav_topic("/observation"), uav_topic("/action")) {
                (Some(u), _) => Topic::Observation(u),
                (_, Some(u)) => Topic::Action(u),
                _ => return None,
            },
        })
    }

    /// Like [`Topic::parse`] for a topic under a namespace: `/fleet_a/uav0/action` is `("/fleet_a",
    /// Action(0))`, `/world/state` is `("", State)`.
    pub fn parse_namespaced(name: &str) -> Option<(&str, Topic)> {
        let starts = name.match_indices('/').map(|(i, _)| i);
        starts.filter_map(|i| Some((&name[..i], Topic::parse(&name[i..])?))).next()
    }

    pub const fn qos(self) -> TopicQos {
        match self {
            Topic::Observation(_) | Topic::Episode | Topic::Commit | Topic::Roads | Topic::RecorderStatus => {
                TopicQos::latched()
            }
            Topic::Action(_) | Topic::State | Topic::Clock | Topic::Markers | Topic::TrainerProgress => {
                TopicQos::volatile()
            }
        }
    }

    /// The UAV a per-UAV topic belongs to.
    pub fn uav(self) -> Option<usize> {
        match self {
            Topic::Observation(u) | Topic::Action(u) => Some(u),
            _ => None,
        }
    }

    /// Calls `visitor` with this topic's message type.
    pub fn visit<V: TopicVisitor>(self, visitor: V) -> V::Output {
        match self {
            Topic::Observation(_) => visitor.visit::<UavObservation>(self),
            Topic::Action(_) => visitor.visit::<UavAction>(self),
            Topic::State => visitor.visit::<WorldState>(self),
            Topic::Episode => visitor.visit::<EpisodeSummary>(self),
            Topic::Commit => visitor.visit::<EpisodeCommit>(self),
            Topic::Clock => visitor.visit::<Clock>(self),
            Topic::Markers | Topic::Roads => visitor.visit::<MarkerArray>(self),
            Topic::TrainerProgress => visitor.visit::<TrainerProgress>(self),
            Topic::RecorderStatus => visitor.visit::<RecorderStatus>(self),
        }
    }

    /// A topic whose message type is `type_name` (`pkg/msg/Type`), for code that dispatches on the type of
    /// a recorded topic whatever its name.
    pub fn of_type(type_name: &str) -> Option<Topic> {
        Topic::fleet(1).into_iter().chain(Topic::OPTIONAL).find(|t| t.type_name() == type_name)
    }

    /// `pkg/msg/Type`
    pub fn type_name(self) -> String {
        struct TypeName;
        impl TopicVisitor for TypeName {
            type Output = String;
            fn visit<M: RosMessage + 'static>(self, _: Topic) -> String {
                M::type_name()
            }
        }
        self.visit(TypeName)
    }
}

/// The nodes of a fleet, each with its SROS2 enclave and the topics it may publish under DDS Security
/// (every node may subscribe to every topic, and use the ROS graph topics and services).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Publisher {
    World,
    Actor(usize),
    Recorder,
    /// Replays any recorded topic.
    Player,
    /// `aeris-topic`: reads only.
    TopicTool,
    /// `aeris-bridge`, the Foxglove bridge: reads only.
    Bridge,
    Trainer,
}

impl Topic {
    /// The node that publishes this topic in a fleet (the player republishes any of them).
    pub const fn publisher(self) -> Publisher {
        match self {
            Topic::Observation(_)
            | Topic::State
            | Topic::Episode
            | Topic::Commit
            | Topic::Clock
            | Topic::Markers
            | Topic::Roads => Publisher::World,
            Topic::Action(u) => Publisher::Actor(u),
            Topic::TrainerProgress => Publisher::Trainer,
            Topic::RecorderStatus => Publisher::Recorder,
        }
    }
}

impl Publisher {
    /// Every node of a fleet with `uavs` UAVs.
    pub fn fleet(uavs: usize) -> Vec<Publisher> {
        let actors = (0..uavs).map(Publisher::Actor);
        [Publisher::World]
            .into_iter()
            .chain(actors)
            .chain([
                Publisher::Recorder,
                Publisher::Player,
                Publisher::TopicTool,
                Publisher::Bridge,
                Publisher::Trainer,
            ])
            .collect()
    }

    /// The SROS2 enclave of the node (`--ros-args --enclave`).
    pub fn enclave(self) -> String {
        match self {
            Publisher::World => "/world".into(),
            Publisher::Actor(u) => format!("/uav{u}/actor"),
            Publisher::Recorder => "/recorder".into(),
            Publisher::Player => "/player".into(),
            Publisher::TopicTool => "/aeris_topic".into(),
            Publisher::Bridge => "/foxglove_bridge".into(),
            Publisher::Trainer => "/trainer".into(),
        }
    }

    /// The DDS topic names (`rt/` + the ROS name, root namespace) this node may publish in a fleet of
    /// `uavs` UAVs; the player's `rt/*` covers whatever a bag holds.
    pub fn dds_topics(self, uavs: usize) -> Vec<String> {
        if self == Publisher::Player {
            return vec!["rt/*".into()];
        }
        let all = Topic::fleet(uavs).into_iter().chain(Topic::OPTIONAL);
        all.filter(|t| t.publisher() == self).map(|t| format!("rt{}", t.name())).collect()
    }
}

/// For error messages: the topics this contract knows, as patterns.
pub const KNOWN: &str =
    "/uavN/observation, /uavN/action, /world/state, /world/episode, /world/commit, /clock, /world/markers, \
     /world/roads, /trainer/progress, /recorder/status";

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_back_to_their_topics() {
        let all = Topic::fleet(12).into_iter().chain(Topic::OPTIONAL);
        for topic in all {
            assert_eq!(Topic::parse(&topic.name()), Some(topic), "{topic:?}");
        }
        for not_ours in ["/uav/action", "/uav01/action", "/uavx/observation", "/rosout", "/uav1/actions", "uav1/action"]
        {
            assert_eq!(Topic::parse(not_ours), None, "{not_ours}");
        }
        assert_eq!(Topic::Markers.type_name(), "visualization_msgs/msg/MarkerArray");
        assert_eq!(Topic::Roads.type_name(), Topic::Markers.type_name());
        assert_eq!(Topic::Roads.qos().durability, Durability::TransientLocal);
        assert_eq!(Topic::Observation(3).type_name(), "aeris_msgs/msg/UavObservation");
        assert_eq!(Topic::Observation(0).qos().durability, Durability::TransientLocal);
        assert_eq!(Topic::fleet(3).len(), 10);
        assert_eq!(Topic::of_type("aeris_msgs/msg/UavAction"), Some(Topic::Action(0)));
        assert_eq!(Topic::of_type("std_msgs/msg/String"), None);
        assert_eq!(Topic::parse_namespaced("/fleet_a/uav2/observation"), Some(("/fleet_a", Topic::Observation(2))));
        assert_eq!(Topic::parse_namespaced("/a/b/world/state"), Some(("/a/b", Topic::State)));
        assert_eq!(Topic::parse_namespaced("/clock"), Some(("", Topic::Clock)));
        assert_eq!(Topic::parse_namespaced("/fleet_a/uav2/observations"), None);
        assert_eq!(Topic::State.relative_name(), "world/state");
        assert_eq!(Topic::Clock.relative_name(), "clock");
        assert_eq!(Topic::parse_in("/fleet_b", "/fleet_b/uav4/action"), Some(Topic::Action(4)));
        assert_eq!(Topic::parse_in("/", "/uav4/action"), Some(Topic::Action(4)));
        assert_eq!(Topic::parse_in("/fleet_b", "/fleet_a/uav4/action"), None);
        assert_eq!(Topic::parse_in("/fleet", "/fleet_a/uav4/action"), None);
    }

    #[test]
    fn the_documented_topic_table_is_this_contract() {
        let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/ros2.md")).unwrap();
        for topic in Topic::fleet(1).into_iter().chain(Topic::OPTIONAL) {
            let name = topic.name().replace("uav0", "uavN");
            let row = doc.lines().find(|l| l.starts_with(&format!("| `{name}` |")));
            let row = row.unwrap_or_else(|| panic!("docs/ros2.md has no row for {name}"));
            let durability = match topic.qos().durability {
                Durability::Volatile => "volatile",
                Durability::TransientLocal => "transient-local",
            };
            let qos = format!("reliable, keep-last {}, {durability} |", topic.qos().depth);
            assert!(row.contains(&format!("| `{}` |", topic.type_name())) && row.ends_with(&qos), "{row}");
        }
    }

    #[test]
    fn every_topic_has_one_publishing_node_and_each_node_its_own_topics() {
        let nodes = Publisher::fleet(2);
        for topic in Topic::fleet(2).into_iter().chain(Topic::OPTIONAL) {
            let name = format!("rt{}", topic.name());
            let owners: Vec<_> = nodes.iter().filter(|n| n.dds_topics(2).contains(&name)).collect();
            assert_eq!(owners, [&topic.publisher()], "{name}");
        }
        assert_eq!(Publisher::Actor(1).dds_topics(2), ["rt/uav1/action"]);
        assert!(Publisher::TopicTool.dds_topics(2).is_empty());
        assert!(Publisher::Bridge.dds_topics(2).is_empty());
    }
}
