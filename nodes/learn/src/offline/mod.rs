//! Offline policy improvement from a frozen log (docs/learning.md "Learning"): STAR-CRDT and the seven baselines, one
//! file each behind [`OfflineAlgorithm`], every hyperparameter in [`OfflineConfig`] with the paper's names, and one
//! driver ([`train`]) that runs any of them the same way: same log, same gradient-step budget, the same log-only
//! validation criterion for the best checkpoint, a training curve, resumable state.

pub mod actor_probe;
pub mod actors;
pub mod bc;
pub mod config;
pub mod crdt;
pub mod critic;
pub mod crr;
pub mod data;
pub mod dt;
pub mod omar;
pub mod omiga;
pub mod probe;
pub mod ranker;
pub mod star_crdt;
pub mod td3_bc;

pub use config::OfflineConfig;
pub use data::OfflineData;

use crate::LearnError;
use critic::IqlCritic;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{nn, Device, Kind, Tensor};

/// Named scalar losses of one step, e.g. `("q_loss", 0.3)`.
pub type Losses = Vec<(&'static str, f64)>;

/// Every method in the comparison, in the report's order.
/// `star_crdt_iql` is the ablation: STAR-CRDT ranking with the paper's centralized IQL critic whatever
/// ranker the preset chose (see [`algorithm_config`]).
/// `bc_labels` is BC on the log's beam labels, STAR-CRDT's companion: what the labels give without the rest.
pub const ALGORITHMS: [&str; 10] =
    ["star_crdt", "star_crdt_iql", "crdt", "dt", "bc", "bc_labels", "td3_bc", "crr", "omiga", "omar"];

/// Whether algorithm `name` with `cfg` trains on the log's beam labels (`aeris_learn::labels`), which the
/// driver must then attach to the data.
pub fn needs_labels(name: &str, cfg: &OfflineConfig) -> bool {
    let cfg = algorithm_config(name, cfg);
    name == "bc_labels"
        || (matches!(name, "star_crdt" | "star_crdt_iql") && cfg.star_crdt.teacher == config::TeacherSource::Labels)
}

/// The config algorithm `name` runs with: `cfg`, except that the `star_crdt_iql` ablation is the paper's
/// STAR-CRDT whatever the preset chose: the candidate search ranked by the IQL critic, Table I's trust
/// 0.35 → 0.45 anchored at the logged action. Training saves this one, so a run's `config.json` says what
/// it ran.
pub fn algorithm_config(name: &str, cfg: &OfflineConfig) -> OfflineConfig {
    let mut cfg = cfg.clone();
    if name == "star_crdt_iql" {
        let paper = config::StarCrdtConfig::default();
        let star = &mut cfg.star_crdt;
        star.ranker = ranker::RankerKind::Iql;
        star.teacher = paper.teacher;
        star.tau_max_start = paper.tau_max_start;
        star.tau_max_end = paper.tau_max_end;
        star.anchor_trust = paper.anchor_trust;
    }
    cfg
}

/// What the driver needs from an algorithm.
pub trait OfflineAlgorithm {
    fn name(&self) -> &'static str;
    /// One gradient step of every network the algorithm trains. `progress` ∈ [0, 1] is the fraction of the
    /// budget done (for λ and trust schedules).
    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, progress: f64) -> Result<Losses, LearnError>;
    /// One gradient step of the algorithm's critics alone, on targets that do not involve its actor (IQL's
    /// V, or Q of the log's own next action): `critic_pretrain_steps` of them run before the actor's first
    /// step, so no actor follows an untrained critic. An algorithm without critics does nothing.
    fn critic_pretrain_step(&mut self, _data: &OfflineData, _rng: &mut ChaCha8Rng) -> Result<Losses, LearnError> {
        Ok(Vec::new())
    }
    /// The deterministic joint action `[V, M, 6]` the actor takes at `slots`, from the history a deployed
    /// actor would have there.
    fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor;
    /// Writes the deployable actor checkpoint.
    fn save_actor(&self, data: &OfflineData, training: serde_json::Value, path: &Path) -> Result<PathBuf, LearnError>;
    /// Every network (actor, critics, targets) for the resumable state.
    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)>;
    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)>;
    /// Called after a resume with the number of steps already done.
    fn resume_at(&mut self, _steps: usize) {}
    /// The losses a smoke run on a small log must bring down (the supervised and TD regressions).
    fn falling_losses(&self) -> &'static [&'static str];
}

