//! Centralized implicit-Q evaluation (IQL, paper eq. q_loss): twin Q(s, a_joint) regressed to
//! r + γV(s'), V(s) an expectile κ of min_j Q̄ (target critics, Polyak τ). STAR-CRDT, CRDT and the
//! log-only validation criterion all use it.

use super::data::TransitionBatch;
use super::OfflineConfig;
use crate::nets::{TwinCritic, ValueNet};
use crate::{soft_update, LearnError};
use tch::{nn, nn::OptimizerConfig, Device, Kind, Tensor};

/// ρ_κ(u) = |κ − 1{u < 0}|·u², averaged.
pub fn expectile_loss(u: &Tensor, kappa: f64) -> Tensor {
    let weight = (u.lt(0.0).to_kind(Kind::Float) * (-1.0) + kappa).abs();
    (weight * u.square()).mean(Kind::Float)
}

pub struct IqlCritic {
    pub q_vs: nn::VarStore,
    pub q: TwinCritic,
    pub q_target_vs: nn::VarStore,
    pub q_target: TwinCritic,
    pub v_vs: nn::VarStore,
    pub v: ValueNet,
    q_opt: nn::Optimizer,
    v_opt: nn::Optimizer,
    gamma: f64,
    kappa: f64,
    tau: f64,
}

impl IqlCritic {
    /// Critics of `cfg.critic_hidden` on a state of `state_len` and a joint action of `action_len`.
    pub fn new(state_len: usize, action_len: usize, cfg: &OfflineConfig, device: Device) -> Result<Self, LearnError> {
        let (hidden, lr) = (&cfg.critic_hidden, cfg.critic_learning_rate);
        let q_vs = nn::VarStore::new(device);
        let q = TwinCritic::new(&q_vs.root(), state_len, action_len, hidden);
        let mut q_target_vs = nn::VarStore::new(device);
        let q_target = TwinCritic::new(&q_target_vs.root(), state_len, action_len, hidden);
        q_target_vs.copy(&q_vs)?;
        // Gradients pass through the target critics to actions (R_Q, rectification), never into them.
        q_target_vs.freeze();
        let v_vs = nn::VarStore::new(device);
        let v = ValueNet::new(&v_vs.root(), state_len, hidden);
        let q_opt = nn::Adam::default().build(&q_vs, lr)?;
        let v_opt = nn::Adam::default().build(&v_vs, lr)?;
        Ok(IqlCritic {
            q_vs,
            q,
            q_target_vs,
            q_target,
            v_vs,
            v,
            q_opt,
            v_opt,
            gamma: cfg.gamma,
            kappa: cfg.iql.expectile,
            tau: cfg.polyak_tau,
        })
    }

    /// One step of L_V then L_Q; returns (L_Q, L_V, mean Q).
    pub fn update(&mut self, b: &TransitionBatch) -> (f64, f64, f64) {
        let q_bar = tch::no_grad(|| self.q_target.min_q(&b.state, &b.action));
        let v_loss = expectile_loss(&(&q_bar - self.v.forward(&b.state)), self.kappa);
        self.v_opt.backward_step(&v_loss);
        let y = tch::no_grad(|| &b.reward + (1.0 - &b.done) * self.gamma * self.v.forward(&b.next_state));
        let (q1, q2) = self.q.forward(&b.state, &b.action);
        let q_loss = ((&q1 - &y).square() + (&q2 - &y).square()).mean(Kind::Float) * 0.5;
        self.q_opt.backward_step(&q_loss);
        soft_update(&mut self.q_target_vs, &self.q_vs, self.tau);
        (q_loss.double_value(&[]), v_loss.double_value(&[]), q1.mean(Kind::Float).double_value(&[]))
    }

    /// Q_φ = min_j Q̄_j(s, a) of the target critics (the conservative score used for ranking).
    pub fn score(&self, state: &Tensor, joint_action: &Tensor) -> Tensor {
        self.q_target.min_q(state, joint_action)
    }

    /// A_IQL(s, a) = min_j Q̄_j(s, a) − V(s).
    pub fn advantage(&self, state: &Tensor, joint_action: &Tensor) -> Tensor {
        self.score(state, joint_action) - self.v.forward(state)
    }

    pub fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        vec![("q", &self.q_vs), ("q_target", &self.q_target_vs), ("v", &self.v_vs)]
    }

    pub fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![("q", &mut self.q_vs), ("q_target", &mut self.q_target_vs), ("v", &mut self.v_vs)]
    }
}

/// A one-step reward model r̂_j(x, a) (a twin, so it has a disagreement too): the critic form that prices
/// the current slot only. A diagnostic beside the IQL critic (`trainer critic-probe --reward-model`). On
/// `x = s` it must learn where the UAVs end up; on `x = s'` (the logged next state) it sees the slot's end
/// positions, which rank beam changes (they leave s' as it is) but not moves.
pub struct RewardModel {
    pub vs: nn::VarStore,
    pub net: TwinCritic,
    opt: nn::Optimizer,
    pub on_next_state: bool,
}

impl RewardModel {
    pub fn new(
        state_len: usize,
        action_len: usize,
        cfg: &OfflineConfig,
        on_next_state: bool,
        device: Device,
    ) -> Result<Self, LearnError> {
        let vs = nn::VarStore::new(device);
        let net = TwinCritic::new(&vs.root(), state_len, action_len, &cfg.critic_hidden);
        let opt = nn::Adam::default().build(&vs, cfg.critic_learning_rate)?;
        Ok(RewardModel { vs, net, opt, on_next_state })
    }

    /// (r̂₁, r̂₂) `[N]` for states, next states and joint actions.
    pub fn forward(&self, state: &Tensor, next_state: &Tensor, action: &Tensor) -> (Tensor, Tensor) {
        self.net.forward(if self.on_next_state { next_state } else { state }, action)
    }

    /// One regression step of both heads to the (scaled) logged reward; returns the loss.
    pub fn update(&mut self, b: &TransitionBatch) -> f64 {
        let (r1, r2) = self.forward(&b.state, &b.next_state, &b.action);
        let loss = ((&r1 - &b.reward).square() + (&r2 - &b.reward).square()).mean(Kind::Float) * 0.5;
        self.opt.backward_step(&loss);
        loss.double_value(&[])
    }
}
