//! `trainer inspect BAG`: what a bag holds as an offline dataset.

use aeris_bag::dataset::load_dataset_with_report;
use aeris_bag::{Bag, ReadMode};
use anyhow::Result;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn stats(values: &[f64]) -> (f64, f64, f64) {
    if values.is_empty() {
        return (0.0, 0.0, 0.0);
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let min = values.iter().copied().fold(f64::INFINITY, f64::min);
    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (mean, min, max)
}

/// The summary `trainer inspect` prints.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A bag folder or a lone .mcap file.
    bag: PathBuf,
    /// Keep (and count) episodes cut short instead of dropping them.
    #[arg(long)]
    keep_incomplete: bool,
}

pub fn run(args: Args) -> Result<()> {
    print!("{}", inspect(&args.bag, args.keep_incomplete)?);
    Ok(())
}

fn inspect(path: &Path, keep_incomplete: bool) -> Result<String> {
    let bag = Bag::open(path)?;
    let (ds, read) = load_dataset_with_report(&bag, ReadMode::Salvage, keep_incomplete)?;
    let r = &ds.report;
    let mut s = String::new();
    writeln!(s, "bag: {}", path.display())?;
    writeln!(s, "read: {}", read.describe())?;
    writeln!(s, "topics:")?;
    for (topic, count) in &r.topic_counts {
        writeln!(s, "  {topic:<24} {count:>8}")?;
    }
    writeln!(
        s,
        "episodes: {} complete, {} incomplete ({})",
        ds.episodes.iter().filter(|e| e.complete).count(),
        r.incomplete.len(),
        if keep_incomplete { "kept" } else { "dropped" }
    )?;
    for (e, slots, why) in &r.incomplete {
        writeln!(s, "  episode {e}: {slots} slots, {why}")?;
    }
    writeln!(
        s,
        "transitions: {} (M = {}, observation {} values, global state {} values)",
        ds.transitions(),
        ds.num_uavs,
        ds.observation_len,
        ds.state_len
    )?;
    writeln!(s, "dataset digest: {}", ds.digest())?;
    let returns: Vec<f64> = ds.episodes.iter().map(|e| e.episode_return()).collect();
    let (mean, min, max) = stats(&returns);
    writeln!(s, "return: mean {mean:.2}, min {min:.2}, max {max:.2}")?;
    if !r.summaries.is_empty() {
        let pick = |f: fn(&aeris_bag::EpisodeSummary) -> f64| -> (f64, f64, f64) {
            stats(&r.summaries.iter().map(f).collect::<Vec<_>>())
        };
        writeln!(s, "per-episode metrics ({} summaries): mean / min / max", r.summaries.len())?;
        for (name, (mean, min, max)) in [
            ("comm sum rate", pick(|x| x.comm_sum_rate)),
            ("sensing pass rate", pick(|x| x.sensing_pass_rate)),
            ("sensing margin", pick(|x| x.sensing_margin)),
            ("collision risk", pick(|x| x.collision_risk)),
            ("ISAC violation cost", pick(|x| x.isac_violation_cost)),
        ] {
            writeln!(s, "  {name:<20} {mean:>9.3} {min:>9.3} {max:>9.3}")?;
        }
        let fallbacks: u64 = r
            .summaries
            .iter()
            .map(|x| (x.fallback_timeout + x.fallback_malformed + x.fallback_non_finite) as u64)
            .sum();
        writeln!(s, "fallback actions: {fallbacks}")?;
    }
    s.push_str(&action_statistics(&ds));
    let fallback_slots: usize =
        ds.episodes.iter().flat_map(|e| e.action_status.iter()).flatten().filter(|c| **c != 0).count();
    writeln!(s, "logged fallback actions in states: {fallback_slots}")?;
    writeln!(
        s,
        "gaps and duplicates: {} duplicate states, {} episodes flown by more than one attempt ({} attempts \
        dropped, the committed one kept; {} commits), {} observations missing (taken from the state), {} \
        undecodable messages",
        r.duplicate_states,
        r.restarted_episodes,
        r.dropped_attempts.len(),
        r.commits,
        r.observations_from_state,
        r.undecodable
    )?;
    for (episode, attempt, slots) in &r.dropped_attempts {
        writeln!(s, "  dropped: episode {episode}, attempt {attempt}, {slots} slots")?;
    }
    Ok(s)
}

/// How the log flies: per action dimension the mean, std and the fraction of values at the box's bounds
/// (|a| ≥ 0.999, saturation), and the UAV's speed ‖(dx, dy, dz)‖ (1 = V_max), so a log that always flies
/// flat out or steers its beams off the users shows before anyone trains on it.
fn action_statistics(ds: &aeris_dataset::Dataset) -> String {
    const NAMES: [&str; 6] = ["dx", "dy", "dz", "δ₁", "δ₂", "ρ"];
    let actions: Vec<&[f32]> = ds
        .episodes
        .iter()
        .flat_map(|e| e.joint_actions.iter())
        .flat_map(|a| a.chunks(6))
        .filter(|a| a.len() == 6)
        .collect();
    let mut s = String::new();
    if actions.is_empty() {
        return s;
    }
    let n = actions.len() as f64;
    let _ = writeln!(s, "actions ({} UAV-slots): dimension, mean, std, at a bound (|a| ≥ 0.999)", actions.len());
    for (d, name) in NAMES.iter().enumerate() {
        let mean = actions.iter().map(|a| a[d] as f64).sum::<f64>() / n;
        let std = (actions.iter().map(|a| (a[d] as f64 - mean).powi(2)).sum::<f64>() / n).sqrt();
        let saturated = actions.iter().filter(|a| a[d].abs() >= 0.999).count() as f64 / n;
        let _ = writeln!(s, "  {name:<4} {mean:>8.3} {std:>8.3} {:>7.1}%", 100.0 * saturated);
    }
    let speeds: Vec<f64> =
        actions.iter().map(|a| (a[..3].iter().map(|v| (*v as f64).powi(2)).sum::<f64>()).sqrt().min(1.0)).collect();
    let mean = speeds.iter().sum::<f64>() / n;
    let full = speeds.iter().filter(|v| **v >= 0.99).count() as f64 / n;
    let hover = speeds.iter().filter(|v| **v <= 0.05).count() as f64 / n;
    let _ = writeln!(
        s,
        "speed (‖(dx, dy, dz)‖, 1 = V_max): mean {mean:.3}, at full speed {:.1}%, hovering (≤ 0.05) {:.1}%",
        100.0 * full,
        100.0 * hover
    );
    s
}
