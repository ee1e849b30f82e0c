//! `trainer critic-probe`: how well centralized critics rank one UAV's beam corrections on held-out log
//! slots, against the exact reward change the world model computes (`aeris_learn::offline::probe`).
//! Critics come from training runs (`--run`), or are fitted here on the log (`--fit`) to compare critic
//! forms and budgets with log data only.

use crate::config_cmd::offline_config;
use crate::world_args::WorldArgs;
use aeris_bag::dataset::{load_dataset, Dataset};
use aeris_bag::reader::{Bag, ReadMode};
use aeris_learn::offline::critic::IqlCritic;
use aeris_learn::offline::probe::{CriticProbe, FitPoint, ProbeReport};
use aeris_learn::offline::ranker::{Ranker, RankerKind, RankerModels, SlotRewardModel};
use aeris_learn::offline::{self, OfflineConfig, OfflineData};
use anyhow::{Context, Result};
use clap::builder::PossibleValuesParser;
use isac::WorldConfig;
use rand::SeedableRng;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    world: WorldArgs,
    /// The log (a bag folder).
    #[arg(long)]
    bag: PathBuf,
    /// Training runs (`trainer train --out`) whose critics to probe, on each run's own held-out split.
    #[arg(long)]
    run: Vec<PathBuf>,
    /// Fit a fresh IQL critic on the log and probe it after each of these step counts.
    #[arg(long, value_delimiter = ',')]
    fit: Vec<usize>,
    /// With --fit: every ranker beside the IQL critic — a reward model r̂(s, a) + γV(s'), an ensemble of
    /// them (lower confidence bound), the world model's slot reward r(s', a) + γV(s') — fitted alike.
    #[arg(long)]
    rankers: bool,
    /// With --fit: the preset and config overlay of the fitted critics.
    #[arg(long, default_value = aeris_learn::DEFAULT_PRESET, value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
    preset: String,
    #[arg(long)]
    algo_config: Option<PathBuf>,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Held-out slots probed (each gives one case per UAV).
    #[arg(long, default_value_t = 256)]
    slots: usize,
    /// Beam variants per case (the first is δ = ρ = 0).
    #[arg(long, default_value_t = 8)]
    variants: usize,
    /// κ of the uncertainty gate ΔQ > κ·|Q₁ − Q₂|, one table each.
    #[arg(long, value_delimiter = ',', default_value = "0,1")]
    kappa: Vec<f64>,
    /// Also write the figures as JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
    #[arg(long, default_value_t = 2)]
    threads: usize,
}

pub fn run(args: Args) -> Result<()> {
    let config = offline_config(&args.preset, args.algo_config.as_deref(), args.seed)?;
    aeris_learn::set_threads(args.threads);
    let world = args.world.load()?;
    print!(
        "{}",
        probe(ProbeArgs {
            bag: &args.bag,
            world: &world,
            runs: &args.run,
            fit: &args.fit,
            config,
            rankers: args.rankers,
            slots: args.slots,
            variants: args.variants,
            kappas: &args.kappa,
            out: args.out.as_deref(),
        })?
    );
    Ok(())
}

struct ProbeArgs<'a> {
    pub bag: &'a Path,
    pub world: &'a WorldConfig,
    pub runs: &'a [PathBuf],
    /// Fit fresh critics on the log and probe them after each of these step counts.
    pub fit: &'a [usize],
    /// The config of fitted critics (preset with overlay) and its seed (split and initialization).
    pub config: OfflineConfig,
    /// With `fit`: every ranker (reward model, ensemble, world-model slot reward) beside the IQL critic.
    pub rankers: bool,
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

