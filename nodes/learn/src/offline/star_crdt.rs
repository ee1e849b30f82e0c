//! STAR-CRDT (paper §IV-B, Algorithm 1): a shared local-history Transformer actor improved offline by
//! centralized implicit-Q critics, support-aware local rectification and trust-gated distillation.
//!
//! Per step: L_Q and L_V on a transition batch; then on windows of every UAV's local history
//!   L_actor = L_base + λ_T·L_T − λ_Q·R_Q
//! with L_base = (1 − η)·BC + η·AWBC, w = min(exp(β·\[A\]₊), w_max), A = min_j Q̄_j(s, a^β) − V(s);
//! U_i = {â_i, a_i^β} ∪ {clip(â_i + σ_π ξ)}×N_r ∪ {clip(a_i^β + σ_β ζ)}×N_r scored in the behavior and
//! the actor context; a_i* = argmax over both; τ_i = τ_max(1 − e^{−β_τ[ΔQ_i − m_τ]₊})·e^{−‖a_i* − a_i^anc‖²/σ_τ};
//! teacher ã_i = (1 − τ_i)·a_i^anc + τ_i·a_i*; L_T = MSE(â_i, ã_i);
//! R_Q = mean[Q(s, â) − Q(s, a^β)]₊ / mean|Q(s, a^β)| rewards predicted joint actions only where they beat
//! the logged ones.
//!
//! Choices the paper leaves open (exposed in [`StarCrdtConfig`]): the anchor
//! is the logged action a_i^β (corrections start from support; with τ = 0 the teacher is plain BC);
//! Q_floor is the anchor's score in the context a_i* was found in, so ΔQ_i is the paper's Δ_i(s) (eq. gain)
//! and is never negative (Lemma 1); what scores the candidates is a [`Ranker`](super::ranker) — the
//! paper's IQL critic, or a slot-reward form that ranks beam corrections only; the trust gate counts the
//! gain in the ranker's own noise (its twin gap at the pick); R_Q is divided by the batch's mean |Q| so λ_Q
//! does not depend on the reward scale; λ_T and λ_Q ramp up linearly over the first `lambda_warmup` of the
//! budget. The search and the teacher read the actor without dropout.
//! The `Crdt` variant is the ablation of [`super::crdt`]: the same actor, critic and R_Q, no candidate search,
//! no trust gate, no teacher.

use super::actors::{action_error, SequenceActor};
use super::algorithm::{Losses, OfflineAlgorithm};
use super::config::{OfflineConfig, StarCrdtConfig, TeacherSource};
use super::critic::IqlCritic;
use super::data::{masked_mean, OfflineData, ReturnToGo, WindowBatch, WindowLabels};
use super::ranker::{RankQuery, Ranker, RankerKind, RankerModels, SlotRewardModel};
use crate::LearnError;
use aeris_msgs::layout::ACTION_SIZE;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, Device, Kind, Tensor};

const A: i64 = ACTION_SIZE as i64;

/// Index of the anchor a_i^β inside a candidate set (after â_i).
pub const ANCHOR: i64 = 1;

/// `actions [.., 6]` with their movement dimensions (dx, dy, dz) taken from `movement [.., 6]`
/// (broadcast) and their beams (δ₁, δ₂, ρ) kept: a correction of the beams only.
pub fn with_movement_of(actions: &Tensor, movement: &Tensor) -> Tensor {
    let beams = Tensor::from_slice(&[0.0f32, 0.0, 0.0, 1.0, 1.0, 1.0]).to_device(actions.device());
    actions * &beams + movement * (1.0 - &beams)
}

/// U_i(s) for every UAV: `a_hat`, `a_beta` `[B,M,6]` → `[B,M,2+2N_r,6]`, ordered â, a^β, N_r around â,
/// N_r around a^β, all clipped to the action box.
pub fn candidate_set(a_hat: &Tensor, a_beta: &Tensor, n_r: usize, sigma_pi: f64, sigma_beta: f64) -> Tensor {
    let (b, m, _) = a_hat.size3().expect("[B, M, 6]");
    let n = n_r as i64;
    let around = |a: &Tensor, sigma: f64| {
        let centre = a.unsqueeze(2).expand([b, m, n, A], false);
        (&centre + centre.randn_like() * sigma).clamp(-1.0, 1.0)
    };
    Tensor::cat(
        &[
            a_hat.clamp(-1.0, 1.0).unsqueeze(2),
            a_beta.clamp(-1.0, 1.0).unsqueeze(2),
            around(a_hat, sigma_pi),
            around(a_beta, sigma_beta),
        ],
        2,
    )
}

