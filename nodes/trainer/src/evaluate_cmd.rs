//! `trainer evaluate` (alias `eval`): any policy on held-out episodes, in-process, all episodes in lockstep
//! with one network call per slot (`aeris_learn::evaluation::evaluate`): the metrics table, and optionally
//! the JSON evaluation (per-episode metrics, support test) and one JSON line per episode.

use crate::world_args::WorldArgs;
use anyhow::{Context, Result};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    world: WorldArgs,
    /// `heuristic`, a checkpoint path, `local-beams:BASE` (BASE's movement, each UAV's beams optimized from
    /// its own observation) or `oracle-beams:BASE` (the joint optimum of the beams at the slot's true
    /// end-of-slot geometry: reads the global state, evaluation only).
    #[arg(long)]
    policy: String,
    #[arg(long, default_value_t = 50)]
    episodes: u64,
    /// Run seed of the episodes (default: the evaluation seed, disjoint from training and logs).
    #[arg(long, default_value_t = aeris_learn::seeds::EVALUATION_RUN_SEED)]
    seed: u64,
    /// Test the joint actions against this log's support (k-NN; same fleet size only).
    #[arg(long)]
    support_bag: Option<PathBuf>,
    #[arg(long, default_value_t = 5)]
    support_k: usize,
    /// Percentile of the log's own k-NN distances that bounds support.
    #[arg(long, default_value_t = 95.0)]
    support_percentile: f64,
    /// Slots per episode (default: the world config's).
    #[arg(long)]
    horizon: Option<usize>,
    /// Write the evaluation as JSON here (whole or not at all).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write one JSON line per episode here.
    #[arg(long)]
    metrics: Option<PathBuf>,
    /// libtorch threads (1 gives the actor nodes' numbers bit for bit; more only speeds up the support
    /// test's one-time threshold).
    #[arg(long, default_value_t = 1)]
    threads: usize,
}

/// Writes `value` as JSON to `path` (its folder made if missing) whole or not at all, so a resumed pipeline
/// never reads half a file.
pub fn write_json_whole(path: &std::path::Path, value: &impl serde::Serialize) -> Result<()> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, serde_json::to_string_pretty(value)?)?;
    std::fs::rename(&tmp, path)?;
    Ok(())
}

pub fn run(args: Args) -> Result<()> {
    aeris_learn::set_threads(args.threads.max(1));
    let mut cfg = args.world.load()?;
    if let Some(t) = args.horizon {
        cfg.horizon = t;
        cfg.validate()?;
    }
    let support = match &args.support_bag {
        Some(bag) => Some(crate::support_cache::support(bag, args.support_k, args.support_percentile)?),
        None => None,
    };
    let (policy, episodes, seed) = (&args.policy, args.episodes, args.seed);
    let evaluation = aeris_learn::evaluation::evaluate(&cfg, policy, episodes, seed, support.as_ref())?;
    if let Some(out) = &args.out {
        write_json_whole(out, &evaluation)?;
    }
    if let Some(path) = &args.metrics {
        let lines = evaluation.episodes.iter().map(|r| serde_json::to_string(r).map(|s| s + "\n"));
        std::fs::write(path, lines.collect::<Result<String, _>>()?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    println!("policy {policy}, M = {}, {episodes} episodes, seed {seed}, {:.0} s", cfg.num_uavs, evaluation.seconds);
    print!("{}", isac::format_table(&evaluation.episodes));
    if let Some(s) = &evaluation.support {
        println!(
            "joint-action OOD ratio {:.4} ({}-NN, threshold {:.4} = p{} of the log's own)",
            s.ood_ratio, s.k, s.threshold, s.percentile
        );
    }
    Ok(())
}