/// Builds algorithm `name` (one of [`ALGORITHMS`]).
pub fn build(
    name: &str,
    cfg: &OfflineConfig,
    data: &OfflineData,
    device: Device,
) -> Result<Box<dyn OfflineAlgorithm>, LearnError> {
    Ok(match name {
        "star_crdt" => Box::new(star_crdt::StarCrdt::new(cfg, data, device, star_crdt::Variant::StarCrdt)?),
        "star_crdt_iql" => Box::new(star_crdt::StarCrdt::new(
            &algorithm_config(name, cfg),
            data,
            device,
            star_crdt::Variant::StarCrdtIql,
        )?),
        "crdt" => Box::new(crdt::new(cfg, data, device)?),
        "dt" => Box::new(dt::Dt::new(cfg, data, device)?),
        "bc" => Box::new(bc::Bc::new(cfg, data, device)?),
        "bc_labels" => Box::new(bc::Bc::on_labels(cfg, data, device)?),
        "td3_bc" => Box::new(td3_bc::Td3Bc::new(cfg, data, device)?),
        "crr" => Box::new(crr::Crr::new(cfg, data, device)?),
        "omiga" => Box::new(omiga::Omiga::new(cfg, data, device)?),
        "omar" => Box::new(omar::Omar::new(cfg, data, device)?),
        other => {
            return Err(LearnError::InvalidConfig(format!(
                "unknown algorithm `{other}` (one of {})",
                ALGORITHMS.join(", ")
            )))
        }
    })
}

/// One row of the training curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub step: usize,
    pub seconds: f64,
    /// Each loss averaged over the steps since the previous row.
    pub losses: BTreeMap<String, f64>,
    /// The log-only validation criterion (higher is better), see [`Validator`].
    pub validation_score: f64,
    /// Mean ‖â − a^β‖² on the validation slots (how far the actor moved from the log).
    pub validation_action_mse: f64,
}

/// What a step reports to a progress bar or a ROS 2 topic.
pub struct Progress<'a> {
    pub step: usize,
    pub total: usize,
    pub losses: &'a Losses,
    pub steps_per_second: f64,
    pub validation_score: Option<f64>,
    pub best_validation_score: Option<f64>,
    pub done: bool,
}

/// The resumable part of a run, next to the networks in `RUN/state/`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct RunState {
    algorithm: String,
    config: OfflineConfig,
    step: usize,
    seconds: f64,
    curve: Vec<CurvePoint>,
    best_step: Option<usize>,
    best_score: Option<f64>,
    done: bool,
    /// The critics' pre-fit is finished (and saved); a run interrupted during it starts it again.
    #[serde(default)]
    critics_pretrained: bool,
    /// The pre-fit's losses averaged over its last tenth (how far the critics got before the actor moved).
    #[serde(default)]
    critic_pretrain_losses: BTreeMap<String, f64>,
}

pub struct OfflineOutcome {
    pub curve: Vec<CurvePoint>,
    pub best: PathBuf,
    pub best_step: usize,
    pub best_score: f64,
    pub last: PathBuf,
    /// Steps done in this call (0 when the run folder was already finished).
    pub steps_run: usize,
    pub resumed_from: Option<usize>,
    pub seconds: f64,
}

/// The log-only checkpoint criterion shared by every method: a separate IQL critic fitted once on the
/// training episodes scores the actor's joint action on held-out validation slots,
/// `score = mean_s [min_j Q̄_j(s, π(h)) − V(s)]` — the actor's estimated advantage over the log's own
/// value there. No evaluation episode, road map or simulator is used.
pub struct Validator {
    pub critic: IqlCritic,
    slots: Vec<usize>,
    state: Tensor,
    logged: Tensor,
}

