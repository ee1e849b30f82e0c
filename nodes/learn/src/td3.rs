//! TD3, online and in-process on the batched world: the behavior controller that builds the flight log
//! (docs/learning.md "Learning": γ 0.99, τ 0.005, policy delay 2, target noise 0.2 clipped 0.5, Adam 3e-4, batch 256,
//! 256-256 ReLU). One actor is shared by every UAV and sees only its local observation; the twin critics are
//! centralized, Q(s, a_joint) on the global state.

use crate::checkpoint::{self, base_actions, Architecture, Normalization, Sidecar};
use crate::nets::{MlpActor, MlpConfig, TwinCritic};
use crate::offline::critic::TwinQ;
use crate::replay::Replay;
use crate::{soft_update, target_of, LearnError, LearnedPolicy};
use aeris_msgs::layout::ACTION_SIZE;
use isac::{episode_seed, Action, BatchedWorld, HeuristicPolicy, Policy, World, WorldConfig};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use tch::{nn, nn::OptimizerConfig, Device, Kind, Tensor};

pub use crate::seeds::EVALUATION_RUN_SEED as EVAL_RUN_SEED;
use crate::seeds::{RESERVED_RUN_SEEDS, TD3_VALIDATION_RUN_SEED};

/// Every TD3 hyperparameter, with the names and values of docs/learning.md "Learning".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Config {
    /// γ
    pub gamma: f64,
    /// τ, Polyak rate of the target networks.
    pub tau: f64,
    /// The actor and targets update every `policy_delay` critic updates.
    pub policy_delay: usize,
    /// σ of the target policy smoothing noise.
    pub target_noise: f64,
    /// Clip of the target policy smoothing noise.
    pub noise_clip: f64,
    /// σ of the Gaussian exploration noise on actions.
    pub exploration_noise: f64,
    /// Adam's step size for the critics (and for the actor unless `actor_learning_rate` is set).
    pub learning_rate: f64,
    /// Adam's step size for the actor, when it differs from the critics'.
    pub actor_learning_rate: Option<f64>,
    pub batch_size: usize,
    pub hidden: Vec<usize>,
    /// Episodes stepped together.
    pub parallel_episodes: usize,
    /// Environment slots to run in all (summed over parallel episodes).
    pub total_slots: usize,
    /// Slots acted by the heuristic controller plus exploration noise before learning starts, to seed the
    /// replay buffer with sensible flight.
    pub warmup_slots: usize,
    /// Gradient updates per batched step (of `parallel_episodes` slots).
    pub updates_per_step: usize,
    /// Gradient updates of the critics alone before the actor first moves: an actor that follows an
    /// untrained critic leaves its starting point at once (measured: 2 such updates moved a residual
    /// actor up to 0.28 off the heuristic and cost 300 of its 367 validation return).
    pub critic_warmup_updates: usize,
    pub replay_capacity: usize,
    /// Save a checkpoint (and evaluate it) every this many slots.
    pub checkpoint_every: usize,
    /// Validation episodes each checkpoint is scored on (the best is kept).
    pub eval_episodes: usize,
    /// Further validation episodes the kept checkpoint and the heuristic are measured on after training:
    /// the best of many checkpoints on `eval_episodes` is biased upward by the pick itself.
    pub confirm_episodes: usize,
    pub seed: u64,
    /// Learn a correction to the heuristic controller's action (residual policy learning) instead of the whole
    /// action: the actor starts at the heuristic and the critic only has to rank departures from it. Plain TD3
    /// (docs/learning.md "Learning") when false.
    pub residual_on_heuristic: bool,
}

impl Default for Td3Config {
    fn default() -> Self {
        Td3Config {
            gamma: 0.99,
            tau: 0.005,
            policy_delay: 2,
            target_noise: 0.2,
            noise_clip: 0.5,
            exploration_noise: 0.1,
            learning_rate: 3e-4,
            actor_learning_rate: None,
            batch_size: 256,
            hidden: vec![256, 256],
            parallel_episodes: 8,
            total_slots: 200_000,
            warmup_slots: 10_000,
            updates_per_step: 4,
            critic_warmup_updates: 0,
            replay_capacity: 200_000,
            checkpoint_every: 20_000,
            eval_episodes: 5,
            confirm_episodes: 50,
            seed: 1,
            residual_on_heuristic: false,
        }
    }
}

