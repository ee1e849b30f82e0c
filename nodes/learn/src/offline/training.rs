//! The training driver: runs any [`OfflineAlgorithm`] the same way — same log, same gradient-step budget,
//! the same log-only validation criterion for the best checkpoint, a training curve, and a run folder
//! that an interrupted run resumes from.

use super::algorithm::{Losses, OfflineAlgorithm};
use super::config::OfflineConfig;
use super::critic::IqlCritic;
use super::data::OfflineData;
use super::registry;
use crate::{load_stores, save_stores, write_atomically, LearnError};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::{Device, Kind, Tensor};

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

impl RunState {
    fn new(algorithm: &str, cfg: &OfflineConfig) -> Self {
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
    let path = RunFolder::at(run).state_file();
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
    let state = RunFolder::at(run).state;
    let mut critics = Vec::new();
    for (label, prefix, owned) in [
        (VALIDATION_CRITIC, "validation_", true),
        ("run critic", "algo_", registry::algorithm(&algorithm)?.owns_iql_critic),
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
    let cfg = &registry::algorithm_config(algorithm, cfg);
    cfg.validate()?;
    let folder = RunFolder::open(out)?;
    let previous = folder.previous_run(algorithm, cfg)?;
    crate::seed_torch(cfg.seed);
    let mut validator = Validator::new(cfg, data, device)?;
    let mut algo = registry::build(algorithm, cfg, data, device)?;
    let mut run = match previous {
        Some(previous) => {
            load_stores(&folder.state, "validation_", validator.critic.stores_mut())?;
            load_stores(&folder.state, "algo_", algo.stores_mut())?;
            algo.resume_at(previous.step);
            previous
        }
        None => {
            validator.fit(cfg, data, device);
            save_stores(&folder.state, "validation_", validator.critic.stores())?;
            RunState::new(algorithm, cfg)
        }
    };
    if !run.critics_pretrained {
        run.critic_pretrain_losses = pretrain_critics(algo.as_mut(), algorithm, cfg, data)?;
        run.critics_pretrained = true;
        save_stores(&folder.state, "algo_", algo.stores())?;
        folder.write_state(&run)?;
    }
    let training = serde_json::json!({ "algorithm": algorithm, "config": cfg, "reward_scale": data.reward_scale,
        "return_scale": data.return_scale, "train_episodes": data.train_episodes,
        "validation_episodes": data.validation_episodes });
    let mut actor = ActorTraining { data, cfg, folder, validator, algo, run, training };
    actor.run(progress)
}

/// The critics' pre-fit before the actor's first step (`critic_pretrain_steps`, on a seeded stream of its
/// own); returns its losses averaged over its last tenth (how far the critics got before the actor moved).
fn pretrain_critics(
    algo: &mut dyn OfflineAlgorithm,
    algorithm: &str,
    cfg: &OfflineConfig,
    data: &OfflineData,
) -> Result<BTreeMap<String, f64>, LearnError> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xC121_7105);
    crate::seed_torch(cfg.seed ^ 0xC121_7105);
    let tail = cfg.critic_pretrain_steps - cfg.critic_pretrain_steps / 10;
    let mut means = LossMeans::default();
    for i in 0..cfg.critic_pretrain_steps {
        let losses = algo.critic_pretrain_step(data, &mut rng)?;
        refuse_non_finite(&losses, algorithm, "critic pre-fit loss", i + 1)?;
        if i >= tail {
            means.add(&losses);
        }
    }
    Ok(means.take())
}

/// The actor's steps of one run, from wherever its state stands to the end of the budget.
struct ActorTraining<'a> {
    data: &'a OfflineData,
    cfg: &'a OfflineConfig,
    folder: RunFolder,
    validator: Validator,
    algo: Box<dyn OfflineAlgorithm>,
    run: RunState,
    /// What every actor checkpoint's sidecar says of its training.
    training: serde_json::Value,
}