fn probe(args: ProbeArgs) -> Result<String> {
    let bag = Bag::open(args.bag).with_context(|| format!("opening {}", args.bag.display()))?;
    let dataset = load_dataset(&bag, ReadMode::Salvage, false)?;
    let mut findings = Findings::default();
    let mut cache = None;
    probe_runs(&args, &dataset, &mut cache, &mut findings)?;
    if !args.fit.is_empty() {
        probe_fitted(&args, &dataset, &mut cache, &mut findings)?;
    }
    if findings.rows.is_empty() {
        anyhow::bail!("nothing to probe: give --run RUN (a `trainer train` folder) or --fit STEPS");
    }
    if let Some(path) = args.out {
        std::fs::write(path, serde_json::to_string_pretty(&findings.to_json())?)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    findings.markdown(&args)
}

/// What the probe found: a row per critic (or ranker and budget), the fitted critic's curve, and how
/// exactly each split's ground truth reproduced the logged rewards.
#[derive(Default)]
struct Findings {
    rows: Vec<Row>,
    fit_curve: Vec<FitPoint>,
    exactness: Vec<f64>,
}

/// The critics of every `--run`, each scored on its own split's held-out slots; the runs of one
/// training seed share their validation critic, which gets one row unless a run's differs.
fn probe_runs(
    args: &ProbeArgs,
    dataset: &Dataset,
    cache: &mut Option<Split<CriticProbe>>,
    findings: &mut Findings,
) -> Result<()> {
    let device = tch::Device::Cpu;
    let mut shared_validation: Vec<(u64, Vec<ProbeReport>)> = Vec::new();
    for run in args.runs {
        let (_, cfg) = offline::read_run(run)?;
        // The run's own split: its critics never trained on these held-out slots.
        let Split { data, probe, .. } = split_for(cache, dataset, &cfg, |d| critic_probe(dataset, d, args, cfg.seed))?;
        findings.exactness.push(probe.reward_error);
        for (label, critic) in offline::run_critics(run, data, device)? {
            let reports = probe.score(&|q| critic.twins(q.state, q.joint), data.reward_scale, args.kappas, device);
            let name = if label == offline::VALIDATION_CRITIC {
                if shared_validation.iter().any(|(s, r)| *s == cfg.seed && *r == reports) {
                    continue;
                }
                shared_validation.push((cfg.seed, reports.clone()));
                format!("seed{}, {label} (shared)", cfg.seed)
            } else {
                format!("{}, {label}", short_name(run))
            };
            findings.rows.push(Row { name, reports });
        }
    }
    Ok(())
}

/// An IQL critic fitted here on the log (and with `--rankers` every other ranker beside it, each learned
/// one on the same stream of training transitions), scored at each budget of `--fit`.
fn probe_fitted(
    args: &ProbeArgs,
    dataset: &Dataset,
    cache: &mut Option<Split<CriticProbe>>,
    findings: &mut Findings,
) -> Result<()> {
    let (cfg, device) = (&args.config, tch::Device::Cpu);
    let Split { data, probe, .. } = split_for(cache, dataset, cfg, |d| critic_probe(dataset, d, args, cfg.seed))?;
    findings.exactness.push(probe.reward_error);
    aeris_learn::seed_torch(cfg.seed);
    let mut critic = IqlCritic::new(data, cfg, device)?;
    let kinds: Vec<RankerKind> = if args.rankers { RankerKind::ALL.to_vec() } else { vec![RankerKind::Iql] };
    let mut models: Vec<(RankerKind, RankerModels)> = Vec::new();
    for &kind in &kinds {
        models.push((kind, RankerModels::new(kind, cfg.star_crdt.ensemble, data, cfg, device)?));
    }
    let slot_reward =
        if kinds.contains(&RankerKind::SlotReward) { Some(SlotRewardModel::new(data, args.world)?) } else { None };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x0960_BF17);
    let mut batch = || data.transitions(&data.sample_transition_slots(&mut rng, cfg.batch_size), device);
    let mut steps: Vec<usize> = args.fit.to_vec();
    steps.sort_unstable();
    let held_out = data.transitions(&data.validation_transitions, device);
    let mut done = 0;
    for target in steps {
        let mut train_loss = (0.0, 0usize);
        while done < target {
            let step = critic.update(&batch());
            train_loss = (train_loss.0 + step.q_loss, train_loss.1 + 1);
            for (_, m) in &mut models {
                m.update(&mut batch);
            }
            done += 1;
        }
        findings.fit_curve.push(FitPoint::measure(&critic, &held_out, data.reward_scale, done, train_loss));
        for (kind, m) in &models {
            let (critic, slot_reward) = (&critic, slot_reward.as_ref());
            let ranker = Ranker { kind: *kind, critic, models: m, slot_reward, gamma: cfg.gamma };
            let reports = probe.score(&|q| ranker.twin_scores(q), data.reward_scale, args.kappas, device);
            findings.rows.push(Row { name: format!("{}, {done} steps", kind.label()), reports });
        }
    }
    Ok(())
}

impl Findings {
    /// The fit curve (if any), then one table per uncertainty gate κ with a row per critic.
    fn markdown(&self, args: &ProbeArgs) -> Result<String> {
        let mut md = String::new();
        if !self.fit_curve.is_empty() {
            writeln!(md, "{}", FitPoint::TABLE_HEADER)?;
            for p in &self.fit_curve {
                writeln!(md, "{}", p.table_row())?;
            }
            md.push('\n');
        }
        let first = &self.rows[0].reports[0];
        writeln!(
            md,
            "Critic probe on {}: {} held-out (slot, UAV) cases × {} beam variants; ground truth recomputed \
            within {:.2e} of the logged reward.\n",
            args.bag.display(),
            first.cases,
            first.variants,
            self.exactness.iter().copied().fold(0.0, f64::max)
        )?;
        for (i, kappa) in args.kappas.iter().enumerate() {
            writeln!(md, "Uncertainty gate κ = {kappa}:\n\n{}", ProbeReport::TABLE_HEADER)?;
            for row in &self.rows {
                writeln!(md, "{}", row.reports[i].table_row(&row.name))?;
            }
            md.push('\n');
        }
        Ok(md)
    }

    fn to_json(&self) -> serde_json::Value {
        let critics: Vec<_> =
            self.rows.iter().map(|r| serde_json::json!({ "critic": r.name, "reports": r.reports })).collect();
        if self.fit_curve.is_empty() {
            serde_json::json!(critics)
        } else {
            serde_json::json!({ "fit_curve": self.fit_curve, "critics": critics })
        }
    }
}
