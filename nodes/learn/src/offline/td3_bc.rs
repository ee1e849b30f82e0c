//! TD3+BC (Fujimoto & Gu 2021), with the shared local actor and centralized twin critics Q(s, a_joint):
//! critic as TD3 (target policy smoothing, clipped double Q), `policy_delay` critic updates per actor update,
//!   L_π = −λ·mean Q₁(s, π(o)) + MSE(π(o), a),  λ = α / max(mean|Q₁|, Q_floor) (detached);
//! observations normalized (o − μ)/(σ + 1e-3) as the reference does. Q_floor (ours) is a fraction of the
//! log's mean |discounted return|: the reference's λ assumes |Q| far from zero, and a critic whose Q
//! crosses zero makes it unbounded. Before the first actor update the critics are fitted to Q of the
//! log's own policy (targets from the logged next action).

use super::actors::{MlpPolicy, TargetedMlpPolicy};
use super::algorithm::{Losses, OfflineAlgorithm};
use super::config::OfflineConfig;
use super::critic::{CriticInput, TwinQ};
use super::data::{OfflineData, TransitionBatch};
use crate::{smoothed_target_action, LearnError};
use aeris_msgs::layout::ACTION_SIZE;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, Device, Kind, Tensor};

pub struct Td3Bc {
    actor: TargetedMlpPolicy,
    critic: TwinQ,
    /// Q_floor in scaled reward units.
    q_floor: f64,
    cfg: OfflineConfig,
    device: Device,
}

impl Td3Bc {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        let actor = TargetedMlpPolicy::new(MlpPolicy::new(cfg, data, false, None, device)?)?;
        let q_floor = cfg.td3_bc.q_floor_fraction * data.mean_abs_discounted_return(cfg.gamma);
        Ok(Td3Bc {
            actor,
            critic: TwinQ::new(CriticInput::Joint, data, cfg, device)?,
            q_floor,
            cfg: cfg.clone(),
            device,
        })
    }

    /// One TD update toward r + γ·min_j Q̄_j(s', a'); returns (critic loss, mean Q₁).
    fn critic_update(&mut self, b: &TransitionBatch, next_action: &Tensor) -> (f64, f64) {
        let y = tch::no_grad(|| &b.reward + self.critic.target_min_q(&b.next_state, next_action) * self.cfg.gamma);
        let (loss, q1) = self.critic.td_loss(&b.state, &b.action, &y);
        self.critic.step(&loss);
        (loss.double_value(&[]), q1.mean(Kind::Float).double_value(&[]))
    }

    fn sample(&self, data: &OfflineData, rng: &mut ChaCha8Rng) -> TransitionBatch {
        data.transitions(&data.sample_transition_slots(rng, self.cfg.batch_size), self.device)
    }
}

impl OfflineAlgorithm for Td3Bc {
    fn name(&self) -> &'static str {
        "td3_bc"
    }

    fn critic_pretrain_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng) -> Result<Losses, LearnError> {
        // Q of the log's own policy: its next action is logged.
        let b = data.transitions(&data.sample_behavior_transition_slots(rng, self.cfg.batch_size), self.device);
        let (loss, q_mean) = self.critic_update(&b, &b.next_action);
        self.critic.update_target();
        Ok(vec![("critic_loss", loss), ("q_mean", q_mean)])
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, _progress: f64) -> Result<Losses, LearnError> {
        let c = self.cfg.td3_bc.clone();
        let (mut critic_loss, mut q_mean) = (0.0, 0.0);
        let mut b = self.sample(data, rng);
        for update in 0..c.policy_delay {
            if update > 0 {
                b = self.sample(data, rng);
            }
            let n = b.state.size()[0];
            let next = tch::no_grad(|| {
                let next = self.actor.target_forward(&b.next_obs.view([-1, data.observation_len as i64]));
                smoothed_target_action(&next, c.target_noise, c.noise_clip).view([n, -1])
            });
            (critic_loss, q_mean) = self.critic_update(&b, &next);
        }
        // The actor's update on the last critic batch, as the reference does.
        let n = b.state.size()[0];
        let pi = self.actor.policy.forward(&b.obs);
        let q = self.critic.net.q1(&b.state, &pi.view([n, -1]));
        let q_size = q.abs().mean(Kind::Float).detach();
        let lambda = c.alpha / q_size.clamp_min(self.q_floor.max(1e-6));
        let bc = (&pi - b.action.view([n, data.num_uavs as i64, ACTION_SIZE as i64])).square().mean(Kind::Float);
        let actor_loss = -(&lambda * q.mean(Kind::Float)) + &bc;
        self.actor.policy.step(&actor_loss);
        self.actor.update_target(self.cfg.polyak_tau);
        self.critic.update_target();
        Ok(vec![
            ("critic_loss", critic_loss),
            ("q_mean", q_mean),
            ("actor_loss", actor_loss.double_value(&[])),
            ("bc_mse", bc.double_value(&[])),
            ("lambda", lambda.double_value(&[])),
        ])
    }

    fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor {
        self.actor.policy.act(data, slots)
    }

    fn save_actor(&self, data: &OfflineData, training: serde_json::Value, path: &Path) -> Result<PathBuf, LearnError> {
        self.actor.policy.save(data, self.name(), training, path)
    }

    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        let mut v = self.actor.stores();
        v.extend(self.critic.stores());
        v
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        let mut v = self.actor.stores_mut();
        v.extend(self.critic.stores_mut());
        v
    }

    fn falling_losses(&self) -> &'static [&'static str] {
        // Its BC term is a regularizer pulled against λ·Q, so only the TD regression must fall.
        &["critic_loss"]
    }
}
