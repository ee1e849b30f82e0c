//! The two deployable actor kinds every offline algorithm trains, with their optimizers and checkpoints:
//! the shared return-conditioned Transformer over a UAV's local history (DT, CRDT, STAR-CRDT), and the
//! shared MLP on the current local observation (BC, TD3+BC, CRR, OMIGA, OMAR) — the latter optionally
//! with a learned state-independent log-std for the algorithms that need log π(a|o).

use super::config::{OfflineConfig, TransformerSize, WindowTargets};
use super::data::{OfflineData, ReturnToGo, WindowBatch};
use crate::checkpoint::{self, Architecture, Sidecar};
use crate::nets::{MlpActor, MlpConfig, TransformerActor, TransformerConfig};
use crate::{soft_update, target_of, LearnError};
use aeris_msgs::layout::ACTION_SIZE;
use std::path::{Path, PathBuf};
use tch::{nn, nn::OptimizerConfig, Device, Kind, Tensor};

/// DT-style optimization of the Transformer: AdamW with weight decay, linear warm-up, gradient clipping.
pub struct SequenceActor {
    pub vs: nn::VarStore,
    pub net: TransformerActor,
    /// The training-only parts of the Transformer's config (targets, history dropout and noise).
    size: TransformerSize,
    opt: nn::Optimizer,
    lr: f64,
    warmup: usize,
    grad_clip: f64,
    steps: usize,
    return_scale: f64,
    target_return: f64,
}

impl SequenceActor {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        let vs = nn::VarStore::new(device);
        let t = &cfg.transformer;
        let net = TransformerActor::new(
            &vs.root(),
            TransformerConfig {
                observation_len: data.observation_len,
                action_size: ACTION_SIZE,
                context: t.context,
                d_model: t.d_model,
                layers: t.layers,
                heads: t.heads,
                max_timestep: data.horizon,
                dropout: t.dropout,
                past_actions: t.past_actions,
                timestep: t.timestep,
                past_feedback: t.past_feedback,
            },
        );
        let opt = nn::AdamW { wd: cfg.dt.weight_decay, ..Default::default() }.build(&vs, cfg.dt.learning_rate)?;
        Ok(SequenceActor {
            vs,
            net,
            size: t.clone(),
            opt,
            lr: cfg.dt.learning_rate,
            warmup: cfg.dt.warmup_steps,
            grad_clip: cfg.dt.grad_clip,
            steps: 0,
            return_scale: data.return_scale,
            target_return: data.target_return,
        })
    }

    pub fn context(&self) -> usize {
        self.net.config.context
    }

    pub fn dropout(&self) -> f64 {
        self.net.config.dropout
    }

    /// Predicted actions of every window position, `[B·M, K, 6]`. In training, past slots are hidden with
    /// probability `history_dropout` and their observations take noise of std `history_noise`.
    pub fn forward(&self, w: &WindowBatch, train: bool) -> Tensor {
        let k = self.context() as i64;
        let (dropout, noise) = (self.size.history_dropout, self.size.history_noise);
        if !train || k == 1 || (dropout == 0.0 && noise == 0.0) {
            return self.net.forward(&w.rtg, &w.obs, &w.act, &w.timesteps, &w.valid, train);
        }
        let device = w.obs.device();
        // 1 at the window's past slots, 0 at its last (the slot acted on stays as it is).
        let past =
            Tensor::ones([1, k], (Kind::Float, device)).index_fill(1, &Tensor::from(k - 1).to_device(device), 0.0);
        let visible = Tensor::rand(w.valid.size(), (Kind::Float, device)).ge(dropout).logical_or(&past.eq(0.0));
        let obs = &w.obs + w.obs.randn_like() * noise * past.unsqueeze(-1);
        self.net.forward_seeing(&w.rtg, &obs, &w.act, &w.timesteps, &w.valid, &visible, train)
    }

    /// The positions whose logged actions are this actor's targets `[B·M, K]`: every real slot, or only
    /// the last one.
    pub fn target_mask(&self, w: &WindowBatch) -> Tensor {
        match self.size.targets {
            WindowTargets::All => w.valid.shallow_clone(),
            WindowTargets::Last => {
                let k = self.context() as i64;
                let last = Tensor::zeros([1, k], (Kind::Bool, w.valid.device())).index_fill(
                    1,
                    &Tensor::from(k - 1).to_device(w.valid.device()),
                    1,
                );
                w.valid.logical_and(&last)
            }
        }
    }

    /// Predicted joint action of each window's last slot, `[B, M, 6]`.
    pub fn last_joint(&self, w: &WindowBatch, m: usize, train: bool) -> Tensor {
        let k = self.net.config.context as i64;
        self.forward(w, train).select(1, k - 1).reshape([-1, m as i64, ACTION_SIZE as i64])
    }

    /// The deterministic joint action `[V,M,6]` at `slots`, from the histories a deployed actor would have.
    pub fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor {
        let w = data.windows(slots, self.context(), ReturnToGo::Deployed, self.vs.device());
        tch::no_grad(|| self.last_joint(&w, data.num_uavs, false))
    }

    /// One optimizer step on `loss` (warm-up learning rate, clipped gradient norm).
    pub fn step(&mut self, loss: &Tensor) {
        self.steps += 1;
        self.opt.set_lr(self.lr * (self.steps as f64 / self.warmup.max(1) as f64).min(1.0));
        self.opt.backward_step_clip_norm(loss, self.grad_clip);
    }

    /// Restores the step counter (for the warm-up) after a resume.
    pub fn set_steps(&mut self, steps: usize) {
        self.steps = steps;
    }

    pub fn save(
        &self,
        data: &OfflineData,
        algorithm: &str,
        training: serde_json::Value,
        path: &Path,
    ) -> Result<PathBuf, LearnError> {
        let sidecar = Sidecar::new(
            Architecture::TransformerActor {
                config: self.net.config.clone(),
                return_scale: self.return_scale,
                target_return: self.target_return,
            },
            data.observation_norm.clone(),
            algorithm,
            training,
        );
        checkpoint::save(&self.vs, &sidecar, path)
    }
}

