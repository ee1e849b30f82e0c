//! `aeris-sim`: runs a fleet in-process on the world model (no DDS) and prints the per-episode metrics.
//! This is the reference the ROS 2 graph must reproduce bit for bit for the same seed and policy.

use anyhow::{Context, Result};
use clap::Parser;
use isac::{format_table, rollouts, EpisodeReport, Policy, World, WorldConfig};
use std::io::Write;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(version, about = "In-process AERIS fleet runs on the ISAC world model")]
struct Args {
    /// Fleet size M (overrides the config file).
    #[arg(long)]
    uavs: Option<usize>,
    /// Episodes to run.
    #[arg(long, default_value_t = 3)]
    episodes: u64,
    /// Run seed; episode e uses isac::episode_seed(seed, e).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Slots per episode (overrides the config file).
    #[arg(long)]
    horizon: Option<usize>,
    /// World config YAML (the defaults for every key it leaves out).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Policy for every UAV: `heuristic`, or a checkpoint (`.safetensors` with its `.json` sidecar), or
    /// `local-beams:` before either, as the actor node takes it.
    #[arg(long, default_value = "heuristic")]
    policy: String,
    /// Write one JSON line per episode here.
    #[arg(long)]
    metrics: Option<PathBuf>,
}

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("aeris-sim: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    let mut cfg = match &args.config {
        Some(path) => WorldConfig::from_yaml_file(path)?,
        None => WorldConfig::default(),
    };
    if let Some(m) = args.uavs {
        cfg.num_uavs = m;
    }
    if let Some(t) = args.horizon {
        cfg.horizon = t;
    }
    cfg.validate()?;
    let mut world = World::new(cfg.clone())?;
    // One libtorch thread, as each actor node runs, so a checkpoint's numbers equal the fleet's.
    aeris_learn::set_threads(1);
    let mut policies: Vec<Box<dyn Policy>> =
        (0..cfg.num_uavs).map(|_| aeris_learn::policy_from_spec(&args.policy, &cfg)).collect::<Result<_, _>>()?;
    let reports: Vec<EpisodeReport> = rollouts(&mut world, &mut policies, args.seed, 0..args.episodes)?;
    if let Some(path) = &args.metrics {
        let mut file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
        for r in &reports {
            writeln!(file, "{}", serde_json::to_string(r)?)?;
        }
    }
    println!(
        "in-process fleet: M = {}, K = {}, L = {}, T = {}, policy {}, seed {}",
        cfg.num_uavs,
        cfg.num_users(),
        cfg.num_targets(),
        cfg.horizon,
        args.policy,
        args.seed
    );
    print!("{}", format_table(&reports));
    Ok(())
}