impl Td3Config {
    /// Checks the settings a run divides or samples by; the error names the key.
    pub fn validate(&self) -> Result<(), LearnError> {
        let positive = [
            ("policy_delay", self.policy_delay),
            ("batch_size", self.batch_size),
            ("parallel_episodes", self.parallel_episodes),
            ("checkpoint_every", self.checkpoint_every),
            ("replay_capacity", self.replay_capacity),
            ("eval_episodes", self.eval_episodes),
        ];
        for (key, v) in positive {
            if v == 0 {
                return Err(LearnError::InvalidConfig(format!("TD3 config: `{key}` must be at least 1")));
            }
        }
        if self.total_slots <= self.warmup_slots {
            return Err(LearnError::InvalidConfig(format!(
                "TD3 config: `total_slots` ({}) must exceed `warmup_slots` ({}) or no checkpoint is ever made",
                self.total_slots, self.warmup_slots
            )));
        }
        let actor_lr = ("actor_learning_rate", self.actor_learning_rate.unwrap_or(self.learning_rate));
        for (key, v) in [("gamma", self.gamma), ("tau", self.tau), ("learning_rate", self.learning_rate), actor_lr] {
            if !(v.is_finite() && v > 0.0 && v <= 1.0) {
                return Err(LearnError::InvalidConfig(format!("TD3 config: `{key}` must be in (0, 1], got {v}")));
            }
        }
        if let Some((stage, _)) = RESERVED_RUN_SEEDS.iter().find(|(_, s)| *s == self.seed) {
            return Err(LearnError::InvalidConfig(format!(
                "TD3 config: `seed` {} is the {stage} run seed; pick another",
                self.seed
            )));
        }
        if !(self.exploration_noise.is_finite()
            && self.exploration_noise >= 0.0
            && self.target_noise.is_finite()
            && self.target_noise >= 0.0)
        {
            return Err(LearnError::InvalidConfig("TD3 config: noise levels must be finite and non-negative".into()));
        }
        Ok(())
    }

    /// `smoke` (about 30 s), `cpu` (residual on the heuristic, 500k slots, about 25 minutes on this 2-core
    /// machine), `paper` (plain TD3, 1M slots, 4 updates per step, about an hour).
    pub fn preset(name: &str) -> Result<Self, LearnError> {
        let base = Td3Config::default();
        Ok(match name {
            "smoke" => Td3Config {
                total_slots: 8_000,
                warmup_slots: 2_000,
                checkpoint_every: 2_000,
                eval_episodes: 2,
                confirm_episodes: 2,
                batch_size: 128,
                residual_on_heuristic: true,
                critic_warmup_updates: 1_000,
                actor_learning_rate: Some(3e-5),
                ..base
            },
            // Plain TD3 peaked 27.7% below the heuristic at 550k of 1M slots and then fell apart
            // (results/td3_cpu_plain); as a correction to the heuristic it starts at the heuristic's
            // level. Pilots of 120k slots on the validation episodes: with the actor at Adam 3e-4 the
            // correction fell to −38 right after the critic warm-up and stayed below 190; at 3e-5 it
            // swung between 68 and 448 (heuristic 367) after it. 500k slots (125k gradient updates)
            // cover the plain run's rising part.
            "cpu" => Td3Config {
                total_slots: 500_000,
                updates_per_step: 2,
                residual_on_heuristic: true,
                critic_warmup_updates: 10_000,
                actor_learning_rate: Some(3e-5),
                checkpoint_every: 50_000,
                eval_episodes: 10,
                ..base
            },
            "paper" => Td3Config {
                total_slots: 1_000_000,
                warmup_slots: 25_000,
                checkpoint_every: 50_000,
                eval_episodes: 10,
                ..base
            },
            other => return Err(LearnError::UnknownPreset(other.to_string())),
        })
    }
}

/// One row of the training curve.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub slots: usize,
    pub gradient_steps: usize,
    /// Mean return of the last 20 finished training episodes (with exploration noise); NaN before the
    /// first ends.
    #[serde(deserialize_with = "nan_from_null")]
    pub train_return: f64,
    /// Mean return of the deterministic actor on the evaluation episodes, at checkpoints.
    pub eval_return: Option<f64>,
    #[serde(deserialize_with = "nan_from_null")]
    pub critic_loss: f64,
    #[serde(deserialize_with = "nan_from_null")]
    pub actor_loss: f64,
    #[serde(deserialize_with = "nan_from_null")]
    pub q_mean: f64,
    pub seconds: f64,
}

/// JSON has no NaN (serde_json writes it as `null`): reads `null` back as NaN, so a saved curve whose
/// first checkpoint came before any episode ended loads again.
fn nan_from_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

pub struct Td3Outcome {
    pub curve: Vec<CurvePoint>,
    pub checkpoints: Vec<(usize, PathBuf)>,
    pub best: PathBuf,
    pub last: PathBuf,
    /// The pick and its confirmation on validation episodes the pick did not see.
    pub validation: Td3Validation,
    /// The slots an interrupted run resumed from (none for a run trained in one go or already finished).
    pub resumed_from: Option<usize>,
}