/// The outcome of eq. rect_action for every (sample, UAV).
pub struct Rectified {
    /// a_i* `[B,M,6]`.
    pub action: Tensor,
    /// Q_φ(s, a*) in its best context `[B,M]`.
    pub score: Tensor,
    /// Q_φ of the anchor in that same context `[B,M]` (Q_floor).
    pub anchor_score: Tensor,
    /// 0 = behavior context, 1 = actor context `[B,M]` (int64).
    pub context: Tensor,
    /// Every candidate's score `[B,M,C,2]`.
    pub scores: Tensor,
}

/// a_i* ∈ argmax_{u ∈ U_i} max_{χ ∈ {β, π}} Q_φ(s, a_u^χ): each candidate of UAV i replaces only UAV i's
/// action in the logged joint action (χ = β) and in the actor's joint action (χ = π). `score(rows, a)`
/// maps the sample index of each row `[N]` (int64, into the batch) and joint actions `[N,M·6]` → `[N]`.
pub fn rectify(
    score: &dyn Fn(&Tensor, &Tensor) -> Tensor,
    a_beta: &Tensor,
    a_pi: &Tensor,
    candidates: &Tensor,
) -> Rectified {
    let (b, m, c, _) = candidates.size4().expect("[B, M, C, 6]");
    let device = a_beta.device();
    let contexts = Tensor::stack(&[a_beta, a_pi], 1).view([b, 1, 1, 2, m, A]).expand([b, m, c, 2, m, A], false);
    let own = Tensor::eye(m, (Kind::Float, device)).view([1, m, 1, 1, m, 1]);
    let replaced = candidates.view([b, m, c, 1, 1, A]);
    let joint: Tensor = &contexts * (1.0 - &own) + replaced * &own;
    let rows = Tensor::arange(b, (Kind::Int64, device)).view([b, 1, 1, 1]).expand([b, m, c, 2], false).reshape([-1]);
    let scores = score(&rows, &joint.reshape([-1, m * A])).view([b, m, c, 2]);
    let (best_score, best) = scores.view([b, m, c * 2]).max_dim(2, false);
    let candidate = best.divide_scalar_mode(2, "floor");
    let context = best.remainder(2);
    let action = candidates.gather(2, &candidate.view([b, m, 1, 1]).expand([b, m, 1, A], false), false).squeeze_dim(2);
    let anchor_score = scores.select(2, ANCHOR).gather(2, &context.unsqueeze(2), false).squeeze_dim(2);
    Rectified { action, score: best_score, anchor_score, context, scores }
}

/// τ = τ_max·(1 − exp(−[ΔQ − κ·g]₊ / g))·exp(−dist²/σ_τ) with g = max(noise, noise_floor), elementwise: no
/// trust until the claimed gain clears κ units of the ranker's own noise, then rising with the gain in
/// those units; an exact ranker (noise 0) trusts any positive gain fully.
pub fn trust_coefficient(
    delta_q: &Tensor,
    noise: &Tensor,
    distance_sq: &Tensor,
    tau_max: f64,
    margin: f64,
    noise_floor: f64,
    sigma_tau: f64,
) -> Tensor {
    let g = noise.clamp_min(noise_floor);
    let gain = ((delta_q - &g * margin) / &g).relu();
    ((-gain).exp() * (-1.0) + 1.0) * tau_max * (distance_sq * (-1.0 / sigma_tau)).exp()
}

