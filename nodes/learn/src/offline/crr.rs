//! Critic Regularized Regression (Wang et al. 2020) with the shared local Gaussian actor and centralized
//! twin critics: Q regressed to r + γ·min_j Q̄_j(s', a'), a' ~ π(o'); advantage of the logged joint action
//! A = Q(s, a) − mean_j Q(s, a_j), a_j ~ π (`samples` draws); actor
//!   L_π = −mean(f · Σ_i log π(a_i | o_i)),  f = min(exp(A/β), f_max) or 1\[A > 0\].
//! The deployed actor is the Gaussian's mean. Before the first actor update the critics are fitted to Q
//! of the log's own policy (a' the logged next action).

use super::actors::MlpPolicy;
use super::algorithm::{Losses, OfflineAlgorithm};
use super::config::{CrrAdvantage, OfflineConfig};
use super::critic::{CriticInput, TwinQ};
use super::data::{OfflineData, TransitionBatch};
use crate::LearnError;
use aeris_msgs::layout::ACTION_SIZE;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, Device, Kind, Tensor};

pub struct Crr {
    actor: MlpPolicy,
    critic: TwinQ,
    cfg: OfflineConfig,
    device: Device,
}

impl Crr {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        let actor = MlpPolicy::new(cfg, data, true, None, device)?;
        Ok(Crr { actor, critic: TwinQ::new(CriticInput::Joint, data, cfg, device)?, cfg: cfg.clone(), device })
    }

    /// One TD update toward r + γ·min_j Q̄_j(s', a') and the target's Polyak step; (loss, mean Q₁).
    fn critic_update(&mut self, b: &TransitionBatch, next_action: &Tensor) -> (f64, f64) {
        let y = tch::no_grad(|| &b.reward + self.critic.target_min_q(&b.next_state, next_action) * self.cfg.gamma);
        let (loss, q1) = self.critic.td_loss(&b.state, &b.action, &y);
        self.critic.step(&loss);
        self.critic.update_target();
        (loss.double_value(&[]), q1.mean(Kind::Float).double_value(&[]))
    }
}

impl OfflineAlgorithm for Crr {
    fn name(&self) -> &'static str {
        "crr"
    }

    fn critic_pretrain_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng) -> Result<Losses, LearnError> {
        let b = data.transitions(&data.sample_behavior_transition_slots(rng, self.cfg.batch_size), self.device);
        let (loss, q_mean) = self.critic_update(&b, &b.next_action);
        Ok(vec![("critic_loss", loss), ("q_mean", q_mean)])
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, _progress: f64) -> Result<Losses, LearnError> {
        let c = self.cfg.crr.clone();
        let b = data.transitions(&data.sample_transition_slots(rng, self.cfg.batch_size), self.device);
        let n = b.state.size()[0];
        let next = tch::no_grad(|| self.actor.sample(&b.next_obs).view([n, -1]));
        let (critic_loss, q_mean) = self.critic_update(&b, &next);

        let advantage = tch::no_grad(|| {
            let j = c.samples as i64;
            let s = b.state.size()[1];
            let obs = b.obs.unsqueeze(0).expand([j, n, data.num_uavs as i64, data.observation_len as i64], false);
            let sampled = self.actor.sample(&obs).view([j * n, -1]);
            let states = b.state.unsqueeze(0).expand([j, n, s], false).reshape([j * n, s]);
            let baseline = self.critic.net.min_q(&states, &sampled).view([j, n]).mean_dim(0, false, Kind::Float);
            self.critic.net.min_q(&b.state, &b.action) - baseline
        });
        let f = match c.advantage {
            CrrAdvantage::Exp => (advantage / c.beta).exp().clamp_max(c.f_max),
            CrrAdvantage::Binary => advantage.gt(0.0).to_kind(Kind::Float),
        };
        let log_prob = self
            .actor
            .log_prob(&b.obs, &b.action.view([n, data.num_uavs as i64, ACTION_SIZE as i64]))
            .sum_dim_intlist(1, false, Kind::Float);
        let actor_loss = -(&f * &log_prob).mean(Kind::Float);
        self.actor.step(&actor_loss);
        Ok(vec![
            ("critic_loss", critic_loss),
            ("q_mean", q_mean),
            ("actor_loss", actor_loss.double_value(&[])),
            ("neg_log_likelihood", -log_prob.mean(Kind::Float).double_value(&[])),
            ("weight_mean", f.mean(Kind::Float).double_value(&[])),
        ])
    }

    fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor {
        self.actor.act(data, slots)
    }

    fn save_actor(&self, data: &OfflineData, training: serde_json::Value, path: &Path) -> Result<PathBuf, LearnError> {
        self.actor.save(data, self.name(), training, path)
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
        &["critic_loss", "neg_log_likelihood"]
    }
}