/// What TD3's validation episodes said about the kept checkpoint: the pick (the best checkpoint and the
/// heuristic on the selection episodes) and the confirmation on further episodes, which the pick did not
/// see and so does not bias. `trainer td3` writes it beside the checkpoints; the report reads it back.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Td3Validation {
    pub selection: Td3Selection,
    pub confirmation: Td3Confirmation,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Td3Selection {
    /// Validation episodes `[first, end)` every checkpoint was scored on.
    pub episodes: [u64; 2],
    /// Environment slots at the kept checkpoint.
    pub checkpoint_slots: Option<usize>,
    pub td3_return: f64,
    pub heuristic_return: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Td3Confirmation {
    /// Validation episodes `[first, end)`, after the selection's.
    pub episodes: [u64; 2],
    pub td3_return: f64,
    pub heuristic_return: f64,
    /// Mean of TD3 − heuristic per episode, and the half-width of its 95% t-interval.
    pub paired_difference: f64,
    pub paired_half_width_95: f64,
}

impl Td3Confirmation {
    /// One line: the episodes, both mean returns and the paired difference with its 95% half-width.
    pub fn summary(&self) -> String {
        format!(
            "validation episodes {}..{}: TD3 {:.2}, heuristic {:.2}, paired difference {:+.2} ± {:.2} (95% t over \
             episodes)",
            self.episodes[0],
            self.episodes[1],
            self.td3_return,
            self.heuristic_return,
            self.paired_difference,
            self.paired_half_width_95
        )
    }
}

impl Td3Validation {
    /// Its file in a `trainer td3` output folder.
    pub const FILE: &'static str = "validation.json";

    /// Scores the heuristic on the selection episodes and measures the kept checkpoint `best` against
    /// it on the confirmation episodes.
    fn measure(
        world: &WorldConfig,
        cfg: &Td3Config,
        checkpoints: &[(usize, PathBuf)],
        best: &Path,
        curve: &[CurvePoint],
    ) -> Result<Self, LearnError> {
        let heuristic = || -> Result<Box<dyn Policy>, LearnError> { Ok(Box::new(HeuristicPolicy::new(world))) };
        let selected = 0..cfg.eval_episodes as u64;
        let confirmed = selected.end..selected.end + cfg.confirm_episodes as u64;
        let obs_len = world.observation_layout().len();
        let td3 = validate(world, &|| Ok(Box::new(LearnedPolicy::load(best, obs_len)?)), confirmed.clone())?;
        let reference = validate(world, &heuristic, confirmed.clone())?;
        let differences: Vec<f64> =
            td3.iter().zip(&reference).map(|(a, b)| a.episode_return - b.episode_return).collect();
        let (paired_difference, paired_half_width_95) = crate::stats::t_interval(&differences);
        Ok(Td3Validation {
            selection: Td3Selection {
                episodes: [selected.start, selected.end],
                checkpoint_slots: checkpoints.iter().find(|(_, path)| path == best).map(|(slots, _)| *slots),
                td3_return: curve.iter().filter_map(|p| p.eval_return).fold(f64::NEG_INFINITY, f64::max),
                heuristic_return: mean_return(&validate(world, &heuristic, selected.clone())?),
            },
            confirmation: Td3Confirmation {
                episodes: [confirmed.start, confirmed.end],
                td3_return: mean_return(&td3),
                heuristic_return: mean_return(&reference),
                paired_difference,
                paired_half_width_95,
            },
        })
    }

    /// Writes `dir/validation.json`.
    pub fn save(&self, dir: &Path) -> Result<(), LearnError> {
        let path = dir.join(Self::FILE);
        let text =
            serde_json::to_string_pretty(self).map_err(|cause| LearnError::Json { path: path.clone(), cause })?;
        std::fs::write(&path, text).map_err(|cause| LearnError::Io { path, cause })
    }

    /// Reads `dir/validation.json`; a missing, renamed or extra field is an error naming the file.
    pub fn load(dir: &Path) -> Result<Self, LearnError> {
        let path = dir.join(Self::FILE);
        let text = std::fs::read_to_string(&path).map_err(|cause| LearnError::Io { path: path.clone(), cause })?;
        serde_json::from_str(&text).map_err(|cause| LearnError::Json { path, cause })
    }
}

struct Agent {
    actor_vs: nn::VarStore,
    actor: MlpActor,
    actor_target_vs: nn::VarStore,
    actor_target: MlpActor,
    critic: TwinQ,
    actor_opt: nn::Optimizer,
}

/// The local observations inside a batch of global states: `[B, S]` → `[B·M, n]` (the last M·n values).
fn local_observations(state: &Tensor, m: i64, n: i64) -> Tensor {
    let s = state.size()[1];
    state.narrow(1, s - m * n, m * n).reshape([-1, n])
}

impl Agent {
    fn new(cfg: &Td3Config, obs_len: usize, state_len: usize, m: usize, device: Device) -> Result<Self, LearnError> {
        let ac = MlpConfig { observation_len: obs_len, action_size: ACTION_SIZE, hidden: cfg.hidden.clone() };
        let actor_vs = nn::VarStore::new(device);
        let mut actor = MlpActor::new(&actor_vs.root(), ac.clone());
        if cfg.residual_on_heuristic {
            actor.start_near_zero();
        }
        let (actor_target_vs, actor_target) = target_of(&actor_vs, |p| MlpActor::new(p, ac))?;
        let twin = |p: &nn::Path| TwinCritic::new(p, state_len, m * ACTION_SIZE, &cfg.hidden);
        let critic = TwinQ::with(device, cfg.learning_rate, cfg.tau, twin)?;
        let actor_opt = nn::Adam::default().build(&actor_vs, cfg.actor_learning_rate.unwrap_or(cfg.learning_rate))?;
        Ok(Agent { actor_vs, actor, actor_target_vs, actor_target, critic, actor_opt })
    }

    /// One critic update on a replay batch, and every `policy_delay` updates one actor update (after the
    /// critic's warm-up) and the targets' Polyak step. `(m, n)`: the fleet size and observation length.
    fn update(
        &mut self,
        b: &crate::replay::Batch,
        cfg: &Td3Config,
        base: Option<&HeuristicPolicy>,
        (m, n): (usize, usize),
        losses: &mut Td3Losses,
        device: Device,
    ) -> Result<(), LearnError> {
        let (s, a, r, s2) = (
            b.state.to_device(device),
            b.action.to_device(device),
            b.reward.to_device(device),
            b.next_state.to_device(device),
        );
        let d = b.done.to_device(device);
        let bsz = cfg.batch_size as i64;
        let target = tch::no_grad(|| -> Result<Tensor, LearnError> {
            let o2 = local_observations(&s2, m as i64, n as i64);
            let a2 =
                crate::smoothed_target_action(&act(&self.actor_target, base, &o2)?, cfg.target_noise, cfg.noise_clip)
                    .reshape([bsz, -1]);
            let q2 = self.critic.target_min_q(&s2, &a2);
            Ok(&r + (1.0 - &d) * cfg.gamma * q2)
        })?;
        let (loss, q1) = self.critic.td_loss(&s, &a, &target);
        self.critic.step(&loss);
        losses.critic = loss.double_value(&[]);
        losses.q_mean = q1.mean(Kind::Float).double_value(&[]);
        losses.gradient_steps += 1;
        if losses.gradient_steps.is_multiple_of(cfg.policy_delay) {
            if losses.gradient_steps > cfg.critic_warmup_updates {
                let o = local_observations(&s, m as i64, n as i64);
                let pi = act(&self.actor, base, &o)?.reshape([bsz, -1]);
                let loss = -self.critic.net.q1(&s, &pi).mean(Kind::Float);
                self.actor_opt.backward_step(&loss);
                losses.actor = loss.double_value(&[]);
                soft_update(&mut self.actor_target_vs, &self.actor_vs, cfg.tau);
            }
            self.critic.update_target();
        }
        Ok(())
    }

    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        let critic = self.critic.stores();
        [("actor", &self.actor_vs), ("actor_target", &self.actor_target_vs)].into_iter().chain(critic).collect()
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        let critic = self.critic.stores_mut();
        [("actor", &mut self.actor_vs), ("actor_target", &mut self.actor_target_vs)].into_iter().chain(critic).collect()
    }
}

