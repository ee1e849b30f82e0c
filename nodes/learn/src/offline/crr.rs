//! Critic Regularized Regression (Wang et al. 2020) with the shared local Gaussian actor and centralized
//! twin critics: Q regressed to r + γ·min_j Q̄_j(s', a'), a' ~ π(o'); advantage of the logged joint action
//! A = Q(s, a) − mean_j Q(s, a_j), a_j ~ π (`samples` draws); actor
//!   L_π = −mean(f · Σ_i log π(a_i | o_i)),  f = min(exp(A/β), f_max) or 1\[A > 0\].
//! The deployed actor is the Gaussian's mean.

use super::actors::{target_of, MlpPolicy};
use super::config::CrrAdvantage;
use super::data::OfflineData;
use super::{Losses, OfflineAlgorithm, OfflineConfig};
use crate::nets::TwinCritic;
use crate::{soft_update, LearnError};
use aeris_msgs::layout::ACTION_SIZE;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, nn::OptimizerConfig, Device, Kind, Tensor};

pub struct Crr {
    actor: MlpPolicy,
    critic_vs: nn::VarStore,
    critic: TwinCritic,
    critic_target_vs: nn::VarStore,
    critic_target: TwinCritic,
    critic_opt: nn::Optimizer,
    cfg: OfflineConfig,
    device: Device,
}

impl Crr {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        let actor = MlpPolicy::new(cfg, data, true, None, device)?;
        let critic_vs = nn::VarStore::new(device);
        let (s, a) = (data.state_len, data.joint_action_len());
        let critic = TwinCritic::new(&critic_vs.root(), s, a, &cfg.critic_hidden);
        let (critic_target_vs, critic_target) =
            target_of(&critic_vs, |p| TwinCritic::new(p, s, a, &cfg.critic_hidden))?;
        let critic_opt = nn::Adam::default().build(&critic_vs, cfg.critic_learning_rate)?;
        Ok(Crr { actor, critic_vs, critic, critic_target_vs, critic_target, critic_opt, cfg: cfg.clone(), device })
    }
}

impl OfflineAlgorithm for Crr {
    fn name(&self) -> &'static str {
        "crr"
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, _progress: f64) -> Result<Losses, LearnError> {
        let c = &self.cfg.crr;
        let b = data.transitions(&data.sample_slots(rng, self.cfg.batch_size), self.device);
        let n = b.state.size()[0];
        let y = tch::no_grad(|| {
            let next = self.actor.sample(&b.next_obs).view([n, -1]);
            &b.reward + (1.0 - &b.done) * self.cfg.gamma * self.critic_target.min_q(&b.next_state, &next)
        });
        let (q1, q2) = self.critic.forward(&b.state, &b.action);
        let critic_loss = (&q1 - &y).square().mean(Kind::Float) + (&q2 - &y).square().mean(Kind::Float);
        self.critic_opt.backward_step(&critic_loss);

        let advantage = tch::no_grad(|| {
            let j = c.samples as i64;
            let s = b.state.size()[1];
            let obs = b.obs.unsqueeze(0).expand([j, n, data.num_uavs as i64, data.observation_len as i64], false);
            let sampled = self.actor.sample(&obs).view([j * n, -1]);
            let states = b.state.unsqueeze(0).expand([j, n, s], false).reshape([j * n, s]);
            let baseline = self.critic.min_q(&states, &sampled).view([j, n]).mean_dim(0, false, Kind::Float);
            self.critic.min_q(&b.state, &b.action) - baseline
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
        soft_update(&mut self.critic_target_vs, &self.critic_vs, self.cfg.polyak_tau);
        Ok(vec![
            ("critic_loss", critic_loss.double_value(&[])),
            ("q_mean", q1.mean(Kind::Float).double_value(&[])),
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
        v.extend([("critic", &self.critic_vs), ("critic_target", &self.critic_target_vs)]);
        v
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        let mut v = self.actor.stores_mut();
        v.extend([("critic", &mut self.critic_vs), ("critic_target", &mut self.critic_target_vs)]);
        v
    }

    fn falling_losses(&self) -> &'static [&'static str] {
        &["critic_loss", "neg_log_likelihood"]
    }
}
