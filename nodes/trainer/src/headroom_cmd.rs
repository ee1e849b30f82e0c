//! `trainer headroom`: how much return a log leaves in its beams (`aeris_learn::headroom`). For every log
//! slot, each UAV's best-response beams at the logged end-of-slot geometry and a joint polish (the beam
//! labels, cached), and per episode the exact open-loop return of "logged movement + those beams" paired
//! against the logged return; with `--policy`, the share of that headroom the policy's beams capture at
//! the log's states.

use crate::world_args::{LabelArgs, WorldArgs};
use aeris_learn::headroom::{captured_share, episode_returns, policy_returns, EpisodeReturns};
use aeris_learn::offline::{OfflineConfig, OfflineData};
use aeris_learn::stats::t_interval;
use anyhow::{Context, Result};
use clap::builder::PossibleValuesParser;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The world the log was flown in (the bag fixes the fleet size).
    #[command(flatten)]
    world: WorldArgs,
    /// The log: a bag folder or a lone .mcap file.
    #[arg(long)]
    bag: PathBuf,
    /// The preset whose validation split `--held-out` uses.
    #[arg(long, default_value = aeris_learn::DEFAULT_PRESET, value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
    preset: String,
    /// A policy whose beams to score at the log's states, `NAME=SPEC` or `SPEC` (a checkpoint,
    /// `heuristic`, `local-beams:BASE`); repeatable.
    #[arg(long = "policy")]
    policies: Vec<String>,
    /// Score each checkpoint on the log episodes its training held out (the validation split of the seed
    /// its training config names); a policy without one is scored on every episode.
    #[arg(long)]
    held_out: bool,
    #[command(flatten)]
    labels: LabelArgs,
    /// Write the figures as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Read a damaged bag as far as it goes instead of refusing it.
    #[arg(long)]
    salvage: bool,
}

/// A mean and its 95% t half-width over episodes (none from a single episode).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Interval {
    pub mean: f64,
    pub half_width: Option<f64>,
}

impl Interval {
    fn of(values: &[f64]) -> Self {
        let (mean, half_width) = t_interval(values);
        Interval { mean, half_width: half_width.is_finite().then_some(half_width) }
    }
}

impl std::fmt::Display for Interval {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.half_width {
            Some(h) => write!(f, "{:+.2} ± {h:.2}", self.mean),
            None => write!(f, "{:+.2}", self.mean),
        }
    }
}

#[derive(Debug, Serialize, Deserialize)]
pub struct PolicyHeadroom {
    pub name: String,
    pub policy: String,
    /// The training seed whose held-out episodes it was scored on (none: every episode).
    pub held_out_seed: Option<u64>,
    pub episodes: usize,
    pub logged_return: f64,
    pub label_return: f64,
    pub policy_return: f64,
    /// Per episode, policy − logged.
    pub paired_vs_logged: Interval,
    /// Σ(policy − logged) / Σ(labels − logged).
    pub captured: f64,
}

#[derive(Debug, Serialize, Deserialize)]
pub struct HeadroomReport {
    pub bag: PathBuf,
    pub digest: String,
    pub search: isac::BeamSearch,
    pub episodes: usize,
    pub slots: usize,
    pub labelled_slots: usize,
    /// Seconds the labels took to compute (0: read from the cache).
    pub label_seconds: f64,
    pub logged_return: f64,
    pub best_response_return: f64,
    pub label_return: f64,
    /// Per episode: labels − logged, best responses − logged, labels − best responses (the polish).
    pub headroom: Interval,
    pub best_response_gain: Interval,
    pub polish_gain: Interval,
    pub policies: Vec<PolicyHeadroom>,
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n.max(1) as f64
}

/// The training seed a checkpoint's sidecar names (`training.config.seed`), if any.
fn checkpoint_seed(spec: &str) -> Option<u64> {
    let path = spec.strip_prefix(aeris_learn::LOCAL_BEAMS).unwrap_or(spec);
    let (_, sidecar) = aeris_learn::checkpoint::checkpoint_paths(Path::new(path));
    let text = std::fs::read_to_string(sidecar).ok()?;
    let json: serde_json::Value = serde_json::from_str(&text).ok()?;
    json.pointer("/training/config/seed")?.as_u64()
}