/// |Q₁ − Q₂| of the ranker's twins at each UAV's a_i*, in the context it was found in `[B,M]`: how unsure
/// the ranker is about exactly the action it picked. `twins(rows, a)` as `rectify`'s `score`.
pub fn twin_gap(
    twins: &dyn Fn(&Tensor, &Tensor) -> (Tensor, Tensor),
    a_beta: &Tensor,
    a_pi: &Tensor,
    r: &Rectified,
) -> Tensor {
    let (b, m, _) = a_beta.size3().expect("[B, M, 6]");
    let device = a_beta.device();
    let in_actor_context = r.context.to_kind(Kind::Float).view([b, m, 1, 1]);
    let context = a_beta.unsqueeze(1) * (1.0 - &in_actor_context) + a_pi.unsqueeze(1) * &in_actor_context;
    let own = Tensor::eye(m, (Kind::Float, device)).view([1, m, m, 1]);
    let joint: Tensor = &context * (1.0 - &own) + r.action.view([b, m, 1, A]) * &own;
    let rows = Tensor::arange(b, (Kind::Int64, device)).view([b, 1]).expand([b, m], false).reshape([-1]);
    let (q1, q2) = twins(&rows, &joint.reshape([b * m, m * A]));
    (q1 - q2).abs().view([b, m])
}

/// ã = (1 − τ)·a_anc + τ·a*, with τ `[B,M]` broadcast over the action.
pub fn teacher(anchor: &Tensor, rectified: &Tensor, tau: &Tensor) -> Tensor {
    let t = tau.unsqueeze(-1);
    anchor * (1.0 - &t) + rectified * &t
}

/// The cloning error per window position `[B·M,K]` over the dimensions the teacher does not own: the
/// movement always, the beams only where the position has no label.
pub fn cloning_error_without_labelled_beams(pred: &Tensor, logged: &Tensor, labels: &WindowLabels) -> Tensor {
    let unlabelled = labels.labelled.logical_not().to_kind(Kind::Float).unsqueeze(-1);
    let movement = Tensor::from_slice(&[1.0f32, 1.0, 1.0, 0.0, 0.0, 0.0]).to_device(pred.device());
    let kept = &movement + unlabelled * (1.0 - &movement);
    ((pred - logged).square() * &kept).sum_dim_intlist(-1, false, Kind::Float)
        / kept.sum_dim_intlist(-1, false, Kind::Float)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    StarCrdt,
    /// STAR-CRDT named as its ablation `star_crdt_iql`, built from a config whose ranker is the IQL critic
    /// ([`iql_ablation_config`]).
    StarCrdtIql,
    /// No candidate search, no trust gate, no teacher.
    Crdt,
}

/// The config of the `star_crdt_iql` ablation: the paper's STAR-CRDT whatever the preset chose — the
/// candidate search ranked by the IQL critic, Table I's trust 0.35 → 0.45 anchored at the logged action.
pub fn iql_ablation_config(cfg: &OfflineConfig) -> OfflineConfig {
    let mut cfg = cfg.clone();
    let paper = StarCrdtConfig::default();
    let star = &mut cfg.star_crdt;
    star.ranker = RankerKind::Iql;
    star.teacher = paper.teacher;
    star.tau_max_start = paper.tau_max_start;
    star.tau_max_end = paper.tau_max_end;
    star.anchor_trust = paper.anchor_trust;
    cfg
}

/// Whether STAR-CRDT with `cfg` teaches with the log's beam labels.
pub fn reads_labels(cfg: &OfflineConfig) -> bool {
    cfg.star_crdt.teacher == TeacherSource::Labels
}

/// Names of the reward-model stores (an ensemble has at most this many members).
const REWARD_STORES: [&str; 10] =
    ["reward0", "reward1", "reward2", "reward3", "reward4", "reward5", "reward6", "reward7", "reward8", "reward9"];

pub struct StarCrdt {
    variant: Variant,
    actor: SequenceActor,
    critic: IqlCritic,
    /// What the ranker trains besides the critic (reward models), and the world model it may read.
    models: RankerModels,
    slot_reward: Option<SlotRewardModel>,
    cfg: OfflineConfig,
    device: Device,
}

