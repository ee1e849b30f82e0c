//! The offline critics. [`TwinQ`]: twin Q networks with a Polyak target and their optimizer, the TD
//! regression block TD3+BC, CRR and OMAR share (and IQL below). [`IqlCritic`]: centralized implicit-Q
//! evaluation (IQL, paper eq. q_loss): twin Q(s, a_joint) regressed to r + γV(s'), V(s) an expectile κ of
//! min_j Q̄ (target critics, Polyak τ); STAR-CRDT, CRDT and the log-only validation criterion use it.
//! Every critic standardizes its action input with the log's statistics (the state arrives standardized).

use super::config::OfflineConfig;
use super::data::{OfflineData, TransitionBatch};
use crate::nets::{TwinCritic, ValueNet};
use crate::{soft_update, target_of, LearnError};
use aeris_msgs::layout::ACTION_SIZE;
use tch::{nn, nn::OptimizerConfig, Device, Kind, Tensor};

/// What a twin critic reads: the global state and the joint action, or one UAV's observation and action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CriticInput {
    /// Q(s, a_joint): the centralized critics.
    Joint,
    /// Q_i(o_i, a_i), shared by the UAVs (OMIGA, OMAR).
    Local,
}

impl CriticInput {
    /// A twin critic of `cfg.critic_hidden` on this input, its action standardized with the log's
    /// statistics when `cfg.critic_action_scaling`.
    pub fn twin(self, p: &nn::Path, data: &OfflineData, cfg: &OfflineConfig) -> TwinCritic {
        let floor = cfg.critic_action_std_floor as f32;
        let ((x, a), (mean, scale)) = match self {
            CriticInput::Joint => ((data.state_len, data.joint_action_len()), data.critic_action_scale(floor)),
            CriticInput::Local => ((data.observation_len, ACTION_SIZE), data.local_critic_action_scale(floor)),
        };
        let critic = TwinCritic::new(p, x, a, &cfg.critic_hidden);
        if cfg.critic_action_scaling {
            critic.scaling_actions(&mean, &scale, p.device())
        } else {
            critic
        }
    }
}

/// Twin Q_j(x, a) with a frozen Polyak target Q̄_j and an Adam optimizer.
pub struct TwinQ {
    pub vs: nn::VarStore,
    pub net: TwinCritic,
    pub target_vs: nn::VarStore,
    pub target: TwinCritic,
    opt: nn::Optimizer,
    tau: f64,
    grad_clip: Option<f64>,
}

impl TwinQ {
    pub fn new(
        input: CriticInput,
        data: &OfflineData,
        cfg: &OfflineConfig,
        device: Device,
    ) -> Result<Self, LearnError> {
        TwinQ::with(device, cfg.critic_learning_rate, cfg.polyak_tau, |p| input.twin(p, data, cfg))
    }

    /// Twins that `build` makes on a store, their target copy and Adam at `learning_rate`; Polyak `tau`.
    pub fn with(
        device: Device,
        learning_rate: f64,
        tau: f64,
        build: impl Fn(&nn::Path) -> TwinCritic,
    ) -> Result<Self, LearnError> {
        let vs = nn::VarStore::new(device);
        let net = build(&vs.root());
        let (mut target_vs, target) = target_of(&vs, build)?;
        // Gradients pass through the targets to actions (R_Q, rectification), never into them.
        target_vs.freeze();
        let opt = nn::Adam::default().build(&vs, learning_rate)?;
        Ok(TwinQ { vs, net, target_vs, target, opt, tau, grad_clip: None })
    }

    /// Clips the gradient norm of every step at `clip`.
    pub fn clipping_gradients(mut self, clip: f64) -> Self {
        self.grad_clip = Some(clip);
        self
    }

    /// (Σ_j mean (Q_j(x, a) − y)², Q₁): the TD3 reference's critic loss for a detached target `y`.
    pub fn td_loss(&self, x: &Tensor, action: &Tensor, y: &Tensor) -> (Tensor, Tensor) {
        let (q1, q2) = self.net.forward(x, action);
        ((&q1 - y).square().mean(Kind::Float) + (&q2 - y).square().mean(Kind::Float), q1)
    }

    /// One optimizer step on `loss`.
    pub fn step(&mut self, loss: &Tensor) {
        self.opt.zero_grad();
        loss.backward();
        if let Some(c) = self.grad_clip {
            self.opt.clip_grad_norm(c);
        }
        self.opt.step();
    }

    /// Q̄ ← (1 − τ)·Q̄ + τ·Q.
    pub fn update_target(&mut self) {
        soft_update(&mut self.target_vs, &self.vs, self.tau);
    }