/// What [`Flights::restore`] needs of the parallel episodes.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FlightsState {
    next_episode: u64,
    episode_seeds: Vec<u64>,
    flown: Vec<Vec<Action>>,
    running: Vec<f64>,
    finished: Vec<f64>,
    /// The global states the restored worlds must reproduce.
    states: Vec<Vec<f32>>,
}

/// Sidecar of a TD3 actor checkpoint.
fn sidecar(cfg: &Td3Config, obs_len: usize, base: Option<&HeuristicPolicy>) -> Sidecar {
    let plain = Sidecar::new(
        Architecture::MlpActor(MlpConfig {
            observation_len: obs_len,
            action_size: ACTION_SIZE,
            hidden: cfg.hidden.clone(),
        }),
        // TD3 acts on raw observations (they are already scaled to about unit range).
        Normalization::identity(obs_len),
        "td3",
        serde_json::to_value(cfg).unwrap_or_default(),
    );
    match base {
        Some(base) => plain.residual_on(base.clone()),
        None => plain,
    }
}

/// The actor's actions on rows of local observations `[R, n]`: the network alone, or its correction to
/// the heuristic's actions on the same rows.
fn act(actor: &MlpActor, base: Option<&HeuristicPolicy>, obs: &Tensor) -> Result<Tensor, LearnError> {
    let base = match base {
        Some(h) => Some(base_actions(h, obs)?),
        None => None,
    };
    Ok(actor.forward_on(obs, base.as_ref()))
}

/// `policy` on TD3 validation episodes `episodes` of `world` (run seed [`TD3_VALIDATION_RUN_SEED`]:
/// disjoint from the log's and the held-out evaluation's). Checkpoints are picked on the first
/// `eval_episodes`; the next `confirm_episodes` measure the pick afresh.
/// `make` builds one UAV's policy (a checkpoint that fails to load is an error, not a panic).
pub fn validate(
    world_cfg: &WorldConfig,
    make: &dyn Fn() -> Result<Box<dyn Policy>, LearnError>,
    episodes: std::ops::Range<u64>,
) -> Result<Vec<isac::EpisodeReport>, LearnError> {
    let mut world = World::new(world_cfg.clone())?;
    let mut policies = (0..world_cfg.num_uavs).map(|_| make()).collect::<Result<Vec<_>, _>>()?;
    isac::rollouts(&mut world, &mut policies, TD3_VALIDATION_RUN_SEED, episodes).map_err(LearnError::from)
}

