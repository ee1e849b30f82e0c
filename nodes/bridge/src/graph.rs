//! The ROS graph as the Foxglove app's connection graph (the `connectionGraph` capability, which
//! `foxglove_bridge` offers too): each topic with the nodes that publish and that subscribe to it, and each
//! service with the nodes that provide it, from DDS discovery (the endpoints, by their participant) and
//! `ros_discovery_info` (the nodes each participant hosts). An endpoint of a participant that has not said
//! which nodes it hosts (not a ROS 2 node, or not yet heard) is named by its participant's GUID prefix. An
//! endpoint is given every node of its participant: DDS endpoints name no node, and `ros_discovery_info`'s
//! per-node endpoint lists are private to ros2-client (an AERIS process hosts one node).

use aeris_ros::ros2_client::entities_info::ParticipantEntitiesInfo;
use aeris_ros::ros2_client::Gid;
use foxglove::websocket::ConnectionGraph;
use std::collections::{BTreeMap, BTreeSet, HashMap};

/// A name per endpoint set: topic or service name → the ids of the nodes behind it.
type Ends = BTreeMap<String, BTreeSet<String>>;

/// What the app's graph shows, in a comparable form.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Snapshot {
    pub published: Ends,
    pub subscribed: Ends,
    pub services: Ends,
}

/// The participants' nodes as `ros_discovery_info` last said, and the graph last sent.
#[derive(Default)]
pub struct Graph {
    nodes_of: HashMap<[u8; 12], Vec<String>>,
    sent: Option<Snapshot>,
}

/// The 12-byte GUID prefix (the participant) of an endpoint's or participant's GID.
fn participant_of(gid: Gid) -> [u8; 12] {
    let bytes = gid.to_bytes16();
    std::array::from_fn(|i| bytes[i])
}

impl Graph {
    /// A participant's latest composition replaces its earlier one.
    pub fn on_participant(&mut self, info: &ParticipantEntitiesInfo) {
        let names = info.nodes().iter().map(|n| n.fully_qualified_name()).collect();
        self.nodes_of.insert(participant_of(info.gid()), names);
    }

    /// The ids an endpoint of `gid` appears under: its participant's nodes.
    fn ids(&self, gid: Gid) -> Vec<String> {
        let participant = participant_of(gid);
        match self.nodes_of.get(&participant).filter(|names| !names.is_empty()) {
            Some(names) => names.clone(),
            None => vec![format!("participant {}", aeris_ros::tap::guid_hex(&participant))],
        }
    }

    /// The graph of `writers` and `readers` (DDS topic name, endpoint GID): ROS topics (`rt/`) as topics,
    /// a service's request reader (`rq/NAMERequest`) as the service it provides; other DDS topics left out.
    pub fn snapshot(&self, writers: &[(String, Gid)], readers: &[(String, Gid)]) -> Snapshot {
        let mut graph = Snapshot::default();
        let add =
            |ends: &mut Ends, name: &str, gid: Gid| ends.entry(name.to_string()).or_default().extend(self.ids(gid));
        for (topic, gid) in writers {
            if let Some(name) = topic.strip_prefix("rt") {
                add(&mut graph.published, name, *gid);
            }
        }
        for (topic, gid) in readers {
            if let Some(name) = topic.strip_prefix("rt") {
                add(&mut graph.subscribed, name, *gid);
            } else if let Some(service) = topic.strip_prefix("rq").and_then(|t| t.strip_suffix("Request")) {
                add(&mut graph.services, service, *gid);
            }
        }
        graph
    }

    /// The connection graph to send when `now` differs from what was sent last.
    pub fn changed(&mut self, now: Snapshot) -> Option<ConnectionGraph> {
        if self.sent.as_ref() == Some(&now) {
            return None;
        }
        let mut graph = ConnectionGraph::new();
        // Every topic with both lists, empty ones included: the protocol removes a topic only once it has
        // neither, so a topic whose last publisher left while a subscriber stays says so with an empty list.
        let none = BTreeSet::new();
        for topic in now.published.keys().chain(now.subscribed.keys()) {
            graph.set_published_topic(topic, now.published.get(topic).unwrap_or(&none).iter().cloned());
            graph.set_subscribed_topic(topic, now.subscribed.get(topic).unwrap_or(&none).iter().cloned());
        }
        for (service, ids) in &now.services {
            graph.set_advertised_service(service, ids.iter().cloned());
        }
        self.sent = Some(now);
        Some(graph)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeris_ros::ros2_client::entities_info::NodeEntitiesInfo;
    use aeris_ros::ros2_client::NodeName;

    fn gid(participant: u8, entity: u8) -> Gid {
        let mut bytes = [0u8; 16];
        bytes[0] = participant;
        bytes[15] = entity;
        Gid::from(bytes)
    }

    #[test]
    fn endpoints_are_named_by_their_participants_nodes_and_services_by_their_request_readers() {
        let mut graph = Graph::default();
        let world = NodeEntitiesInfo::new(NodeName::new("/", "world").unwrap());
        graph.on_participant(&ParticipantEntitiesInfo::new(gid(1, 0xc1), vec![world]));
        let writers = [("rt/world/state".to_string(), gid(1, 3)), ("rt/uav0/action".to_string(), gid(2, 3))];
        let readers = [
            ("rt/world/state".to_string(), gid(2, 4)),
            ("rq/world/get_parametersRequest".to_string(), gid(1, 5)),
            ("DCPSParticipant".to_string(), gid(1, 6)),
        ];
        let now = graph.snapshot(&writers, &readers);
        let ids = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<BTreeSet<_>>();
        assert_eq!(now.published["/world/state"], ids(&["/world"]));
        assert_eq!(now.published["/uav0/action"], ids(&["participant 020000000000000000000000"]));
        assert_eq!(now.subscribed.keys().collect::<Vec<_>>(), ["/world/state"]);
        assert_eq!(now.services["/world/get_parameters"], ids(&["/world"]));
        assert!(graph.changed(now.clone()).is_some(), "the first graph is sent");
        assert!(graph.changed(now).is_none(), "an unchanged one is not");
    }
}