impl Validator {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        let critic = IqlCritic::new(data, cfg, device)?;
        let slots = data.validation_slots(cfg.validation_slots, cfg.seed);
        let b = data.transitions(&slots, device);
        Ok(Validator { critic, slots, state: b.state, logged: b.action })
    }

    /// Fits the critic (seeded stream of its own, so it is the same whichever algorithm follows).
    pub fn fit(&mut self, cfg: &OfflineConfig, data: &OfflineData, device: Device) {
        let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x7A11_DA7E);
        for _ in 0..cfg.critic_pretrain_steps {
            let b = data.transitions(&data.sample_transition_slots(&mut rng, cfg.batch_size), device);
            self.critic.update(&b);
        }
    }

    /// (score, action MSE to the log) of `algo` on the validation slots.
    pub fn score(&self, algo: &dyn OfflineAlgorithm, data: &OfflineData) -> (f64, f64) {
        tch::no_grad(|| {
            let joint = algo.act(data, &self.slots).reshape([self.slots.len() as i64, -1]);
            let score = self.critic.advantage(&self.state, &joint).mean(Kind::Float).double_value(&[]);
            let mse = (&joint - &self.logged)
                .square()
                .sum_dim_intlist(1, false, Kind::Float)
                .mean(Kind::Float)
                .double_value(&[])
                / data.num_uavs as f64;
            (score, mse)
        })
    }
}

/// The algorithm and config of a run folder (`trainer train --out`), from its resumable state.
pub fn read_run(run: &Path) -> Result<(String, OfflineConfig), LearnError> {
    let path = run.join("state").join("run.json");
    let bad = |reason: String| LearnError::Checkpoint { path: path.display().to_string(), reason };
    let text = std::fs::read_to_string(&path).map_err(|e| bad(format!("not a training run: {e}")))?;
    let state: RunState = serde_json::from_str(&text).map_err(|e| bad(format!("unreadable run state: {e}")))?;
    Ok((state.algorithm, state.config))
}

/// The label [`run_critics`] gives the validation critic (fitted once per training seed's split).
pub const VALIDATION_CRITIC: &str = "validation critic";

/// The IQL critics a run folder holds, as of its last saved state: the log-only validation critic every
/// run fits, and the algorithm's own where it is an IQL critic (STAR-CRDT, CRDT).
pub fn run_critics(
    run: &Path,
    data: &OfflineData,
    device: Device,
) -> Result<Vec<(&'static str, IqlCritic)>, LearnError> {
    let (algorithm, cfg) = read_run(run)?;
    let state = run.join("state");
    let mut critics = Vec::new();
    for (label, prefix, owned) in [
        (VALIDATION_CRITIC, "validation_", true),
        ("run critic", "algo_", matches!(algorithm.as_str(), "star_crdt" | "star_crdt_iql" | "crdt")),
    ] {
        if !owned {
            continue;
        }
        let mut critic = IqlCritic::new(data, &cfg, device)?;
        load_stores(&state, prefix, critic.stores_mut())?;
        critics.push((label, critic));
    }
    Ok(critics)
}

fn save_stores(dir: &Path, prefix: &str, stores: Vec<(&'static str, &nn::VarStore)>) -> Result<(), LearnError> {
    for (name, vs) in stores {
        let path = dir.join(format!("{prefix}{name}.safetensors"));
        vs.save(&path)
            .map_err(|e| LearnError::Checkpoint { path: path.display().to_string(), reason: e.to_string() })?;
    }
    Ok(())
}

fn load_stores(dir: &Path, prefix: &str, stores: Vec<(&'static str, &mut nn::VarStore)>) -> Result<(), LearnError> {
    for (name, vs) in stores {
        let path = dir.join(format!("{prefix}{name}.safetensors"));
        vs.load(&path).map_err(|e| LearnError::Checkpoint {
            path: path.display().to_string(),
            reason: format!("cannot resume: {e}"),
        })?;
    }
    Ok(())
}

fn write_atomically(path: &Path, text: &str) -> Result<(), LearnError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| LearnError::Checkpoint { path: path.display().to_string(), reason: e.to_string() })
}