/// Mean episode return of a validation.
pub fn mean_return(reports: &[isac::EpisodeReport]) -> f64 {
    reports.iter().map(|r| r.episode_return).sum::<f64>() / reports.len().max(1) as f64
}

/// Trains TD3 into `out_dir` (`checkpoints/`, and `state/` to resume); `progress` is called after every
/// batched step with the latest curve point. A folder holding an unfinished run of the same world and
/// config resumes from its last checkpoint; a finished one is returned as it is; another config is
/// refused.
pub fn train(
    world_cfg: &WorldConfig,
    cfg: &Td3Config,
    out_dir: &Path,
    device: Device,
    progress: &mut dyn FnMut(&CurvePoint),
) -> Result<Td3Outcome, LearnError> {
    cfg.validate()?;
    crate::seed_torch(cfg.seed);
    let state_dir = out_dir.join("state");
    let previous = Td3State::read(&state_dir, world_cfg, cfg)?;
    let heuristic = HeuristicPolicy::new(world_cfg);
    let base = cfg.residual_on_heuristic.then_some(&heuristic);
    let mut flights = Flights::new(world_cfg, cfg)?;
    let (m, obs_len, state_len) = (world_cfg.num_uavs, flights.obs_len, flights.state_len);
    let mut agent = Agent::new(cfg, obs_len, state_len, m, device)?;
    let saved_files = previous.as_ref().map(|state| state_dir.join(&state.files));
    let mut replay = replay_for(world_cfg, cfg, state_len, saved_files.as_deref())?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed);
    let mut losses = Td3Losses::default();
    let mut kept = KeptCheckpoints::new(out_dir);
    let (mut seconds_before, mut resumed_from) = (0.0, None);
    if let Some(state) = previous {
        crate::load_stores(&state_dir.join(&state.files), "", agent.stores_mut())?;
        rng.set_word_pos(state.rng_word_pos.parse().map_err(|_| state_error(&state_dir, "rng_word_pos"))?);
        flights.restore(state.flights, state.slots, cfg.seed)?;
        (losses, seconds_before) = (state.losses, state.seconds);
        kept.restore(state.curve, &state.checkpoints, state.best);
        resumed_from = (state.slots < cfg.total_slots).then_some(state.slots);
        // libtorch's stream (the target smoothing noise) cannot be saved: it restarts from a seed of the
        // point resumed at, as Adam's moments restart (tch cannot save them either).
        crate::seed_torch(cfg.seed ^ (state.slots as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    }
    let started = std::time::Instant::now();
    while flights.slots < cfg.total_slots {
        if flights.slots < cfg.warmup_slots {
            flights.heuristic_actions_with_noise(&heuristic, &mut rng)?;
        } else {
            flights.actor_actions_with_noise(&agent.actor, base, cfg.exploration_noise, &mut rng, device)?;
        }
        flights.step(&mut replay, cfg.seed)?;
        if flights.slots >= cfg.warmup_slots && replay.len() >= cfg.batch_size {
            for _ in 0..cfg.updates_per_step {
                let b = replay.sample(&mut rng, cfg.batch_size);
                agent.update(&b, cfg, base, (m, obs_len), &mut losses, device)?;
            }
        }
        let slots = flights.slots;
        let mut point = CurvePoint {
            slots,
            gradient_steps: losses.gradient_steps,
            train_return: flights.recent_return(),
            eval_return: None,
            critic_loss: losses.critic,
            actor_loss: losses.actor,
            q_mean: losses.q_mean,
            seconds: seconds_before + started.elapsed().as_secs_f64(),
        };
        let at_checkpoint = slots % cfg.checkpoint_every < flights.parallel || slots >= cfg.total_slots;
        if at_checkpoint && slots >= cfg.warmup_slots {
            let weights = checkpoint::save(&agent.actor_vs, &sidecar(cfg, obs_len, base), &kept.path_at(slots))?;
            let policy =
                || -> Result<Box<dyn Policy>, LearnError> { Ok(Box::new(LearnedPolicy::load(&weights, obs_len)?)) };
            let eval = mean_return(&validate(world_cfg, &policy, 0..cfg.eval_episodes as u64)?);
            point.eval_return = Some(eval);
            kept.keep(slots, weights, eval, point.clone());
            let state = Td3State::new(world_cfg, cfg, &flights, &losses, &kept, rng.get_word_pos(), point.seconds);
            state.write(&state_dir, &agent, &replay)?;
        }
        progress(&point);
    }
    let mut outcome = kept.finish(world_cfg, cfg)?;
    outcome.resumed_from = resumed_from;
    Ok(outcome)
}

/// The replay buffer's file in a run's `state/`.
const REPLAY_FILE: &str = "replay.safetensors";

fn state_error(state_dir: &Path, what: &str) -> LearnError {
    let path = state_dir.join(Td3State::FILE).display().to_string();
    LearnError::Checkpoint { path, reason: format!("cannot resume: unreadable `{what}`") }
}

/// The resumable part of a TD3 run, written at every checkpoint into `OUT/state/` beside the networks and
/// the replay buffer. The worlds are restored from their episode seeds and the actions flown in them (a
/// world is a function of both), the Rust stream from its word position; what cannot be saved (Adam's
/// moments, libtorch's stream) restarts, so a resumed run is not bit-identical to an uninterrupted one.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Td3State {
    config: Td3Config,
    world: WorldConfig,
    slots: usize,
    seconds: f64,
    losses: Td3Losses,
    /// The ChaCha8 stream's position (exploration noise, replay sampling), as a decimal u128.
    rng_word_pos: String,
    /// The folder of `state/` holding this checkpoint's networks and replay buffer.
    files: String,
    flights: FlightsState,
    curve: Vec<CurvePoint>,
    /// The slots of every checkpoint so far, and the best one's (score, slots).
    checkpoints: Vec<usize>,
    best: Option<(f64, usize)>,
}