/// Shared tanh MLP actor on the normalized local observation; `log_std` (a separate store, so the deployed
/// checkpoint is the plain MLP) makes it a Gaussian policy N(π(o), σ²) for log-likelihood objectives.
pub struct MlpPolicy {
    pub vs: nn::VarStore,
    pub net: MlpActor,
    pub log_std_vs: nn::VarStore,
    log_std: Option<Tensor>,
    opt: nn::Optimizer,
    log_std_opt: Option<nn::Optimizer>,
    grad_clip: Option<f64>,
}

impl MlpPolicy {
    pub fn new(
        cfg: &OfflineConfig,
        data: &OfflineData,
        gaussian: bool,
        grad_clip: Option<f64>,
        device: Device,
    ) -> Result<Self, LearnError> {
        let vs = nn::VarStore::new(device);
        let net = MlpActor::new(
            &vs.root(),
            MlpConfig {
                observation_len: data.observation_len,
                action_size: ACTION_SIZE,
                hidden: cfg.actor_hidden.clone(),
            },
        );
        let log_std_vs = nn::VarStore::new(device);
        let log_std = gaussian.then(|| log_std_vs.root().var("log_std", &[ACTION_SIZE as i64], nn::Init::Const(-0.5)));
        let opt = nn::Adam::default().build(&vs, cfg.actor_learning_rate)?;
        let log_std_opt =
            if gaussian { Some(nn::Adam::default().build(&log_std_vs, cfg.actor_learning_rate)?) } else { None };
        Ok(MlpPolicy { vs, net, log_std_vs, log_std, opt, log_std_opt, grad_clip })
    }

    /// `[.., n]` → `[.., 6]`.
    pub fn forward(&self, obs: &Tensor) -> Tensor {
        let shape = obs.size();
        let n = *shape.last().unwrap_or(&1);
        let mut out_shape = shape.clone();
        if let Some(last) = out_shape.last_mut() {
            *last = ACTION_SIZE as i64;
        }
        self.net.forward(&obs.reshape([-1, n])).view(out_shape.as_slice())
    }