impl StarCrdt {
    /// L_base: BC mixed with advantage-weighted BC at every target position (with labels, the labelled
    /// beam dimensions leave the cloning term: the teacher owns them). Returns it and the per-position
    /// action error.
    fn backbone_loss(
        &self,
        w: &WindowBatch,
        pred: &Tensor,
        targets: &Tensor,
        labels: Option<&WindowLabels>,
    ) -> (Tensor, Tensor) {
        let cfg = &self.cfg;
        let (b, k, m) = (w.len() as i64, self.actor.context() as i64, w.action.size()[1]);
        let weight = tch::no_grad(|| {
            let s = w.pos_state.size()[2];
            let adv = self
                .critic
                .advantage(&w.pos_state.view([b * k, s]), &w.pos_action.view([b * k, m * A]))
                .view([b, 1, k]);
            let awbc = (adv.relu() * cfg.iql.beta).exp().clamp_max(cfg.iql.w_max);
            let mix = cfg.star_crdt.awbc_mix;
            (awbc * mix + (1.0 - mix)).expand([b, m, k], false).reshape([b * m, k])
        });
        let error = action_error(pred, &w.act);
        let cloned = match labels {
            Some(l) => cloning_error_without_labelled_beams(pred, &w.act, l),
            None => error.shallow_clone(),
        };
        (masked_mean(&(&cloned * &weight), targets), error)
    }

    /// R_Q, the centralized Q-regularizer on the joint action predicted for each window's last slot, and
    /// that joint action `[B, M, 6]`.
    fn q_regularizer(&self, w: &WindowBatch, pred: &Tensor) -> (Tensor, Tensor) {
        let (b, k, m) = (w.len() as i64, self.actor.context() as i64, w.action.size()[1]);
        let a_hat = pred.select(1, k - 1).reshape([b, m, A]);
        let q_beta = tch::no_grad(|| self.critic.score(&w.state, &w.action.reshape([b, m * A])));
        let q_scale = q_beta.abs().mean(Kind::Float).clamp_min(1e-6);
        let r_q =
            (self.critic.score(&w.state, &a_hat.reshape([b, m * A])) - &q_beta).relu().mean(Kind::Float) / &q_scale;
        (r_q, a_hat)
    }

