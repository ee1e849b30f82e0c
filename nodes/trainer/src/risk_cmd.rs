//! `trainer risk`: the online-risk diagnostic of paper Fig. 1a. Collision-risk events and sensing
//! violations of every intermediate TD3 checkpoint, and of the final controller as Gaussian action noise
//! grows, each on the TD3 validation episodes (never the held-out evaluation ones), in-process. CSV + PNG.

use crate::plot::{line_plot, Series};
use crate::world_args::WorldArgs;
use aeris_learn::seeds::TD3_VALIDATION_RUN_SEED;
use aeris_learn::LearnedPolicy;
use anyhow::{Context, Result};
use isac::{NoisyPolicy, Policy, World, WorldConfig};
use std::io::Write;
use std::path::{Path, PathBuf};

/// (mean collision-risk pairs per slot, sensing violation rate) over `episodes`.
fn risk(world_cfg: &WorldConfig, ckpt: &Path, sigma: f64, episodes: u64) -> Result<(f64, f64)> {
    let n = world_cfg.observation_layout().len();
    let mut world = World::new(world_cfg.clone())?;
    let mut policies: Vec<Box<dyn Policy>> = (0..world_cfg.num_uavs)
        .map(|u| {
            Ok(Box::new(NoisyPolicy::new(Box::new(LearnedPolicy::load(ckpt, n)?), sigma, 7 + u as u64))
                as Box<dyn Policy>)
        })
        .collect::<Result<_>>()?;
    let reports = isac::rollouts(&mut world, &mut policies, TD3_VALIDATION_RUN_SEED, 0..episodes)?;
    let coll: f64 = reports.iter().map(|r| r.collision_risk).sum();
    let viol: f64 = reports.iter().map(|r| 1.0 - r.sensing_pass_rate).sum();
    Ok((coll / episodes as f64, viol / episodes as f64))
}

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    world: WorldArgs,
    /// The `trainer td3 --out` folder.
    #[arg(long)]
    run: PathBuf,
    #[arg(long, value_delimiter = ',', default_value = "0,0.1,0.2,0.3,0.5")]
    sigmas: Vec<f64>,
    #[arg(long, default_value_t = 5)]
    episodes: u64,
}

pub fn run(args: Args) -> Result<()> {
    aeris_learn::set_threads(1);
    println!("{}", diagnostic(&args.world.load()?, &args.run, &args.sigmas, args.episodes)?);
    Ok(())
}

fn diagnostic(world: &WorldConfig, run_dir: &Path, sigmas: &[f64], episodes: u64) -> Result<String> {
    let mut ckpts: Vec<PathBuf> = std::fs::read_dir(run_dir.join("checkpoints"))
        .with_context(|| format!("no checkpoints in {}", run_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "safetensors"))
        .collect();
    ckpts.sort();
    anyhow::ensure!(!ckpts.is_empty(), "no checkpoints in {}", run_dir.join("checkpoints").display());
    let slots_of = |p: &Path| -> f64 {
        p.file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.trim_start_matches("td3_slot").parse().ok())
            .unwrap_or(f64::NAN)
    };
    let mut csv = std::fs::File::create(run_dir.join("risk.csv"))?;
    writeln!(csv, "kind,checkpoint_slots,sigma,collision_risk,sensing_violation_rate")?;
    let (mut ck_coll, mut ck_viol) = (Vec::new(), Vec::new());
    for c in &ckpts {
        let (coll, viol) = risk(world, c, 0.0, episodes)?;
        writeln!(csv, "checkpoint,{},0,{coll},{viol}", slots_of(c))?;
        ck_coll.push((slots_of(c), coll));
        ck_viol.push((slots_of(c), viol));
    }
    let last = ckpts.last().expect("checked non-empty");
    let (mut n_coll, mut n_viol) = (Vec::new(), Vec::new());
    for &s in sigmas {
        let (coll, viol) = risk(world, last, s, episodes)?;
        writeln!(csv, "noise,{},{s},{coll},{viol}", slots_of(last))?;
        n_coll.push((s, coll));
        n_viol.push((s, viol));
    }
    line_plot(
        &run_dir.join("risk_checkpoints.png"),
        "Online risk of intermediate TD3 controllers",
        "training slots",
        "per episode",
        &[
            Series { name: "collision-risk pairs per slot", points: ck_coll },
            Series { name: "sensing violation rate", points: ck_viol },
        ],
    )?;
    line_plot(
        &run_dir.join("risk_noise.png"),
        "Final TD3 controller under Gaussian action noise",
        "noise sigma",
        "per episode",
        &[
            Series { name: "collision-risk pairs per slot", points: n_coll },
            Series { name: "sensing violation rate", points: n_viol },
        ],
    )?;
    Ok(format!(
        "risk: {} checkpoints and {} noise levels on {episodes} TD3 validation episodes each -> {}",
        ckpts.len(),
        sigmas.len(),
        run_dir.join("risk.csv").display()
    ))
}
