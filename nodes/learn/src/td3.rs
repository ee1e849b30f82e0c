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
    /// Mean return of the last 20 finished training episodes (with exploration noise).
    pub train_return: f64,
    /// Mean return of the deterministic actor on the evaluation episodes, at checkpoints.
    pub eval_return: Option<f64>,
    pub critic_loss: f64,
    pub actor_loss: f64,
    pub q_mean: f64,
    pub seconds: f64,
}

pub struct Td3Outcome {
    pub curve: Vec<CurvePoint>,
    pub checkpoints: Vec<(usize, PathBuf)>,
    pub best: PathBuf,
    pub last: PathBuf,
    /// The pick and its confirmation on validation episodes the pick did not see.
    pub validation: Td3Validation,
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

/// Trains TD3; `progress` is called after every batched step with the latest curve point.
pub fn train(
    world_cfg: &WorldConfig,
    cfg: &Td3Config,
    out_dir: &Path,
    device: Device,
    progress: &mut dyn FnMut(&CurvePoint),
) -> Result<Td3Outcome, LearnError> {
    cfg.validate()?;
    crate::seed_torch(cfg.seed);
    let m = world_cfg.num_uavs;
    let e = cfg.parallel_episodes.max(1);
    let mut batch = BatchedWorld::new(world_cfg.clone(), e)?;
    let obs_len = batch.worlds()[0].observation_len();
    let state_len = batch.worlds()[0].global_state_len();
    let heuristic = HeuristicPolicy::new(world_cfg);
    let base = cfg.residual_on_heuristic.then_some(&heuristic);
    let mut agent = Agent::new(cfg, obs_len, state_len, m, device)?;
    let replay_bytes = Replay::estimated_bytes(cfg.replay_capacity, state_len, m * ACTION_SIZE);
    // The buffer sizes with the fleet: the world's memory limit bounds it too, before it is allocated.
    if replay_bytes as f64 > world_cfg.memory_limit_bytes() {
        return Err(LearnError::InvalidConfig(format!(
            "TD3 config: `replay_capacity` ({}) of {state_len}-value states at M = {m} needs about {:.1} GiB, above \
             the world's memory_limit_mb = {}: lower replay_capacity or raise memory_limit_mb",
            cfg.replay_capacity,
            replay_bytes as f64 / 1073741824.0,
            world_cfg.memory_limit_mb
        )));
    }
    let mut replay = Replay::new(cfg.replay_capacity, state_len, m * ACTION_SIZE);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed);
    let explore = Normal::new(0.0, cfg.exploration_noise.max(1e-9)).expect("σ > 0");
    let warm_noise = Normal::new(0.0, 0.3).expect("σ > 0");

    let mut next_episode: u64 = 0;
    let seeds: Vec<u64> = (0..e as u64).map(|i| episode_seed(cfg.seed, i)).collect();
    next_episode += e as u64;
    batch.reset(&seeds);
    let mut running = vec![0.0f64; e];
    let mut finished: std::collections::VecDeque<f64> = std::collections::VecDeque::new();
    let mut obs = vec![0.0f32; e * m * obs_len];
    let mut states: Vec<Vec<f32>> = batch.worlds().iter().map(World::global_state).collect();
    let mut joint: Vec<Action> = vec![[0.0; ACTION_SIZE]; e * m];
    let (mut critic_loss, mut actor_loss, mut q_mean) = (0.0, 0.0, 0.0);
    let mut gradient_steps = 0usize;
    let mut slots = 0usize;
    let started = std::time::Instant::now();
    let mut curve = Vec::new();
    let mut checkpoints = Vec::new();
    let mut best: Option<(f64, PathBuf)> = None;
    let ckpt_dir = out_dir.join("checkpoints");