impl Td3State {
    const FILE: &'static str = "td3_state.json";

    fn new(
        world: &WorldConfig,
        cfg: &Td3Config,
        flights: &Flights,
        losses: &Td3Losses,
        kept: &KeptCheckpoints,
        rng_word_pos: u128,
        seconds: f64,
    ) -> Self {
        Td3State {
            config: cfg.clone(),
            world: world.clone(),
            slots: flights.slots,
            seconds,
            losses: losses.clone(),
            rng_word_pos: rng_word_pos.to_string(),
            files: format!("slot{:08}", flights.slots),
            flights: flights.snapshot(),
            curve: kept.curve.clone(),
            checkpoints: kept.checkpoints.iter().map(|(slots, _)| *slots).collect(),
            best: kept.best,
        }
    }

    /// The state in `state_dir`, if any; one of another world or config is refused.
    fn read(state_dir: &Path, world: &WorldConfig, cfg: &Td3Config) -> Result<Option<Self>, LearnError> {
        let path = state_dir.join(Self::FILE);
        let Ok(text) = std::fs::read_to_string(&path) else { return Ok(None) };
        let state: Td3State = serde_json::from_str(&text).map_err(|e| LearnError::Checkpoint {
            path: path.display().to_string(),
            reason: format!("unreadable TD3 run state: {e}"),
        })?;
        if state.config != *cfg || state.world != *world {
            let out = state_dir.parent().unwrap_or(state_dir).display().to_string();
            return Err(LearnError::Resume(format!(
                "{out} holds a TD3 run with another world or config; pick a new --out (or delete it) to start over"
            )));
        }
        Ok(Some(state))
    }

    /// Writes the networks and the replay buffer into a folder of their own (`slotN/`), then this state
    /// naming it (atomically), then removes the older folders: a run killed at any point resumes from a
    /// complete checkpoint, this one or the one before.
    fn write(&self, state_dir: &Path, agent: &Agent, replay: &Replay) -> Result<(), LearnError> {
        let io = |e: std::io::Error, p: &Path| LearnError::Checkpoint {
            path: p.display().to_string(),
            reason: e.to_string(),
        };
        let files = state_dir.join(&self.files);
        std::fs::create_dir_all(&files).map_err(|e| io(e, &files))?;
        crate::save_stores(&files, "", agent.stores())?;
        replay.save(&files.join(REPLAY_FILE))?;
        crate::write_atomically(
            &state_dir.join(Self::FILE),
            &serde_json::to_string(self).expect("TD3 state serializes"),
        )?;
        let older = std::fs::read_dir(state_dir).map_err(|e| io(e, state_dir))?.flatten().map(|entry| entry.path());
        for dir in older.filter(|p| p.is_dir() && *p != files) {
            std::fs::remove_dir_all(&dir).map_err(|e| io(e, &dir))?;
        }
        Ok(())
    }
}

/// The TD3 checkpoints of a run, each with its curve row, and the one that scored best.
struct KeptCheckpoints {
    dir: PathBuf,
    curve: Vec<CurvePoint>,
    checkpoints: Vec<(usize, PathBuf)>,
    /// (validation score, slots) of the best checkpoint.
    best: Option<(f64, usize)>,
}

impl KeptCheckpoints {
    fn new(out_dir: &Path) -> Self {
        KeptCheckpoints { dir: out_dir.join("checkpoints"), curve: Vec::new(), checkpoints: Vec::new(), best: None }
    }

    fn path_at(&self, slots: usize) -> PathBuf {
        self.dir.join(format!("td3_slot{slots:08}"))
    }

    fn keep(&mut self, slots: usize, weights: PathBuf, eval: f64, point: CurvePoint) {
        if self.best.is_none_or(|(b, _)| eval > b) {
            self.best = Some((eval, slots));
        }
        self.checkpoints.push((slots, weights));
        self.curve.push(point);
    }

    /// The checkpoints of a resumed run, as its state names them.
    fn restore(&mut self, curve: Vec<CurvePoint>, checkpoints: &[usize], best: Option<(f64, usize)>) {
        let weights = |slots: usize| checkpoint::checkpoint_paths(&self.path_at(slots)).0;
        self.checkpoints = checkpoints.iter().map(|&slots| (slots, weights(slots))).collect();
        (self.curve, self.best) = (curve, best);
    }

