//! `trainer critic-probe`: how well centralized critics rank one UAV's beam corrections on held-out log
//! slots, against the exact reward change the world model computes (`aeris_learn::offline::probe`).
//! Critics come from training runs (`--run`), or are fitted here on the log (`--fit`) to compare critic
//! forms and budgets with log data only.

use aeris_bag::dataset::{load_dataset, Dataset};
use aeris_bag::reader::{Bag, ReadMode};
use aeris_learn::offline::critic::{IqlCritic, RewardModel};
use aeris_learn::offline::probe::{CriticProbe, ProbeReport};
use aeris_learn::offline::{self, OfflineConfig, OfflineData};
use anyhow::{Context, Result};
use isac::WorldConfig;
use rand::SeedableRng;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub struct ProbeArgs<'a> {
    pub bag: &'a Path,
    pub world: &'a WorldConfig,
    pub runs: &'a [PathBuf],
    /// Fit fresh critics on the log and probe them after each of these step counts.
    pub fit: &'a [usize],
    /// The config of fitted critics (preset with overlay) and its seed (split and initialization).
    pub config: OfflineConfig,
    pub reward_model: bool,
    pub slots: usize,
    pub variants: usize,
    pub kappas: &'a [f64],
    pub out: Option<&'a Path>,
}

struct Row {
    name: String,
    reports: Vec<ProbeReport>,
}

/// The split of one (validation_fraction, seed) and a probe built on it: all that `OfflineData::new` and
/// the probes read of a config, so the runs of one training seed share one build (critic and actor probes).
pub struct Split<P> {
    key: (u64, u64),
    pub data: OfflineData,
    pub probe: P,
}

/// The cached split for `cfg`, rebuilt (with `make` for its probe) when the key changes.
pub fn split_for<'s, P>(
    cache: &'s mut Option<Split<P>>,
    dataset: &Dataset,
    cfg: &OfflineConfig,
    make: impl FnOnce(&OfflineData) -> Result<P>,
) -> Result<&'s Split<P>> {
    let key = (cfg.validation_fraction.to_bits(), cfg.seed);
    if cache.as_ref().is_none_or(|s| s.key != key) {
        let data = OfflineData::new(dataset, cfg.validation_fraction, cfg.seed)?;
        let probe = make(&data)?;
        *cache = Some(Split { key, data, probe });
    }
    Ok(cache.as_ref().expect("just built"))
}

fn critic_probe(dataset: &Dataset, data: &OfflineData, args: &ProbeArgs, seed: u64) -> Result<CriticProbe> {
    Ok(CriticProbe::new(dataset, data, args.world, args.slots, args.variants, seed)?)
}

/// `method/seedN` of a pipeline run folder (its last two components).
fn short_name(run: &Path) -> String {
    let parts: Vec<String> =
        run.components().rev().take(2).map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
    parts.into_iter().rev().collect::<Vec<_>>().join("/")
}

pub fn run(args: ProbeArgs) -> Result<String> {
    let bag = Bag::open(args.bag).with_context(|| format!("opening {}", args.bag.display()))?;
    let dataset = load_dataset(&bag, ReadMode::Salvage, false)?;
    let device = tch::Device::Cpu;
    let mut rows = Vec::new();
    let mut exactness = Vec::new();
    let mut cache = None;
    for run in args.runs {
        let (_, cfg) = offline::read_run(run)?;
        // The run's own split: its critics never trained on these held-out slots.
        let Split { data, probe, .. } =
            split_for(&mut cache, &dataset, &cfg, |d| critic_probe(&dataset, d, &args, cfg.seed))?;
        exactness.push(probe.reward_error);
        for (label, critic) in offline::run_critics(run, data, device)? {
            let reports = probe.score(&|s, _, a| critic.q_target.forward(s, a), data.reward_scale, args.kappas, device);
            rows.push(Row { name: format!("{}, {label}", short_name(run)), reports });
        }
    }
    if !args.fit.is_empty() {
        let cfg = &args.config;
        let Split { data, probe, .. } =
            split_for(&mut cache, &dataset, cfg, |d| critic_probe(&dataset, d, &args, cfg.seed))?;
        exactness.push(probe.reward_error);
        aeris_learn::seed_torch(cfg.seed);
        let mut critic = IqlCritic::new(data.state_len, data.joint_action_len(), cfg, device)?;
        let mut reward = Vec::new();
        if args.reward_model {
            for on_next_state in [false, true] {
                reward.push(RewardModel::new(data.state_len, data.joint_action_len(), cfg, on_next_state, device)?);
            }
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x0960_BF17);
        let mut done = 0;
        let mut steps: Vec<usize> = args.fit.to_vec();
        steps.sort_unstable();
        for target in steps {
            while done < target {
                let b = data.transitions(&data.sample_slots(&mut rng, cfg.batch_size), device);
                critic.update(&b);
                for r in &mut reward {
                    r.update(&b);
                }
                done += 1;
            }
            let reports = probe.score(&|s, _, a| critic.q_target.forward(s, a), data.reward_scale, args.kappas, device);
            rows.push(Row { name: format!("IQL critic, {done} steps"), reports });
            for r in &reward {
                let reports = probe.score(&|s, s2, a| r.forward(s, s2, a), data.reward_scale, args.kappas, device);
                let input = if r.on_next_state { "r̂(s', a)" } else { "r̂(s, a)" };
                rows.push(Row { name: format!("one-step reward model {input}, {done} steps"), reports });
            }
        }
    }
    if rows.is_empty() {
        anyhow::bail!("nothing to probe: give --run RUN (a `trainer train` folder) or --fit STEPS");
    }
    let mut md = String::new();
    let first = &rows[0].reports[0];
    writeln!(
        md,
        "Critic probe on {}: {} held-out (slot, UAV) cases × {} beam variants; ground truth recomputed \
        within {:.2e} of the logged reward.\n",
        args.bag.display(),
        first.cases,
        first.variants,
        exactness.iter().copied().fold(0.0, f64::max)
    )?;
    for (i, kappa) in args.kappas.iter().enumerate() {
        writeln!(md, "Uncertainty gate κ = {kappa}:\n\n{}", ProbeReport::TABLE_HEADER)?;
        for row in &rows {
            writeln!(md, "{}", row.reports[i].table_row(&row.name))?;
        }
        md.push('\n');
    }
    if let Some(path) = args.out {
        let json: Vec<_> = rows.iter().map(|r| serde_json::json!({ "critic": r.name, "reports": r.reports })).collect();
        std::fs::write(path, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(md)
}