    /// The deterministic joint action `[V,M,6]` at `slots` (the mean for a Gaussian policy).
    pub fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor {
        tch::no_grad(|| self.forward(&data.observations(slots, self.vs.device())))
    }

    /// log N(a; π(o), σ²) summed over the 6 action dimensions: `obs [.., n]`, `action [.., 6]` → `[..]`.
    pub fn log_prob(&self, obs: &Tensor, action: &Tensor) -> Tensor {
        let log_std = self.log_std.as_ref().expect("a Gaussian policy").clamp(-5.0, 2.0);
        let mean = self.forward(obs);
        let z = (action - mean) / log_std.exp();
        (z.square() * (-0.5) - &log_std - 0.5 * (2.0 * std::f64::consts::PI).ln()).sum_dim_intlist(
            -1,
            false,
            Kind::Float,
        )
    }

    /// A sample of N(π(o), σ²), clipped to the action box.
    pub fn sample(&self, obs: &Tensor) -> Tensor {
        let mean = self.forward(obs);
        let std = self.log_std.as_ref().expect("a Gaussian policy").clamp(-5.0, 2.0).exp();
        (&mean + mean.randn_like() * std).clamp(-1.0, 1.0)
    }

    pub fn step(&mut self, loss: &Tensor) {
        self.opt.zero_grad();
        if let Some(o) = &mut self.log_std_opt {
            o.zero_grad();
        }
        loss.backward();
        if let Some(c) = self.grad_clip {
            self.opt.clip_grad_norm(c);
        }
        self.opt.step();
        if let Some(o) = &mut self.log_std_opt {
            o.step();
        }
    }

    pub fn save(
        &self,
        data: &OfflineData,
        algorithm: &str,
        training: serde_json::Value,
        path: &Path,
    ) -> Result<PathBuf, LearnError> {
        let sidecar = Sidecar::new(
            Architecture::MlpActor(self.net.config.clone()),
            data.observation_norm.clone(),
            algorithm,
            training,
        );
        checkpoint::save(&self.vs, &sidecar, path)
    }

    pub fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        vec![("actor", &self.vs), ("log_std", &self.log_std_vs)]
    }

    pub fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![("actor", &mut self.vs), ("log_std", &mut self.log_std_vs)]
    }
}

/// A deterministic MLP actor with its Polyak-averaged target, the target policy of TD3-style critics
/// (TD3+BC, OMAR): the actor's stores plus `actor_target`.
pub struct TargetedMlpPolicy {
    pub policy: MlpPolicy,
    target_vs: nn::VarStore,
    target: MlpActor,
}

impl TargetedMlpPolicy {
    pub fn new(policy: MlpPolicy) -> Result<Self, LearnError> {
        let (target_vs, target) = target_of(&policy.vs, |p| MlpActor::new(p, policy.net.config.clone()))?;
        Ok(TargetedMlpPolicy { policy, target_vs, target })
    }

    /// The target actor's action on rows of observations `[R, n]`.
    pub fn target_forward(&self, obs: &Tensor) -> Tensor {
        self.target.forward(obs)
    }

    /// θ̄ ← τ·θ + (1 − τ)·θ̄.
    pub fn update_target(&mut self, tau: f64) {
        soft_update(&mut self.target_vs, &self.policy.vs, tau);
    }

    pub fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        let mut v = self.policy.stores();
        v.push(("actor_target", &self.target_vs));
        v
    }

    pub fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        let mut v = self.policy.stores_mut();
        v.push(("actor_target", &mut self.target_vs));
        v
    }
}

/// Squared error per window position, averaged over the action dimensions (the MSE of the DT reference):
/// `[B·M, K, 6]` × 2 → `[B·M, K]`.
pub fn action_error(pred: &Tensor, target: &Tensor) -> Tensor {
    (pred - target).square().mean_dim(-1, false, Kind::Float)
}