    /// The outcome: the last and the best checkpoint, and the validation episodes' word on the pick.
    fn finish(self, world_cfg: &WorldConfig, cfg: &Td3Config) -> Result<Td3Outcome, LearnError> {
        let last = self.checkpoints.last().map(|(_, p)| p.clone()).ok_or_else(|| {
            LearnError::InvalidConfig(
                "training ended before the first checkpoint (total_slots <= warmup_slots?)".into(),
            )
        })?;
        let best_slots = self.best.map(|(_, slots)| slots);
        let best =
            self.checkpoints.iter().find(|(s, _)| Some(*s) == best_slots).map_or(last.clone(), |(_, p)| p.clone());
        let validation = Td3Validation::measure(world_cfg, cfg, &self.checkpoints, &best, &self.curve)?;
        Ok(Td3Outcome { curve: self.curve, checkpoints: self.checkpoints, best, last, validation, resumed_from: None })
    }
}

/// The replay buffer (empty, or the one saved in `saved`), refused before it is allocated when the world's
/// memory limit cannot hold it (it grows with the fleet).
fn replay_for(
    world_cfg: &WorldConfig,
    cfg: &Td3Config,
    state_len: usize,
    saved: Option<&Path>,
) -> Result<Replay, LearnError> {
    let m = world_cfg.num_uavs;
    let replay_bytes = Replay::estimated_bytes(cfg.replay_capacity, state_len, m * ACTION_SIZE);
    if replay_bytes as f64 > world_cfg.memory_limit_bytes() {
        return Err(LearnError::InvalidConfig(format!(
            "TD3 config: `replay_capacity` ({}) of {state_len}-value states at M = {m} needs about {:.1} GiB, above \
             the world's memory_limit_mb = {}: lower replay_capacity or raise memory_limit_mb",
            cfg.replay_capacity,
            replay_bytes as f64 / 1073741824.0,
            world_cfg.memory_limit_mb
        )));
    }
    match saved {
        Some(dir) => Replay::load(&dir.join(REPLAY_FILE), cfg.replay_capacity, state_len, m * ACTION_SIZE),
        None => Ok(Replay::new(cfg.replay_capacity, state_len, m * ACTION_SIZE)),
    }
}

/// The latest losses of TD3's updates and how many critic updates ran.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct Td3Losses {
    #[serde(deserialize_with = "nan_from_null")]
    critic: f64,
    #[serde(deserialize_with = "nan_from_null")]
    actor: f64,
    #[serde(deserialize_with = "nan_from_null")]
    q_mean: f64,
    gradient_steps: usize,
}

/// The parallel training episodes: their worlds, the joint action each flies next, what each has earned
/// so far, and the returns of the last finished ones.
struct Flights {
    batch: BatchedWorld,
    parallel: usize,
    obs_len: usize,
    state_len: usize,
    /// Environment slots flown, over all parallel episodes.
    slots: usize,
    next_episode: u64,
    /// Each parallel episode's seed and the joint actions flown in it so far (M per slot): what restores it.
    episode_seeds: Vec<u64>,
    flown: Vec<Vec<Action>>,
    running: Vec<f64>,
    finished: std::collections::VecDeque<f64>,
    obs: Vec<f32>,
    states: Vec<Vec<f32>>,
    joint: Vec<Action>,
}

impl Flights {
    /// Returns over which [`Flights::recent_return`] averages.
    const RECENT: usize = 20;

    fn new(world_cfg: &WorldConfig, cfg: &Td3Config) -> Result<Self, LearnError> {
        let (m, parallel) = (world_cfg.num_uavs, cfg.parallel_episodes.max(1));
        let mut batch = BatchedWorld::new(world_cfg.clone(), parallel)?;
        let (obs_len, state_len) = (batch.worlds()[0].observation_len(), batch.worlds()[0].global_state_len());
        let seeds: Vec<u64> = (0..parallel as u64).map(|i| episode_seed(cfg.seed, i)).collect();
        batch.reset(&seeds);
        let states = batch.worlds().iter().map(World::global_state).collect();
        Ok(Flights {
            batch,
            parallel,
            obs_len,
            state_len,
            slots: 0,
            next_episode: parallel as u64,
            episode_seeds: seeds,
            flown: vec![Vec::new(); parallel],
            running: vec![0.0; parallel],
            finished: std::collections::VecDeque::new(),
            obs: vec![0.0; parallel * m * obs_len],
            states,
            joint: vec![[0.0; ACTION_SIZE]; parallel * m],
        })
    }

    /// The warm-up's actions: the heuristic's, with noise of σ = 0.3.
    fn heuristic_actions_with_noise(
        &mut self,
        heuristic: &HeuristicPolicy,
        rng: &mut impl rand::Rng,
    ) -> Result<(), LearnError> {
        let warm_noise = Normal::new(0.0, 0.3).expect("σ > 0");
        self.batch.observations_into(&mut self.obs);
        let n = self.obs_len;
        for (i, a) in self.joint.iter_mut().enumerate() {
            *a = heuristic.action(&self.obs[i * n..(i + 1) * n])?;
            for v in a.iter_mut() {
                *v = (*v + warm_noise.sample(rng) as f32).clamp(-1.0, 1.0);
            }
        }
        Ok(())
    }

