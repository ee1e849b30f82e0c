//! `actor`: one per UAV (`--ros-args -r __ns:=/uavN`). Flags are shorthands for its ROS parameters.

use aeris_ros::params::{base_with_world_file, resolve};
use aeris_ros::{parse_command_line, Shutdown};
use anyhow::Result;
use clap::Parser;
use serde_yaml::Value;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "actor", version, about = "AERIS actor node: one UAV's controller over ROS 2")]
struct Flags {
    /// World config YAML the policy was made for (the `world` parameters).
    #[arg(long)]
    config: Option<PathBuf>,
    /// `heuristic`, a checkpoint path, or `local-beams:` before either (parameter `policy`).
    #[arg(long)]
    policy: Option<String>,
    /// Which UAV (default: from the namespace).
    #[arg(long)]
    uav_id: Option<u32>,
}

fn main() {
    aeris_ros::init_logging();
    aeris_ros::exit_on_error("actor", run().map_err(|e| format!("{e:#}")));
}

fn run() -> Result<()> {
    let (flags, ros) = parse_command_line::<Flags>()?;
    let base = base_with_world_file(flags.config.as_deref())?;
    let mut overrides: Vec<(String, Value)> = Vec::new();
    if let Some(p) = flags.policy {
        overrides.push(("policy".into(), Value::from(p)));
    }
    if let Some(id) = flags.uav_id {
        overrides.push(("uav_id".into(), Value::from(id)));
    }
    let fqn = ros.fully_qualified_name("/uav0", "actor");
    let params: aeris_actor::ActorNodeParams = resolve(base, &ros, &fqn, &overrides)?;
    // The world the policy acts in sizes its observations: refuse a bad one before anything runs.
    params.world.validate()?;
    Shutdown::install()?;
    aeris_actor::run(params, &ros)
}