    /// The teacher ã of the candidate search at each window's last slot: candidates around the actor's and
    /// the logged action, ranked, and the pick trusted by the gate. Returns ã `[B, M, 6]` and the trust's
    /// statistics (mean τ, claimed gain and ranker noise in reward units, the share of open gates).
    fn search_teacher(
        &self,
        data: &OfflineData,
        slots: &[usize],
        w: &WindowBatch,
        a_hat: &Tensor,
        progress: f64,
    ) -> (Tensor, Losses) {
        let star = &self.cfg.star_crdt;
        let a_beta = &w.action;
        let next_state = data.next_states(slots, self.device);
        let ranker = self.ranker();
        let query = |rows: &Tensor, joint: &Tensor| {
            let index: Vec<i64> = Vec::try_from(rows.to_device(Device::Cpu)).unwrap_or_default();
            let row_slots: Vec<usize> = index.iter().map(|&i| slots[i as usize]).collect();
            let (state, next) = (w.state.index_select(0, rows), next_state.index_select(0, rows));
            ranker.twin_scores(&RankQuery { slots: &row_slots, state: &state, next_state: &next, joint })
        };
        // The search reads the actor as it acts: without dropout.
        let a_pi =
            if self.actor.dropout() > 0.0 { self.actor.last_joint(w, data.num_uavs, false) } else { a_hat.detach() };
        let mut candidates = candidate_set(&a_pi, a_beta, star.n_r, star.sigma_pi, star.sigma_beta);
        // Beam-only corrections keep the logged movement, in the candidates and in the actor's context
        // alike (a slot-reward ranker prices a slot whose UAVs end where the log says).
        let context_pi = if star.correct_movement { a_pi.shallow_clone() } else { with_movement_of(&a_pi, a_beta) };
        if !star.correct_movement {
            candidates = with_movement_of(&candidates, &a_beta.unsqueeze(2));
        }
        let score = |rows: &Tensor, joint: &Tensor| {
            let (q1, q2) = query(rows, joint);
            q1.minimum(&q2)
        };
        let r = rectify(&score, a_beta, &context_pi, &candidates);
        let delta_q = &r.score - &r.anchor_score;
        let gap = twin_gap(&query, a_beta, &context_pi, &r);
        let distance_sq = if star.anchor_trust {
            (&r.action - a_beta).square().sum_dim_intlist(-1, false, Kind::Float)
        } else {
            delta_q.zeros_like()
        };
        let tau_max = star.tau_max_start + (star.tau_max_end - star.tau_max_start) * progress;
        let (margin, floor) = (star.trust_margin, star.noise_floor);
        let tau = trust_coefficient(&delta_q, &gap, &distance_sq, tau_max, margin, floor, star.sigma_tau);
        let mean = |t: &Tensor| t.mean(Kind::Float).double_value(&[]);
        let trust = vec![
            ("trust", mean(&tau)),
            ("claimed_gain", mean(&delta_q) / data.reward_scale),
            ("ranker_noise", mean(&gap) / data.reward_scale),
            ("trust_open", mean(&tau.gt(0.0).to_kind(Kind::Float))),
        ];
        (teacher(a_beta, &r.action, &tau), trust)
    }

    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device, variant: Variant) -> Result<Self, LearnError> {
        let star = &cfg.star_crdt;
        // CRDT has no search, and a teacher of labels none either: their ranker is never read.
        let searches = variant != Variant::Crdt && star.teacher == TeacherSource::Search;
        let kind = if searches { star.ranker } else { RankerKind::Iql };
        if variant != Variant::Crdt && star.teacher == TeacherSource::Labels && !data.has_labels() {
            return Err(LearnError::InvalidConfig(
                "offline config: `star_crdt.teacher: labels` needs the log's beam labels (`trainer train` attaches \
                 them; aeris_learn::labels)"
                    .into(),
            ));
        }
        if star.ensemble > REWARD_STORES.len() {
            return Err(LearnError::InvalidConfig(format!(
                "offline config: `star_crdt.ensemble` is at most {}",
                REWARD_STORES.len()
            )));
        }
        Ok(StarCrdt {
            variant,
            actor: SequenceActor::new(cfg, data, device)?,
            critic: IqlCritic::new(data, cfg, device)?,
            models: RankerModels::new(kind, star.ensemble, data, cfg, device)?,
            slot_reward: match kind {
                RankerKind::SlotReward => Some(SlotRewardModel::new(data, &data.world)?),
                _ => None,
            },
            cfg: cfg.clone(),
            device,
        })
    }

    fn ranker(&self) -> Ranker<'_> {
        Ranker {
            kind: if self.variant == Variant::Crdt { RankerKind::Iql } else { self.cfg.star_crdt.ranker },
            critic: &self.critic,
            models: &self.models,
            slot_reward: self.slot_reward.as_ref(),
            gamma: self.cfg.gamma,
        }
    }

    /// L_T with the log's beam labels as a_i*, at every target position of the windows: τ from the label's
    /// exact gain over the logged beams (an exact ranker: no noise beyond `noise_floor`), the teacher
    /// (1 − τ)·a^β + τ·a* on the beam dimensions, and L_T = MSE(â, ã) there. Returns L_T and the trust's
    /// diagnostics.
    fn label_teacher(
        &self,
        pred: &Tensor,
        w: &WindowBatch,
        labels: &WindowLabels,
        targets: &Tensor,
        progress: f64,
        reward_scale: f64,
    ) -> (Tensor, Losses) {
        let star = &self.cfg.star_crdt;
        let beams = |t: &Tensor| t.narrow(-1, 3, 3);
        let (logged, label) = (beams(&w.act), beams(&labels.act));
        let (teacher_beams, tau) = tch::no_grad(|| {
            let distance_sq = if star.anchor_trust {
                (&label - &logged).square().sum_dim_intlist(-1, false, Kind::Float)
            } else {
                labels.gain.zeros_like()
            };
            let tau_max = star.tau_max_start + (star.tau_max_end - star.tau_max_start) * progress;
            let noise = labels.gain.zeros_like();
            let tau = trust_coefficient(
                &labels.gain,
                &noise,
                &distance_sq,
                tau_max,
                star.trust_margin,
                star.noise_floor,
                star.sigma_tau,
            );
            (teacher(&logged, &label, &tau), tau)
        });
        let mask = targets.logical_and(&labels.labelled);
        let loss = masked_mean(&action_error(&beams(pred), &teacher_beams), &mask);
        let mean = |t: &Tensor| masked_mean(t, &mask).double_value(&[]);
        let diagnostics = vec![
            ("trust", mean(&tau)),
            ("claimed_gain", mean(&labels.gain) / reward_scale),
            ("ranker_noise", 0.0),
            ("trust_open", mean(&tau.gt(0.0).to_kind(Kind::Float))),
        ];
        (loss, diagnostics)
    }

    /// One step of the critics and of the ranker's reward models, each on batches of its own.
    fn critic_update(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng) -> Losses {
        let (batch, device) = (self.cfg.batch_size, self.device);
        let step = self.critic.update(&data.transitions(&data.sample_transition_slots(rng, batch), device));
        let mut losses = vec![("q_loss", step.q_loss), ("v_loss", step.v_loss), ("q_mean", step.q_mean)];
        if !self.models.reward.is_empty() {
            let loss = self.models.update(&mut || data.transitions(&data.sample_transition_slots(rng, batch), device));
            losses.push(("reward_loss", loss));
        }
        losses
    }
}