    /// min_j Q̄_j(x, a) of the target twins.
    pub fn target_min_q(&self, x: &Tensor, action: &Tensor) -> Tensor {
        self.target.min_q(x, action)
    }

    pub fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        vec![("critic", &self.vs), ("critic_target", &self.target_vs)]
    }

    pub fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![("critic", &mut self.vs), ("critic_target", &mut self.target_vs)]
    }
}

/// ρ_κ(u) = |κ − 1{u < 0}|·u², averaged.
pub fn expectile_loss(u: &Tensor, kappa: f64) -> Tensor {
    let weight = (u.lt(0.0).to_kind(Kind::Float) * (-1.0) + kappa).abs();
    (weight * u.square()).mean(Kind::Float)
}

pub struct IqlCritic {
    pub q: TwinQ,
    pub v_vs: nn::VarStore,
    pub v: ValueNet,
    v_opt: nn::Optimizer,
    gamma: f64,
    kappa: f64,
}

/// What one IQL step measured: L_Q, L_V and the mean Q of the batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IqlStep {
    pub q_loss: f64,
    pub v_loss: f64,
    pub q_mean: f64,
}

impl IqlCritic {
    /// Centralized critics of `cfg.critic_hidden` on the log's global state and joint action.
    pub fn new(data: &OfflineData, cfg: &OfflineConfig, device: Device) -> Result<Self, LearnError> {
        let q = TwinQ::new(CriticInput::Joint, data, cfg, device)?;
        let v_vs = nn::VarStore::new(device);
        let v = ValueNet::new(&v_vs.root(), data.state_len, &cfg.critic_hidden);
        let v_opt = nn::Adam::default().build(&v_vs, cfg.critic_learning_rate)?;
        Ok(IqlCritic { q, v_vs, v, v_opt, gamma: cfg.gamma, kappa: cfg.iql.expectile })
    }

    /// One step of L_V then L_Q (every transition bootstrapped: the world has no terminal state).
    pub fn update(&mut self, b: &TransitionBatch) -> IqlStep {
        let q_bar = tch::no_grad(|| self.q.target_min_q(&b.state, &b.action));
        let v_loss = expectile_loss(&(&q_bar - self.v.forward(&b.state)), self.kappa);
        self.v_opt.backward_step(&v_loss);
        let y = tch::no_grad(|| self.td_target(b));
        let (loss, q1) = self.q.td_loss(&b.state, &b.action, &y);
        // IQL's L_Q is half the TD3 form: ½Σ_j (Q_j − y)².
        let q_loss = loss * 0.5;
        self.q.step(&q_loss);
        self.q.update_target();
        IqlStep {
            q_loss: q_loss.double_value(&[]),
            v_loss: v_loss.double_value(&[]),
            q_mean: q1.mean(Kind::Float).double_value(&[]),
        }
    }

    /// r + γV(s').
    pub fn td_target(&self, b: &TransitionBatch) -> Tensor {
        &b.reward + self.v.forward(&b.next_state) * self.gamma
    }

    /// Q_φ = min_j Q̄_j(s, a) of the target critics (the conservative score used for ranking).
    pub fn score(&self, state: &Tensor, joint_action: &Tensor) -> Tensor {
        self.q.target_min_q(state, joint_action)
    }

    /// A_IQL(s, a) = min_j Q̄_j(s, a) − V(s).
    pub fn advantage(&self, state: &Tensor, joint_action: &Tensor) -> Tensor {
        self.score(state, joint_action) - self.v.forward(state)
    }

    /// The twin target critics, (Q̄₁, Q̄₂).
    pub fn twins(&self, state: &Tensor, joint_action: &Tensor) -> (Tensor, Tensor) {
        self.q.target.forward(state, joint_action)
    }

    pub fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        vec![("q", &self.q.vs), ("q_target", &self.q.target_vs), ("v", &self.v_vs)]
    }

    pub fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![("q", &mut self.q.vs), ("q_target", &mut self.q.target_vs), ("v", &mut self.v_vs)]
    }
}

/// A one-step reward model r̂_j(x, a) (a twin, so it has a disagreement too): the critic form that prices
/// the current slot only. A diagnostic beside the IQL critic (`trainer critic-probe --rankers`). On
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
        data: &OfflineData,
        cfg: &OfflineConfig,
        on_next_state: bool,
        device: Device,
    ) -> Result<Self, LearnError> {
        let vs = nn::VarStore::new(device);
        let net = CriticInput::Joint.twin(&vs.root(), data, cfg);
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
