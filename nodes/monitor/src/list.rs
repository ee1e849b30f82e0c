//! `aeris-topic list`: the topics seen on the domain by ROS name, like `ros2 topic list`.

use aeris_msgs::contract::CLOCK;
use aeris_ros::RosNode;
use anyhow::Result;
use std::collections::{BTreeMap, BTreeSet};
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Print each topic's type after its name.
    #[arg(short = 't', long)]
    show_types: bool,
    /// How long to listen for discovery before printing.
    #[arg(long, default_value_t = 2.0)]
    wait_s: f64,
}

pub fn run(node: &mut RosNode, args: Args) -> Result<()> {
    let spinner = node.spinner()?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    smol::block_on(executor.run(smol::Timer::after(Duration::from_secs_f64(args.wait_s))));
    let discovered = node.context.discovered_topics().into_iter().map(|t| (t.name, t.type_name));
    for line in topic_list(discovered, args.show_types) {
        out!("{line}");
    }
    Ok(())
}

/// `pkg::msg::dds_::Type_` → `pkg/msg/Type`.
pub fn ros_type_name(dds: &str) -> String {
    match dds.split("::").collect::<Vec<_>>().as_slice() {
        [pkg, "msg", "dds_", ty] => format!("{pkg}/msg/{}", ty.trim_end_matches('_')),
        _ => dds.to_string(),
    }
}

/// `ros2 topic list` lines from DDS topics (name, DDS type): ROS topics only (`rt/` prefix dropped; `rq/`/`rr/`
/// service topics hidden), sorted, once each; with `show_types` each name is followed by its types.
fn topic_list(dds_topics: impl IntoIterator<Item = (String, String)>, show_types: bool) -> Vec<String> {
    let mut types: BTreeMap<String, BTreeSet<String>> = Default::default();
    for (dds_name, dds_type) in dds_topics {
        let Some(name) = dds_name.strip_prefix("rt") else { continue };
        let ty = ros_type_name(&dds_type);
        // ros2-client's spinner in every node reads /clock as builtin_interfaces/Time: not a topic of the
        // graph, and it would list /clock twice.
        if name == CLOCK && ty == "builtin_interfaces/msg/Time" {
            continue;
        }
        types.entry(name.to_string()).or_default().insert(ty);
    }
    types
        .into_iter()
        .map(
            |(name, tys)| {
                if show_types {
                    format!("{name} [{}]", tys.into_iter().collect::<Vec<_>>().join(", "))
                } else {
                    name
                }
            },
        )
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topic_list_prints_ros_names_like_ros2_topic_list() {
        let dds = [
            ("rt/uav0/action", "aeris_msgs::msg::dds_::UavAction_"),
            ("rq/world/list_parametersRequest", "rcl_interfaces::srv::dds_::ListParameters_Request_"),
            ("rr/world/list_parametersReply", "rcl_interfaces::srv::dds_::ListParameters_Response_"),
            ("rt/clock", "rosgraph_msgs::msg::dds_::Clock_"),
            ("rt/clock", "builtin_interfaces::msg::dds_::Time_"),
            ("rt/uav0/action", "aeris_msgs::msg::dds_::UavAction_"),
            ("ros_discovery_info", "rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"),
        ]
        .map(|(n, t)| (n.to_string(), t.to_string()));
        assert_eq!(topic_list(dds.clone(), false), ["/clock", "/uav0/action"]);
        assert_eq!(
            topic_list(dds, true),
            ["/clock [rosgraph_msgs/msg/Clock]", "/uav0/action [aeris_msgs/msg/UavAction]"]
        );
    }
}