/// Trains `algorithm` on `data` into `out` (`best.*`, `last.*` actor checkpoints, `state/` to resume).
/// A folder holding an unfinished run of the same algorithm and config resumes from its last state; a
/// finished one is returned as it is; a different config is refused.
pub fn train(
    data: &OfflineData,
    algorithm: &str,
    cfg: &OfflineConfig,
    out: &Path,
    device: Device,
    progress: &mut dyn FnMut(&Progress),
) -> Result<OfflineOutcome, LearnError> {
    let cfg = &algorithm_config(algorithm, cfg);
    cfg.validate()?;
    let io =
        |e: std::io::Error, p: &Path| LearnError::Checkpoint { path: p.display().to_string(), reason: e.to_string() };
    let state_dir = out.join("state");
    std::fs::create_dir_all(&state_dir).map_err(|e| io(e, &state_dir))?;
    let state_file = state_dir.join("run.json");
    let previous: Option<RunState> = match std::fs::read_to_string(&state_file) {
        Ok(text) => Some(serde_json::from_str(&text).map_err(|e| LearnError::Checkpoint {
            path: state_file.display().to_string(),
            reason: format!("unreadable run state: {e}"),
        })?),
        Err(_) => None,
    };
    if let Some(p) = &previous {
        if p.algorithm != algorithm || p.config != *cfg {
            return Err(LearnError::Resume(format!(
                "{} holds a run of `{}` with another config; pick a new --out (or delete it) to start over",
                out.display(),
                p.algorithm
            )));
        }
    }
    let training = serde_json::json!({ "algorithm": algorithm, "config": cfg, "reward_scale": data.reward_scale, "return_scale": data.return_scale,
        "train_episodes": data.train_episodes, "validation_episodes": data.validation_episodes });
    let (best_path, last_path) = (out.join("best"), out.join("last"));

    crate::seed_torch(cfg.seed);
    let mut validator = Validator::new(cfg, data, device)?;
    let mut algo = build(algorithm, cfg, data, device)?;
    let mut run = match previous {
        Some(p) => {
            load_stores(&state_dir, "validation_", validator.critic.stores_mut())?;
            load_stores(&state_dir, "algo_", algo.stores_mut())?;
            algo.resume_at(p.step);
            p
        }
        None => {
            validator.fit(cfg, data, device);
            save_stores(&state_dir, "validation_", validator.critic.stores())?;
            RunState {
                algorithm: algorithm.into(),
                config: cfg.clone(),
                step: 0,
                seconds: 0.0,
                curve: Vec::new(),
                best_step: None,
                best_score: None,
                done: false,
                critics_pretrained: false,
                critic_pretrain_losses: BTreeMap::new(),
            }
        }
    };
    if !run.critics_pretrained {
        let mut pretrain_rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xC121_7105);
        crate::seed_torch(cfg.seed ^ 0xC121_7105);
        let tail = cfg.critic_pretrain_steps - cfg.critic_pretrain_steps / 10;
        let mut sums: BTreeMap<&'static str, (f64, usize)> = BTreeMap::new();
        for i in 0..cfg.critic_pretrain_steps {
            let losses = algo.critic_pretrain_step(data, &mut pretrain_rng)?;
            if let Some((name, v)) = losses.iter().find(|(_, v)| !v.is_finite()) {
                let (algorithm, loss, step) = (algorithm.to_string(), format!("critic pre-fit loss `{name}`"), i + 1);
                return Err(LearnError::Diverged { algorithm, loss, value: *v, step });
            }
            if i >= tail {
                for (name, v) in losses {
                    let e = sums.entry(name).or_insert((0.0, 0));
                    e.0 += v;
                    e.1 += 1;
                }
            }
        }
        run.critic_pretrain_losses = sums.iter().map(|(k, (s, n))| (k.to_string(), s / *n as f64)).collect();
        run.critics_pretrained = true;
        save_stores(&state_dir, "algo_", algo.stores())?;
        write_atomically(&state_file, &serde_json::to_string_pretty(&run).expect("run state serializes"))?;
    }
    let resumed_from = (run.step > 0 && !run.done).then_some(run.step);
    let first_step = run.step;
    let started = Instant::now();
    let seconds_before = run.seconds;
    let mut sums: BTreeMap<&'static str, (f64, usize)> = BTreeMap::new();
    let mut losses: Losses = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    while run.step < cfg.gradient_steps {
        if run.step.is_multiple_of(cfg.checkpoint_every) {
            // Each segment between saved states draws from its own seeded streams, so a resumed run samples
            // exactly what the uninterrupted one would have.
            let segment = (run.step / cfg.checkpoint_every) as u64;
            rng = ChaCha8Rng::seed_from_u64(cfg.seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(segment));
            crate::seed_torch(cfg.seed.wrapping_add(segment.wrapping_mul(7919)));
        }
        losses = algo.train_step(data, &mut rng, run.step as f64 / cfg.gradient_steps as f64)?;
        if let Some((name, v)) = losses.iter().find(|(_, v)| !v.is_finite()) {
            let (algorithm, loss, step) = (algorithm.to_string(), format!("loss `{name}`"), run.step + 1);
            return Err(LearnError::Diverged { algorithm, loss, value: *v, step });
        }
        run.step += 1;
        for (name, v) in &losses {
            let e = sums.entry(name).or_insert((0.0, 0));
            e.0 += v;
            e.1 += 1;
        }
        let seconds = seconds_before + started.elapsed().as_secs_f64();
        let mut validated = None;
        if run.step.is_multiple_of(cfg.validate_every) || run.step == cfg.gradient_steps {
            let (score, mse) = validator.score(algo.as_ref(), data);
            run.curve.push(CurvePoint {
                step: run.step,
                seconds,
                losses: sums.iter().map(|(k, (s, n))| (k.to_string(), s / *n as f64)).collect(),
                validation_score: score,
                validation_action_mse: mse,
            });
            sums.clear();
            if run.best_score.is_none_or(|b| score > b) {
                run.best_score = Some(score);
                run.best_step = Some(run.step);
                algo.save_actor(data, training.clone(), &best_path)?;
            }
            validated = Some(score);
        }
        run.seconds = seconds;
        if run.step.is_multiple_of(cfg.checkpoint_every) || run.step == cfg.gradient_steps {
            save_stores(&state_dir, "algo_", algo.stores())?;
            run.done = run.step == cfg.gradient_steps;
            if run.done {
                algo.save_actor(data, training.clone(), &last_path)?;
            }
            write_atomically(&state_file, &serde_json::to_string_pretty(&run).expect("run state serializes"))?;
        }
        let done_here = run.step - first_step;
        progress(&Progress {
            step: run.step,
            total: cfg.gradient_steps,
            losses: &losses,
            steps_per_second: done_here as f64 / started.elapsed().as_secs_f64().max(1e-9),
            validation_score: validated.or(run.curve.last().map(|p| p.validation_score)),
            best_validation_score: run.best_score,
            done: run.step == cfg.gradient_steps,
        });
    }
    if !run.done {
        // Reached with a finished state whose flag was not written (cannot happen) or an empty budget.
        return Err(LearnError::Resume(format!("{algorithm}: run ended at step {} without finishing", run.step)));
    }
    let _ = losses;
    Ok(OfflineOutcome {
        best: crate::checkpoint::checkpoint_paths(&best_path).0,
        best_step: run.best_step.unwrap_or(run.step),
        best_score: run.best_score.unwrap_or(f64::NAN),
        last: crate::checkpoint::checkpoint_paths(&last_path).0,
        steps_run: run.step - first_step,
        resumed_from,
        seconds: run.seconds,
        curve: run.curve,
    })
}
