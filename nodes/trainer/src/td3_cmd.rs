//! `trainer td3`: the online TD3 behavior controller, with a progress bar, checkpoints, the training curve
//! (CSV + PNG) and a comparison with the heuristic on TD3's validation episodes.

use crate::plot::{line_plot, Series};
use aeris_learn::td3::{mean_return, train, validate, Td3Config};
use aeris_learn::{LearnError, LearnedPolicy};
use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use isac::WorldConfig;
use std::io::Write;
use std::path::Path;

/// What `trainer td3` measured on its validation episodes, in its output folder: the pick (the best
/// checkpoint and the heuristic on the selection episodes) and the confirmation on further ones.
pub const VALIDATION_FILE: &str = "validation.json";

pub fn run(world: &WorldConfig, cfg: &Td3Config, out: &Path, cuda: bool) -> Result<String> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    std::fs::write(out.join("td3_config.json"), serde_json::to_string_pretty(cfg)?)?;
    let bar = ProgressBar::new(cfg.total_slots as u64);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} slots {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let device = aeris_learn::device(cuda);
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
    let heuristic_policy =
        || -> Result<Box<dyn isac::Policy>, LearnError> { Ok(Box::new(isac::HeuristicPolicy::new(world))) };
    let heuristic_return = mean_return(&validate(world, &heuristic_policy, 0..cfg.eval_episodes as u64)?);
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
            points: outcome.curve.iter().map(|p| (p.slots as f64, heuristic_return)).collect(),
        },
    ];
    line_plot(&out.join("curve.png"), "TD3 behavior controller", "environment slots", "episode return", &series)?;
    let best_return = outcome.curve.iter().filter_map(|p| p.eval_return).fold(f64::NEG_INFINITY, f64::max);
    std::fs::copy(&outcome.best, out.join("td3_best.safetensors"))?;
    std::fs::copy(outcome.best.with_extension("json"), out.join("td3_best.json"))?;
    let confirm = Confirmation::measure(world, cfg, &out.join("td3_best.safetensors"), &heuristic_policy)?;
    let best_slots = outcome.checkpoints.iter().find(|(_, path)| *path == outcome.best).map(|(slots, _)| *slots);
    let validation = serde_json::json!({
        "selection": {
            "episodes": [0, cfg.eval_episodes],
            "checkpoint_slots": best_slots,
            "td3_return": best_return,
            "heuristic_return": heuristic_return,
        },
        "confirmation": confirm.to_json(),
    });
    std::fs::write(out.join(VALIDATION_FILE), serde_json::to_string_pretty(&validation)?)?;
    Ok(format!(
        "TD3: {} slots, {} checkpoints; best validation return {best_return:.2} ({}), heuristic {heuristic_return:.2} \
            on the same {} validation episodes ({:+.1}%)\nconfirmation on validation episodes {}..{}: TD3 {:.2}, \
            heuristic {:.2}, paired difference {:+.2} ± {:.2} (95% t)\ncurve: {}\nbest: {}",
        cfg.total_slots,
        outcome.checkpoints.len(),
        outcome.best.display(),
        cfg.eval_episodes,
        100.0 * (best_return - heuristic_return) / heuristic_return.abs().max(1e-9),
        confirm.first_episode,
        confirm.first_episode + confirm.episodes,
        confirm.td3_return,
        confirm.heuristic_return,
        confirm.paired_difference,
        confirm.paired_half_width,
        out.join("curve.png").display(),
        out.join("td3_best.safetensors").display()
    ))
}

/// The kept checkpoint against the heuristic on validation episodes no checkpoint was picked on.
#[derive(Debug)]
struct Confirmation {
    first_episode: u64,
    episodes: u64,
    td3_return: f64,
    heuristic_return: f64,
    /// Mean of TD3 − heuristic per episode, and the half-width of its 95% t-interval.
    paired_difference: f64,
    paired_half_width: f64,
}

impl Confirmation {
    fn measure(
        world: &WorldConfig,
        cfg: &Td3Config,
        best: &Path,
        heuristic: &dyn Fn() -> Result<Box<dyn isac::Policy>, LearnError>,
    ) -> Result<Self> {
        let episodes = cfg.eval_episodes as u64..(cfg.eval_episodes + cfg.confirm_episodes) as u64;
        let obs_len = world.observation_layout().len();
        let td3 = validate(world, &|| Ok(Box::new(LearnedPolicy::load(best, obs_len)?)), episodes.clone())?;
        let reference = validate(world, heuristic, episodes.clone())?;
        let differences: Vec<f64> =
            td3.iter().zip(&reference).map(|(a, b)| a.episode_return - b.episode_return).collect();
        let (paired_difference, paired_half_width) = crate::report::t_interval(&differences);
        Ok(Confirmation {
            first_episode: episodes.start,
            episodes: episodes.end - episodes.start,
            td3_return: mean_return(&td3),
            heuristic_return: mean_return(&reference),
            paired_difference,
            paired_half_width,
        })
    }

    fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "episodes": [self.first_episode, self.first_episode + self.episodes],
            "td3_return": self.td3_return,
            "heuristic_return": self.heuristic_return,
            "paired_difference": self.paired_difference,
            "paired_half_width_95": self.paired_half_width,
        })
    }
}
