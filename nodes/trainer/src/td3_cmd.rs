//! `trainer td3`: the online TD3 behavior controller, with a progress bar, checkpoints, the training curve
//! (CSV + PNG) and a comparison with the heuristic on TD3's validation episodes.

use crate::plot::{line_plot, Series};
use crate::world_args::{ComputeArgs, WorldArgs};
use aeris_learn::td3::{train, Td3Config};
use anyhow::{Context, Result};
use clap::builder::PossibleValuesParser;
use indicatif::{ProgressBar, ProgressStyle};
use isac::WorldConfig;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    world: WorldArgs,
    #[arg(long, default_value = aeris_learn::DEFAULT_PRESET, value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
    preset: String,
    /// YAML or JSON file with TD3 hyperparameters overriding the preset's (names as in docs/learning.md).
    #[arg(long)]
    td3_config: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    compute: ComputeArgs,
}

pub fn run(args: Args) -> Result<()> {
    let world = args.world.load()?;
    let mut cfg = Td3Config::preset(&args.preset)?;
    if let Some(path) = &args.td3_config {
        let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        cfg = aeris_learn::overlay(&cfg, &text, &path.display().to_string())?;
        cfg.validate()?;
    }
    cfg.seed = args.seed;
    let device = args.compute.apply();
    println!("{}", td3(&world, &cfg, &args.out, device)?);
    Ok(())
}

fn td3(world: &WorldConfig, cfg: &Td3Config, out: &Path, device: tch::Device) -> Result<String> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(out.join("td3_config.json"), serde_json::to_string_pretty(cfg)?)?;
    let bar = ProgressBar::new(cfg.total_slots as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} slots {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let outcome = train(world, cfg, out, device, &mut |p| {
        if let (true, Some(eval)) = (bar.is_hidden(), p.eval_return) {
            // Not a terminal: one line per checkpoint instead of the bar.
            eprintln!(
                "slots {} | eval return {eval:.2} | train return {:.2} | critic {:.3} | {:.0} s",
                p.slots, p.train_return, p.critic_loss, p.seconds
            );
        }
        bar.set_position(p.slots as u64);
        bar.set_message(format!(
            "return {:.1} | critic {:.3} | Q {:.1} | {:.0} grad steps/s",
            p.train_return,
            p.critic_loss,
            p.q_mean,
            p.gradient_steps as f64 / p.seconds.max(1e-9)
        ));
    })?;
    bar.finish();
    if let Some(slots) = outcome.resumed_from {
        eprintln!("resumed from the state saved at slot {slots} (Adam's moments and libtorch's noise restart)");
    }
    let mut csv = std::fs::File::create(out.join("curve.csv"))?;
    writeln!(csv, "slots,gradient_steps,train_return,eval_return,critic_loss,actor_loss,q_mean,seconds")?;
    for p in &outcome.curve {
        writeln!(
            csv,
            "{},{},{},{},{},{},{},{}",
            p.slots,
            p.gradient_steps,
            p.train_return,
            p.eval_return.map_or(String::new(), |v| v.to_string()),
            p.critic_loss,
            p.actor_loss,
            p.q_mean,
            p.seconds
        )?;
    }
    let v = &outcome.validation;
    let series = [
        Series {
            name: "TD3 (deterministic, validation episodes)",
            points: outcome.curve.iter().filter_map(|p| Some((p.slots as f64, p.eval_return?))).collect(),
        },
        Series {
            name: "TD3 training episodes (with noise)",
            points: outcome.curve.iter().map(|p| (p.slots as f64, p.train_return)).collect(),
        },
        Series {
            name: "heuristic (validation episodes)",
            points: outcome.curve.iter().map(|p| (p.slots as f64, v.selection.heuristic_return)).collect(),
        },
    ];
    line_plot(&out.join("curve.png"), "TD3 behavior controller", "environment slots", "episode return", &series)?;
    std::fs::copy(&outcome.best, out.join("td3_best.safetensors"))?;
    std::fs::copy(outcome.best.with_extension("json"), out.join("td3_best.json"))?;
    v.save(out)?;
    let (selection, confirmation) = (&v.selection, &v.confirmation);
    Ok(format!(
        "TD3: {} slots, {} checkpoints; best validation return {:.2} ({}), heuristic {:.2} on the same {} \
            validation episodes ({:+.1}%)\nconfirmation on {}\ncurve: {}\nbest: {}",
        cfg.total_slots,
        outcome.checkpoints.len(),
        selection.td3_return,
        outcome.best.display(),
        selection.heuristic_return,
        cfg.eval_episodes,
        100.0 * (selection.td3_return - selection.heuristic_return) / selection.heuristic_return.abs().max(1e-9),
        confirmation.summary(),
        out.join("curve.png").display(),
        out.join("td3_best.safetensors").display()
    ))
}