impl ActorTraining<'_> {
    fn run(&mut self, progress: &mut dyn FnMut(&Progress)) -> Result<OfflineOutcome, LearnError> {
        let resumed_from = (self.run.step > 0 && !self.run.done).then_some(self.run.step);
        let (first_step, started, seconds_before) = (self.run.step, Instant::now(), self.run.seconds);
        let mut means = LossMeans::default();
        let mut rng = self.segment_rng();
        while self.run.step < self.cfg.gradient_steps {
            if self.run.step.is_multiple_of(self.cfg.checkpoint_every) {
                rng = self.segment_rng();
            }
            let fraction_done = self.run.step as f64 / self.cfg.gradient_steps as f64;
            let losses = self.algo.train_step(self.data, &mut rng, fraction_done)?;
            refuse_non_finite(&losses, &self.run.algorithm, "loss", self.run.step + 1)?;
            self.run.step += 1;
            means.add(&losses);
            self.run.seconds = seconds_before + started.elapsed().as_secs_f64();
            let done = self.run.step == self.cfg.gradient_steps;
            let validated = if self.run.step.is_multiple_of(self.cfg.validate_every) || done {
                Some(self.validate(&mut means)?)
            } else {
                None
            };
            if self.run.step.is_multiple_of(self.cfg.checkpoint_every) || done {
                self.checkpoint()?;
            }
            progress(&Progress {
                step: self.run.step,
                total: self.cfg.gradient_steps,
                losses: &losses,
                steps_per_second: (self.run.step - first_step) as f64 / started.elapsed().as_secs_f64().max(1e-9),
                validation_score: validated.or(self.run.curve.last().map(|p| p.validation_score)),
                best_validation_score: self.run.best_score,
                done,
            });
        }
        if !self.run.done {
            // Reached only with an empty budget: a finished state always has its flag written.
            let (algorithm, step) = (&self.run.algorithm, self.run.step);
            return Err(LearnError::Resume(format!("{algorithm}: run ended at step {step} without finishing")));
        }
        Ok(OfflineOutcome {
            best: crate::checkpoint::checkpoint_paths(&self.folder.best).0,
            best_step: self.run.best_step.unwrap_or(self.run.step),
            best_score: self.run.best_score.unwrap_or(f64::NAN),
            last: crate::checkpoint::checkpoint_paths(&self.folder.last).0,
            steps_run: self.run.step - first_step,
            resumed_from,
            seconds: self.run.seconds,
            curve: std::mem::take(&mut self.run.curve),
        })
    }

    /// The sampling streams of the segment (between two saved states) that starts at this step: each
    /// segment draws from its own seeded streams, so a resumed run samples exactly what the uninterrupted
    /// one would have.
    fn segment_rng(&self) -> ChaCha8Rng {
        let (seed, segment) = (self.cfg.seed, (self.run.step / self.cfg.checkpoint_every) as u64);
        crate::seed_torch(seed.wrapping_add(segment.wrapping_mul(7919)));
        ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15).wrapping_add(segment))
    }

    /// Scores the actor, adds a curve row (the losses averaged since the last one) and keeps it as `best`
    /// when it scores highest so far.
    fn validate(&mut self, means: &mut LossMeans) -> Result<f64, LearnError> {
        let (score, mse) = self.validator.score(self.algo.as_ref(), self.data);
        let (step, seconds) = (self.run.step, self.run.seconds);
        let row =
            CurvePoint { step, seconds, losses: means.take(), validation_score: score, validation_action_mse: mse };
        self.run.curve.push(row);
        if self.run.best_score.is_none_or(|best| score > best) {
            self.run.best_score = Some(score);
            self.run.best_step = Some(step);
            self.algo.save_actor(self.data, self.training.clone(), &self.folder.best)?;
        }
        Ok(score)
    }

    /// Saves the resumable state (and, at the end of the budget, the `last` actor).
    fn checkpoint(&mut self) -> Result<(), LearnError> {
        save_stores(&self.folder.state, "algo_", self.algo.stores())?;
        self.run.done = self.run.step == self.cfg.gradient_steps;
        if self.run.done {
            self.algo.save_actor(self.data, self.training.clone(), &self.folder.last)?;
        }
        self.folder.write_state(&self.run)
    }
}

/// A run folder: `best.*`, `last.*` and the resumable `state/`.
struct RunFolder {
    out: PathBuf,
    state: PathBuf,
    best: PathBuf,
    last: PathBuf,
}

impl RunFolder {
    /// The paths of the run folder `out`, as they are.
    fn at(out: &Path) -> Self {
        let (state, best, last) = (out.join("state"), out.join("best"), out.join("last"));
        RunFolder { out: out.to_path_buf(), state, best, last }
    }

    /// The run folder `out`, its `state/` created.
    fn open(out: &Path) -> Result<Self, LearnError> {
        let folder = Self::at(out);
        std::fs::create_dir_all(&folder.state)
            .map_err(|e| LearnError::Checkpoint { path: folder.state.display().to_string(), reason: e.to_string() })?;
        Ok(folder)
    }

    fn state_file(&self) -> PathBuf {
        self.state.join("run.json")
    }

    /// The state of the run the folder holds, if any; a run of another algorithm or config is refused.
    fn previous_run(&self, algorithm: &str, cfg: &OfflineConfig) -> Result<Option<RunState>, LearnError> {
        let path = self.state_file();
        let Ok(text) = std::fs::read_to_string(&path) else { return Ok(None) };
        let previous: RunState = serde_json::from_str(&text).map_err(|e| LearnError::Checkpoint {
            path: path.display().to_string(),
            reason: format!("unreadable run state: {e}"),
        })?;
        if previous.algorithm != algorithm || previous.config != *cfg {
            return Err(LearnError::Resume(format!(
                "{} holds a run of `{}` with another config; pick a new --out (or delete it) to start over",
                self.out.display(),
                previous.algorithm
            )));
        }
        Ok(Some(previous))
    }

    fn write_state(&self, run: &RunState) -> Result<(), LearnError> {
        write_atomically(&self.state_file(), &serde_json::to_string_pretty(run).expect("run state serializes"))
    }
}

/// Each loss averaged over the steps since the last [`LossMeans::take`].
#[derive(Default)]
struct LossMeans(BTreeMap<&'static str, (f64, usize)>);

impl LossMeans {
    fn add(&mut self, losses: &Losses) {
        for (name, v) in losses {
            let e = self.0.entry(name).or_insert((0.0, 0));
            e.0 += v;
            e.1 += 1;
        }
    }

    fn take(&mut self) -> BTreeMap<String, f64> {
        std::mem::take(&mut self.0).into_iter().map(|(k, (s, n))| (k.to_string(), s / n as f64)).collect()
    }
}

/// A non-finite loss ends the run, naming the loss and the step (`what` says which kind of step).
fn refuse_non_finite(losses: &Losses, algorithm: &str, what: &str, step: usize) -> Result<(), LearnError> {
    match losses.iter().find(|(_, v)| !v.is_finite()) {
        Some((name, v)) => Err(LearnError::Diverged {
            algorithm: algorithm.to_string(),
            loss: format!("{what} `{name}`"),
            value: *v,
            step,
        }),
        None => Ok(()),
    }
}
