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
//! Choices the paper leaves open (exposed in [`StarCrdtConfig`](super::config::StarCrdtConfig)): the anchor
//! is the logged action a_i^β (corrections start from support; with τ = 0 the teacher is plain BC);
//! Q_floor is the anchor's score in the context a_i* was found in, so ΔQ_i is the paper's Δ_i(s) (eq. gain)
//! and is never negative (Lemma 1); ΔQ and R_Q are divided by the batch's mean |Q| so β_τ, m_τ and λ_Q do
//! not depend on the reward scale; λ_T and λ_Q ramp up linearly over the first `lambda_warmup` of the budget.
//! The `Crdt` variant is the ablation of [`super::crdt`]: the same actor, critic and R_Q, no candidate search,
//! no trust gate, no teacher.

use super::actors::{action_error, SequenceActor};
use super::critic::IqlCritic;
use super::data::{masked_mean, OfflineData, ReturnToGo};
use super::{Losses, OfflineAlgorithm, OfflineConfig};
use crate::LearnError;
use aeris_msgs::layout::ACTION_SIZE;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, Device, Kind, Tensor};

const A: i64 = ACTION_SIZE as i64;

/// Index of the anchor a_i^β inside a candidate set (after â_i).
pub const ANCHOR: i64 = 1;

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
/// action in the logged joint action (χ = β) and in the actor's joint action (χ = π). `critic(s, a)` maps
/// `[N,S]`, `[N,M·6]` → `[N]`.
pub fn rectify(
    critic: &dyn Fn(&Tensor, &Tensor) -> Tensor,
    state: &Tensor,
    a_beta: &Tensor,
    a_pi: &Tensor,
    candidates: &Tensor,
) -> Rectified {
    let (b, m, c, _) = candidates.size4().expect("[B, M, C, 6]");
    let s = state.size()[1];
    let device = state.device();
    let contexts = Tensor::stack(&[a_beta, a_pi], 1).view([b, 1, 1, 2, m, A]).expand([b, m, c, 2, m, A], false);
    let own = Tensor::eye(m, (Kind::Float, device)).view([1, m, 1, 1, m, 1]);
    let replaced = candidates.view([b, m, c, 1, 1, A]);
    let joint: Tensor = &contexts * (1.0 - &own) + replaced * &own;
    let states = state.view([b, 1, 1, 1, s]).expand([b, m, c, 2, s], false).reshape([-1, s]);
    let scores = critic(&states, &joint.reshape([-1, m * A])).view([b, m, c, 2]);
    let (score, best) = scores.view([b, m, c * 2]).max_dim(2, false);
    let candidate = best.divide_scalar_mode(2, "floor");
    let context = best.remainder(2);
    let action = candidates.gather(2, &candidate.view([b, m, 1, 1]).expand([b, m, 1, A], false), false).squeeze_dim(2);
    let anchor_score = scores.select(2, ANCHOR).gather(2, &context.unsqueeze(2), false).squeeze_dim(2);
    Rectified { action, score, anchor_score, context, scores }
}

/// τ = τ_max·(1 − exp(−β_τ·[ΔQ/q_scale − m_τ]₊))·exp(−dist²/σ_τ), elementwise.
pub fn trust_coefficient(
    delta_q: &Tensor,
    q_scale: &Tensor,
    distance_sq: &Tensor,
    tau_max: f64,
    beta_tau: f64,
    m_tau: f64,
    sigma_tau: f64,
) -> Tensor {
    let gain = (delta_q / q_scale - m_tau).relu();
    ((gain * (-beta_tau)).exp() * (-1.0) + 1.0) * tau_max * (distance_sq * (-1.0 / sigma_tau)).exp()
}

/// |Q̄₁ − Q̄₂| of the twin target critics at each UAV's a_i*, in the context it was found in `[B,M]`:
/// how unsure the critic is about exactly the action it picked.
pub fn twin_gap(
    critic: &dyn Fn(&Tensor, &Tensor) -> (Tensor, Tensor),
    state: &Tensor,
    a_beta: &Tensor,
    a_pi: &Tensor,
    r: &Rectified,
) -> Tensor {
    let (b, m, _) = a_beta.size3().expect("[B, M, 6]");
    let s = state.size()[1];
    let in_actor_context = r.context.to_kind(Kind::Float).view([b, m, 1, 1]);
    let context = a_beta.unsqueeze(1) * (1.0 - &in_actor_context) + a_pi.unsqueeze(1) * &in_actor_context;
    let own = Tensor::eye(m, (Kind::Float, state.device())).view([1, m, m, 1]);
    let joint: Tensor = &context * (1.0 - &own) + r.action.view([b, m, 1, A]) * &own;
    let states = state.view([b, 1, s]).expand([b, m, s], false).reshape([-1, s]);
    let (q1, q2) = critic(&states, &joint.reshape([b * m, m * A]));
    (q1 - q2).abs().view([b, m])
}

/// 1 where the claimed gain clears κ times the twins' disagreement at the pick, else 0 (κ = 0: always 1):
/// a correction whose gain the critic cannot tell from its own uncertainty earns no trust.
pub fn uncertainty_gate(delta_q: &Tensor, gap: &Tensor, kappa: f64) -> Tensor {
    if kappa <= 0.0 {
        return delta_q.ones_like();
    }
    delta_q.gt_tensor(&(gap * kappa)).to_kind(Kind::Float)
}