    while slots < cfg.total_slots {
        batch.observations_into(&mut obs);
        if slots < cfg.warmup_slots {
            for (i, a) in joint.iter_mut().enumerate() {
                *a = heuristic.action(&obs[i * obs_len..(i + 1) * obs_len])?;
                for v in a.iter_mut() {
                    *v = (*v + warm_noise.sample(&mut rng) as f32).clamp(-1.0, 1.0);
                }
            }
        } else {
            let o = Tensor::from_slice(&obs).view([(e * m) as i64, obs_len as i64]).to_device(device);
            let a = tch::no_grad(|| act(&agent.actor, base, &o))?.to_device(Device::Cpu).to_kind(Kind::Float);
            let values = Vec::<f32>::try_from(a.view([-1]))?;
            for (i, act) in joint.iter_mut().enumerate() {
                for (j, v) in act.iter_mut().enumerate() {
                    *v = (values[i * ACTION_SIZE + j] + explore.sample(&mut rng) as f32).clamp(-1.0, 1.0);
                }
            }
        }
        let outcomes = batch.step(&joint)?.to_vec();
        for (i, out) in outcomes.iter().enumerate() {
            let next_state = batch.worlds()[i].global_state();
            let flat: Vec<f32> = out.applied.iter().flatten().copied().collect();
            // The horizon is a time limit, not a terminal state: bootstrap through it.
            replay.push(&states[i], &flat, out.reward as f32, &next_state, false);
            running[i] += out.reward;
            states[i] = next_state;
            if out.done {
                finished.push_back(running[i]);
                if finished.len() > 20 {
                    finished.pop_front();
                }
                running[i] = 0.0;
                batch.reset_one(i, episode_seed(cfg.seed, next_episode));
                next_episode += 1;
                states[i] = batch.worlds()[i].global_state();
            }
        }
        slots += e;

        if slots >= cfg.warmup_slots && replay.len() >= cfg.batch_size {
            for _ in 0..cfg.updates_per_step {
                let b = replay.sample(&mut rng, cfg.batch_size);
                let (s, a, r, s2) = (
                    b.state.to_device(device),
                    b.action.to_device(device),
                    b.reward.to_device(device),
                    b.next_state.to_device(device),
                );
                let d = b.done.to_device(device);
                let bsz = cfg.batch_size as i64;
                let target = tch::no_grad(|| -> Result<Tensor, LearnError> {
                    let o2 = local_observations(&s2, m as i64, obs_len as i64);
                    let a2 = crate::smoothed_target_action(
                        &act(&agent.actor_target, base, &o2)?,
                        cfg.target_noise,
                        cfg.noise_clip,
                    )
                    .reshape([bsz, -1]);
                    let q2 = agent.critic.target_min_q(&s2, &a2);
                    Ok(&r + (1.0 - &d) * cfg.gamma * q2)
                })?;
                let (loss, q1) = agent.critic.td_loss(&s, &a, &target);
                agent.critic.step(&loss);
                critic_loss = loss.double_value(&[]);
                q_mean = q1.mean(Kind::Float).double_value(&[]);
                gradient_steps += 1;
                if gradient_steps.is_multiple_of(cfg.policy_delay) {
                    if gradient_steps > cfg.critic_warmup_updates {
                        let o = local_observations(&s, m as i64, obs_len as i64);
                        let pi = act(&agent.actor, base, &o)?.reshape([bsz, -1]);
                        let qa = agent.critic.net.q1(&s, &pi);
                        let loss = -qa.mean(Kind::Float);
                        agent.actor_opt.backward_step(&loss);
                        actor_loss = loss.double_value(&[]);
                        soft_update(&mut agent.actor_target_vs, &agent.actor_vs, cfg.tau);
                    }
                    agent.critic.update_target();
                }
            }
        }

        let at_checkpoint = slots % cfg.checkpoint_every < e || slots >= cfg.total_slots;
        let mut point = CurvePoint {
            slots,
            gradient_steps,
            train_return: if finished.is_empty() {
                f64::NAN
            } else {
                finished.iter().sum::<f64>() / finished.len() as f64
            },
            eval_return: None,
            critic_loss,
            actor_loss,
            q_mean,
            seconds: started.elapsed().as_secs_f64(),
        };
        if at_checkpoint && slots >= cfg.warmup_slots {
            let path = ckpt_dir.join(format!("td3_slot{slots:08}"));
            let weights = checkpoint::save(&agent.actor_vs, &sidecar(cfg, obs_len, base), &path)?;
            let reports = validate(
                world_cfg,
                &|| Ok(Box::new(LearnedPolicy::load(&weights, obs_len)?)),
                0..cfg.eval_episodes as u64,
            )?;
            let eval = mean_return(&reports);
            point.eval_return = Some(eval);
            if best.as_ref().is_none_or(|(b, _)| eval > *b) {
                best = Some((eval, weights.clone()));
            }
            checkpoints.push((slots, weights));
            curve.push(point.clone());
        }
        progress(&point);
    }
    let last = checkpoints.last().map(|(_, p)| p.clone()).ok_or_else(|| {
        LearnError::InvalidConfig("training ended before the first checkpoint (total_slots <= warmup_slots?)".into())
    })?;
    let best = best.map(|(_, p)| p).unwrap_or_else(|| last.clone());
    let validation = Td3Validation::measure(world_cfg, cfg, &checkpoints, &best, &curve)?;
    Ok(Td3Outcome { curve, checkpoints, best, last, validation })
}