pub fn run(args: Args) -> Result<()> {
    let cfg = OfflineConfig::preset(&args.preset)?;
    let opened =
        aeris_bag::reader::Bag::open(&args.bag).with_context(|| format!("opening bag {}", args.bag.display()))?;
    let mode = aeris_bag::reader::ReadMode::salvaging(args.salvage);
    let dataset = aeris_bag::dataset::load_dataset(&opened, mode, false)
        .with_context(|| format!("reading {}", args.bag.display()))?;
    let mut data = OfflineData::new(&dataset, cfg.validation_fraction, 1)?;
    data.world = args.world.for_bag(&args.bag, data.num_uavs)?;
    let labels = args.labels.labels(&data)?;
    let log = episode_returns(&data, &labels);
    let diff = |f: &dyn Fn(&EpisodeReturns) -> f64| Interval::of(&log.iter().map(f).collect::<Vec<_>>());
    let all: Vec<usize> = (0..log.len()).collect();
    let mut policies = Vec::new();
    // Each training seed's held-out episodes, split once per seed.
    let mut splits: std::collections::BTreeMap<u64, Vec<usize>> = std::collections::BTreeMap::new();
    for entry in &args.policies {
        let (name, spec) = entry.split_once('=').unwrap_or((entry, entry));
        let seed = args.held_out.then(|| checkpoint_seed(spec)).flatten();
        let episodes = match seed {
            Some(seed) => match splits.get(&seed) {
                Some(split) => split.clone(),
                None => {
                    let split = OfflineData::new(&dataset, cfg.validation_fraction, seed)?.held_out_episodes();
                    splits.entry(seed).or_insert(split).clone()
                }
            },
            None => all.clone(),
        };
        let returns = policy_returns(&dataset, &data, &labels, spec, &episodes)
            .with_context(|| format!("scoring the beams of `{spec}`"))?;
        let paired: Vec<f64> = episodes.iter().zip(&returns).map(|(&i, r)| r - log[i].logged).collect();
        policies.push(PolicyHeadroom {
            name: name.to_string(),
            policy: spec.to_string(),
            held_out_seed: seed,
            episodes: episodes.len(),
            logged_return: mean(episodes.iter().map(|&i| log[i].logged)),
            label_return: mean(episodes.iter().map(|&i| log[i].labels)),
            policy_return: mean(returns.iter().copied()),
            paired_vs_logged: Interval::of(&paired),
            captured: captured_share(&log, &episodes, &returns),
        });
    }
    let report = HeadroomReport {
        bag: args.bag.clone(),
        digest: data.digest.clone(),
        search: labels.search,
        episodes: log.len(),
        slots: labels.slot_count(),
        labelled_slots: labels.labelled.iter().filter(|&&l| l).count(),
        label_seconds: labels.seconds,
        logged_return: mean(log.iter().map(|e| e.logged)),
        best_response_return: mean(log.iter().map(|e| e.best_responses)),
        label_return: mean(log.iter().map(|e| e.labels)),
        headroom: diff(&|e| e.labels - e.logged),
        best_response_gain: diff(&|e| e.best_responses - e.logged),
        polish_gain: diff(&|e| e.labels - e.best_responses),
        policies,
    };
    print!("{}", table(&report));
    if let Some(out) = &args.out {
        crate::evaluate_cmd::write_json_whole(out, &report)?;
    }
    Ok(())
}

fn table(r: &HeadroomReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {} episodes, {} of {} slots labelled (logged movement, best beams at the logged end-of-slot geometry)",
        r.bag.display(),
        r.episodes,
        r.labelled_slots,
        r.slots
    );
    let _ = writeln!(s, "open-loop return per episode (mean, paired vs logged ± 95% t):");
    let _ = writeln!(s, "  logged beams        {:9.2}", r.logged_return);
    let _ = writeln!(s, "  best responses      {:9.2}  {}", r.best_response_return, r.best_response_gain);
    let _ = writeln!(s, "  + joint polish      {:9.2}  {}  (polish {})", r.label_return, r.headroom, r.polish_gain);
    for p in &r.policies {
        let scope = p.held_out_seed.map_or("every episode".to_string(), |s| format!("held out by seed {s}"));
        let _ = writeln!(
            s,
            "  {:<18}  {:9.2}  {}  captures {:5.1}% of {:.2} ({} episodes, {scope})",
            p.name,
            p.policy_return,
            p.paired_vs_logged,
            100.0 * p.captured,
            p.label_return - p.logged_return,
            p.episodes
        );
    }
    s
}