    /// The actor's actions with Gaussian exploration noise.
    fn actor_actions_with_noise(
        &mut self,
        actor: &MlpActor,
        base: Option<&HeuristicPolicy>,
        sigma: f64,
        rng: &mut impl rand::Rng,
        device: Device,
    ) -> Result<(), LearnError> {
        let explore = Normal::new(0.0, sigma.max(1e-9)).expect("σ > 0");
        self.batch.observations_into(&mut self.obs);
        let rows = self.joint.len() as i64;
        let o = Tensor::from_slice(&self.obs).view([rows, self.obs_len as i64]).to_device(device);
        let a = tch::no_grad(|| act(actor, base, &o))?.to_device(Device::Cpu).to_kind(Kind::Float);
        let values = Vec::<f32>::try_from(a.view([-1]))?;
        for (i, action) in self.joint.iter_mut().enumerate() {
            for (j, v) in action.iter_mut().enumerate() {
                *v = (values[i * ACTION_SIZE + j] + explore.sample(rng) as f32).clamp(-1.0, 1.0);
            }
        }
        Ok(())
    }

    /// Flies one slot of every episode, stores the transitions and starts the next episode where one ends.
    fn step(&mut self, replay: &mut Replay, seed: u64) -> Result<(), LearnError> {
        let m = self.joint.len() / self.parallel;
        for (flown, joint) in self.flown.iter_mut().zip(self.joint.chunks(m)) {
            flown.extend_from_slice(joint);
        }
        let outcomes = self.batch.step(&self.joint)?.to_vec();
        for (i, out) in outcomes.iter().enumerate() {
            let next_state = self.batch.worlds()[i].global_state();
            let flat: Vec<f32> = out.applied.iter().flatten().copied().collect();
            // The horizon is a time limit, not a terminal state: bootstrap through it.
            replay.push(&self.states[i], &flat, out.reward as f32, &next_state, false);
            self.running[i] += out.reward;
            self.states[i] = next_state;
            if out.done {
                self.finished.push_back(std::mem::take(&mut self.running[i]));
                if self.finished.len() > Self::RECENT {
                    self.finished.pop_front();
                }
                self.episode_seeds[i] = episode_seed(seed, self.next_episode);
                self.flown[i].clear();
                self.batch.reset_one(i, self.episode_seeds[i]);
                self.next_episode += 1;
                self.states[i] = self.batch.worlds()[i].global_state();
            }
        }
        self.slots += self.parallel;
        Ok(())
    }

    fn snapshot(&self) -> FlightsState {
        FlightsState {
            next_episode: self.next_episode,
            episode_seeds: self.episode_seeds.clone(),
            flown: self.flown.clone(),
            running: self.running.clone(),
            finished: self.finished.iter().copied().collect(),
            states: self.states.clone(),
        }
    }

    /// Puts the episodes back where `saved` left them after `slots` slots: each world reset with its
    /// episode's seed and flown through the actions it took (the parallel episodes start together and end
    /// at the horizon, so they are at one slot); worlds that do not reproduce the saved states are refused.
    fn restore(&mut self, saved: FlightsState, slots: usize, seed: u64) -> Result<(), LearnError> {
        let m = self.joint.len() / self.parallel;
        let steps = saved.flown.first().map_or(0, |f| f.len() / m);
        let sizes_fit = [saved.episode_seeds.len(), saved.flown.len(), saved.running.len(), saved.states.len()]
            .iter()
            .all(|&n| n == self.parallel);
        if !sizes_fit || saved.flown.iter().any(|f| f.len() != steps * m) {
            return Err(LearnError::Resume(format!(
                "the saved TD3 state does not hold {} parallel episodes flown to one slot",
                self.parallel
            )));
        }
        for (i, &episode) in saved.episode_seeds.iter().enumerate() {
            self.batch.reset_one(i, episode);
        }
        for t in 0..steps {
            let joint: Vec<Action> = saved.flown.iter().flat_map(|f| f[t * m..(t + 1) * m].iter().copied()).collect();
            self.batch.step(&joint)?;
        }
        let states: Vec<Vec<f32>> = self.batch.worlds().iter().map(World::global_state).collect();
        if states != saved.states {
            return Err(LearnError::Resume(format!(
                "the worlds restored from their seeds and {steps} slots of actions do not reproduce the saved \
                 states (seed {seed}): the world model changed since the run was saved"
            )));
        }
        self.slots = slots;
        (self.next_episode, self.episode_seeds, self.flown) = (saved.next_episode, saved.episode_seeds, saved.flown);
        (self.running, self.finished, self.states) = (saved.running, saved.finished.into(), states);
        Ok(())
    }

    /// Mean return of the last finished training episodes (NaN before the first ends).
    fn recent_return(&self) -> f64 {
        if self.finished.is_empty() {
            return f64::NAN;
        }
        self.finished.iter().sum::<f64>() / self.finished.len() as f64
    }
}