/// ã = (1 − τ)·a_anc + τ·a*, with τ `[B,M]` broadcast over the action.
pub fn teacher(anchor: &Tensor, rectified: &Tensor, tau: &Tensor) -> Tensor {
    let t = tau.unsqueeze(-1);
    anchor * (1.0 - &t) + rectified * &t
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variant {
    StarCrdt,
    /// No candidate search, no trust gate, no teacher.
    Crdt,
}

pub struct StarCrdt {
    variant: Variant,
    actor: SequenceActor,
    critic: IqlCritic,
    cfg: OfflineConfig,
    device: Device,
}

impl StarCrdt {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device, variant: Variant) -> Result<Self, LearnError> {
        Ok(StarCrdt {
            variant,
            actor: SequenceActor::new(cfg, data, device)?,
            critic: IqlCritic::new(data.state_len, data.joint_action_len(), cfg, device)?,
            cfg: cfg.clone(),
            device,
        })
    }
}

impl OfflineAlgorithm for StarCrdt {
    fn name(&self) -> &'static str {
        match self.variant {
            Variant::StarCrdt => "star_crdt",
            Variant::Crdt => "crdt",
        }
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, progress: f64) -> Result<Losses, LearnError> {
        let cfg = &self.cfg;
        let star = &cfg.star_crdt;
        let m = data.num_uavs as i64;
        let (q_loss, v_loss, q_mean) =
            self.critic.update(&data.transitions(&data.sample_slots(rng, cfg.batch_size), self.device));

        let w = data.windows(
            &data.sample_slots(rng, cfg.window_slots(data.num_uavs)),
            self.actor.context(),
            ReturnToGo::Logged,
            self.device,
        );
        let (b, k) = (w.len() as i64, self.actor.context() as i64);
        let pred = self.actor.forward(&w, true);

        // Backbone: BC mixed with advantage-weighted BC at every window position.
        let weight = tch::no_grad(|| {
            let s = w.pos_state.size()[2];
            let adv = self
                .critic
                .advantage(&w.pos_state.view([b * k, s]), &w.pos_action.view([b * k, m * A]))
                .view([b, 1, k]);
            let awbc = (adv.relu() * cfg.iql.beta).exp().clamp_max(cfg.iql.w_max);
            (awbc * star.awbc_mix + (1.0 - star.awbc_mix)).expand([b, m, k], false).reshape([b * m, k])
        });
        let base_loss = masked_mean(&(action_error(&pred, &w.act) * &weight), &w.valid);

        // Centralized Q-regularizer on the joint action predicted for each window's last slot.
        let a_hat = pred.select(1, k - 1).reshape([b, m, A]);
        let a_beta = &w.action;
        let q_beta = tch::no_grad(|| self.critic.score(&w.state, &a_beta.reshape([b, m * A])));
        let q_scale = q_beta.abs().mean(Kind::Float).clamp_min(1e-6);
        let r_q =
            (self.critic.score(&w.state, &a_hat.reshape([b, m * A])) - &q_beta).relu().mean(Kind::Float) / &q_scale;

        let ramp = (progress / star.lambda_warmup.max(1e-9)).min(1.0);
        let mut loss = &base_loss - r_q.shallow_clone() * (star.lambda_q * ramp);
        let mut losses: Losses = vec![
            ("q_loss", q_loss),
            ("v_loss", v_loss),
            ("q_mean", q_mean),
            ("base_loss", base_loss.double_value(&[])),
            ("r_q", r_q.double_value(&[])),
        ];

        if self.variant == Variant::StarCrdt {
            let (teacher_action, tau, (gain, opened)) = tch::no_grad(|| {
                let a_pi = a_hat.detach();
                let candidates = candidate_set(&a_pi, a_beta, star.n_r, star.sigma_pi, star.sigma_beta);
                let critic = &self.critic;
                let r = rectify(&|s, a| critic.score(s, a), &w.state, a_beta, &a_pi, &candidates);
                let delta_q = &r.score - &r.anchor_score;
                let distance_sq = (&r.action - a_beta).square().sum_dim_intlist(-1, false, Kind::Float);
                let tau_max = star.tau_max_start + (star.tau_max_end - star.tau_max_start) * progress;
                // The twin gap costs a critic pass; without a gate (κ = 0) nothing reads it.
                let gate = if star.uncertainty_kappa > 0.0 {
                    let gap = twin_gap(&|s, a| critic.q_target.forward(s, a), &w.state, a_beta, &a_pi, &r);
                    uncertainty_gate(&delta_q, &gap, star.uncertainty_kappa)
                } else {
                    delta_q.ones_like()
                };
                let tau = trust_coefficient(
                    &delta_q,
                    &q_scale,
                    &distance_sq,
                    tau_max,
                    star.beta_tau,
                    star.m_tau,
                    star.sigma_tau,
                ) * &gate;
                let opened = gate.mean(Kind::Float).double_value(&[]);
                (
                    teacher(a_beta, &r.action, &tau),
                    tau,
                    ((delta_q / &q_scale).mean(Kind::Float).double_value(&[]), opened),
                )
            });
            let teacher_loss = (&a_hat - &teacher_action).square().mean(Kind::Float);
            loss += &teacher_loss * (star.lambda_t * ramp);
            losses.push(("teacher_loss", teacher_loss.double_value(&[])));
            losses.push(("trust", tau.mean(Kind::Float).double_value(&[])));
            losses.push(("relative_gain", gain));
            losses.push(("gate_open", opened));
        }
        self.actor.step(&loss);
        losses.push(("actor_loss", loss.double_value(&[])));
        Ok(losses)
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
        v
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        let mut v = vec![("actor", &mut self.actor.vs)];
        v.extend(self.critic.stores_mut());
        v
    }

    fn resume_at(&mut self, steps: usize) {
        self.actor.set_steps(steps);
    }

    fn falling_losses(&self) -> &'static [&'static str] {
        &["q_loss", "base_loss"]
    }
}
