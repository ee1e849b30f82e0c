//! `aeris-topic node list`: the nodes on the domain, like `ros2 node list`.

use aeris_ros::ros2_client::NodeEvent;
use aeris_ros::RosNode;
use anyhow::Result;
use std::time::{Duration, Instant};

#[derive(clap::Subcommand, Debug)]
pub enum Action {
    /// Fully qualified names of the nodes seen, sorted, once each (this tool's own node hidden).
    List {
        /// How long to listen for discovery before printing.
        #[arg(long, default_value_t = 2.0)]
        wait_s: f64,
    },
}

pub fn run(node: &mut RosNode, action: Action) -> Result<()> {
    let Action::List { wait_s } = action;
    for name in node_list(node, Duration::from_secs_f64(wait_s))? {
        out!("{name}");
    }
    Ok(())
}

/// Listens to `ros_discovery_info` for `wait` and returns the nodes seen (each participant's latest
/// composition replaces its earlier one, so a node that left in the meantime is not listed).
fn node_list(node: &mut RosNode, wait: Duration) -> Result<Vec<String>> {
    let spinner = node.spinner()?;
    let events = node.node.status_receiver().ok_or_else(|| anyhow::anyhow!("the node has no spinner"))?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    let mut participants = std::collections::BTreeMap::new();
    smol::block_on(executor.run(async {
        let deadline = Instant::now() + wait;
        loop {
            let timer = futures::FutureExt::map(smol::Timer::at(deadline), |_| None);
            match smol::future::or(futures::FutureExt::map(events.recv(), Result::ok), timer).await {
                Some(NodeEvent::ParticipantEntities(info)) => {
                    let names: Vec<String> = info.nodes().iter().map(|n| n.fully_qualified_name()).collect();
                    participants.insert(info.gid(), names);
                }
                Some(NodeEvent::Graph(_)) => {}
                None if Instant::now() >= deadline => break,
                None => {}
            }
        }
    }));
    Ok(node_names(participants.into_values(), &node.node.fully_qualified_name()))
}

/// Sorted, deduplicated node names from each participant's list, without `own`.
fn node_names(per_participant: impl IntoIterator<Item = Vec<String>>, own: &str) -> Vec<String> {
    let names: std::collections::BTreeSet<String> =
        per_participant.into_iter().flatten().filter(|n| n != own).collect();
    names.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_list_is_sorted_once_each_without_this_tool() {
        let seen = [
            vec!["/world".to_string()],
            vec!["/uav1/actor".to_string(), "/aeris_topic_7".to_string()],
            vec!["/uav0/actor".to_string(), "/world".to_string()],
        ];
        assert_eq!(node_names(seen, "/aeris_topic_7"), ["/uav0/actor", "/uav1/actor", "/world"]);
    }
}