impl OfflineAlgorithm for StarCrdt {
    fn name(&self) -> &'static str {
        match self.variant {
            Variant::StarCrdt => "star_crdt",
            Variant::StarCrdtIql => "star_crdt_iql",
            Variant::Crdt => "crdt",
        }
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, progress: f64) -> Result<Losses, LearnError> {
        let mut losses = self.critic_update(data, rng);
        let star = &self.cfg.star_crdt;
        let slots = data.sample_slots(rng, self.cfg.window_slots());
        let w = data.windows(&slots, self.actor.context(), ReturnToGo::Logged, self.device);
        let pred = self.actor.forward(&w, true);
        let targets = self.actor.target_mask(&w);
        let labels =
            w.labels.as_ref().filter(|_| self.variant != Variant::Crdt && star.teacher == TeacherSource::Labels);
        let (base_loss, error) = self.backbone_loss(&w, &pred, &targets, labels);
        let (r_q, a_hat) = self.q_regularizer(&w, &pred);
        let ramp = (progress / star.lambda_warmup.max(1e-9)).min(1.0);
        let mut loss = &base_loss - r_q.shallow_clone() * (star.lambda_q * ramp);
        losses.extend([
            ("base_loss", base_loss.double_value(&[])),
            ("action_mse", tch::no_grad(|| masked_mean(&error, &targets)).double_value(&[])),
            ("r_q", r_q.double_value(&[])),
        ]);
        if let Some(l) = labels {
            let (teacher_loss, trust) = self.label_teacher(&pred, &w, l, &targets, progress, data.reward_scale);
            // Exact labels need no warm-up: λ_T applies from the first step.
            loss += &teacher_loss * star.lambda_t;
            losses.push(("teacher_loss", teacher_loss.double_value(&[])));
            losses.extend(trust);
        } else if self.variant != Variant::Crdt {
            let (teacher_action, trust) = tch::no_grad(|| self.search_teacher(data, &slots, &w, &a_hat, progress));
            let teacher_loss = (&a_hat - &teacher_action).square().mean(Kind::Float);
            loss += &teacher_loss * (star.lambda_t * ramp);
            losses.push(("teacher_loss", teacher_loss.double_value(&[])));
            losses.extend(trust);
        }
        self.actor.step(&loss);
        losses.push(("actor_loss", loss.double_value(&[])));
        Ok(losses)
    }

    fn critic_pretrain_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng) -> Result<Losses, LearnError> {
        Ok(self.critic_update(data, rng))
    }

    fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor {
        self.actor.act(data, slots)
    }

    fn save_actor(&self, data: &OfflineData, training: serde_json::Value, path: &Path) -> Result<PathBuf, LearnError> {
        self.actor.save(data, self.name(), training, path)
    }

    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        let mut v = vec![("actor", &self.actor.vs)];
        v.extend(self.critic.stores());
        v.extend(REWARD_STORES.iter().copied().zip(self.models.reward.iter().map(|r| &r.vs)));
        v
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        let mut v = vec![("actor", &mut self.actor.vs)];
        v.extend(self.critic.stores_mut());
        v.extend(REWARD_STORES.iter().copied().zip(self.models.reward.iter_mut().map(|r| &mut r.vs)));
        v
    }

    fn resume_at(&mut self, steps: usize) {
        self.actor.set_steps(steps);
    }

    fn falling_losses(&self) -> &'static [&'static str] {
        // base_loss weighs each target by the critic's advantage, whose weights move as the critic learns.
        &["q_loss", "action_mse"]
    }
}
