//! `world`: the world node. Flags are shorthands for its ROS parameters; `--ros-args` works as in ROS 2.

use aeris_ros::params::{base_with_world_file, resolve};
use aeris_ros::{parse_command_line, Shutdown};
use anyhow::Result;
use clap::Parser;
use serde_yaml::Value;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "world",
    version,
    about = "AERIS world node: the ISAC world in lockstep with one actor node per UAV over ROS 2"
)]
struct Flags {
    /// World config YAML (the `world` parameters; docs/world-model.md defaults for what it leaves out).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Fleet size M (`world.num_uavs`).
    #[arg(long)]
    uavs: Option<usize>,
    /// Slots per episode (`world.horizon`).
    #[arg(long)]
    horizon: Option<usize>,
    #[arg(long)]
    episodes: Option<u64>,
    #[arg(long)]
    first_episode: Option<u64>,
    #[arg(long)]
    seed: Option<u64>,
    /// Per-slot action deadline (`action_timeout_ms`).
    #[arg(long)]
    timeout_ms: Option<u64>,
    /// 0 = as fast as possible, 1 = one slot per second of wall time.
    #[arg(long)]
    real_time_factor: Option<f64>,
    /// Write one JSON line per episode here (`metrics_out`).
    #[arg(long)]
    metrics: Option<PathBuf>,
    /// Append every action message judged and every state published here, as it happens (`ledger_out`).
    #[arg(long)]
    ledger: Option<PathBuf>,
    /// Seconds to wait for the actors before the first slot.
    #[arg(long)]
    startup_timeout_s: Option<f64>,
    /// Failover: continue after the last episode the --metrics file records (`resume`).
    #[arg(long)]
    resume: bool,
    /// Only say whether this machine holds the fleet (exit 0), or why not (exit 1), and start nothing.
    #[arg(long)]
    check_admission: bool,
}

fn main() {
    aeris_ros::init_logging();
    aeris_ros::exit_on_error("world", run().map_err(|e| format!("{e:#}")));
}

fn run() -> Result<()> {
    let (flags, ros) = parse_command_line::<Flags>()?;
    let base = base_with_world_file(flags.config.as_deref())?;
    let mut overrides: Vec<(String, Value)> = Vec::new();
    let mut flag = |name: &str, v: Option<Value>| {
        if let Some(v) = v {
            overrides.push((name.to_string(), v));
        }
    };
    flag("world.num_uavs", flags.uavs.map(Value::from));
    flag("world.horizon", flags.horizon.map(Value::from));
    flag("episodes", flags.episodes.map(Value::from));
    flag("first_episode", flags.first_episode.map(Value::from));
    flag("seed", flags.seed.map(Value::from));
    flag("action_timeout_ms", flags.timeout_ms.map(Value::from));
    flag("real_time_factor", flags.real_time_factor.map(Value::from));
    flag("startup_timeout_s", flags.startup_timeout_s.map(Value::from));
    flag("metrics_out", flags.metrics.map(|p| Value::from(p.display().to_string())));
    flag("ledger_out", flags.ledger.map(|p| Value::from(p.display().to_string())));
    flag("resume", flags.resume.then_some(Value::from(true)));
    let fqn = ros.fully_qualified_name("/", "world");
    let params: aeris_world::WorldNodeParams = resolve(base, &ros, &fqn, &overrides)?;
    if flags.check_admission {
        // The same checks, in the same order, as a start: a setting the world would refuse is named first.
        params.validate()?;
        return aeris_world::admit(&params);
    }
    Shutdown::install()?;
    // Each row as its episode ends (stdout is line-buffered): the table of a long flight is never held.
    let mut table = isac::EpisodeTable::default();
    print!("{}", table.header());
    aeris_world::run(params, &ros, |report| print!("{}", table.row(report)))?;
    print!("{}", table.mean_row().unwrap_or_default());
    Ok(())
}
