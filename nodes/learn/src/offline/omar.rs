//! OMAR (Pan et al. 2022), offline MARL with actor rectification, on the shared local deterministic actor:
//! local twin critics Q_i(o_i, a_i) with TD3 targets on the team reward plus a CQL term
//! (logsumexp over uniform actions − Q of the logged action); the actor is pulled toward the better of its
//! own action and the best of a sampling search (iterations × samples from N(μ, σ), refit to the elites):
//!   L_π = c·MSE(π(o), a*) − (1 − c)·Q₁(o, π(o)) + 1e-3·mean π², gradients clipped.
//! Before the first actor update the critics are fitted (TD and CQL terms) with the logged next action in
//! the targets.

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

const A: i64 = ACTION_SIZE as i64;

pub struct Omar {
    actor: TargetedMlpPolicy,
    critic: TwinQ,
    cfg: OfflineConfig,
    device: Device,
}

impl Omar {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        let actor = TargetedMlpPolicy::new(MlpPolicy::new(cfg, data, false, Some(cfg.omar.grad_clip), device)?)?;
        let critic = TwinQ::new(CriticInput::Local, data, cfg, device)?.clipping_gradients(cfg.omar.grad_clip);
        Ok(Omar { actor, critic, cfg: cfg.clone(), device })
    }

    /// One update of the local critics: TD toward r + γ·min_j Q̄_j(o', a'_i) on the team reward, plus the
    /// CQL term; `next_action [B·M,6]`. Returns (TD loss, CQL loss).
    fn critic_update(&mut self, b: &TransitionBatch, next_action: &Tensor, m: i64) -> (f64, f64) {
        let c = &self.cfg.omar;
        let (bs, n) = (b.state.size()[0], b.obs.size()[2]);
        let obs = b.obs.view([bs * m, n]);
        let act = b.action.view([bs * m, A]);
        let next_obs = b.next_obs.view([bs * m, n]);
        let team = b.reward.unsqueeze(1).expand([bs, m], false).reshape([bs * m]);
        let y = tch::no_grad(|| team + self.critic.target_min_q(&next_obs, next_action) * self.cfg.gamma);
        let (q1, q2) = self.critic.net.forward(&obs, &act);
        let td_loss = (&q1 - &y).square().mean(Kind::Float) + (&q2 - &y).square().mean(Kind::Float);
        let uniform = Tensor::rand([bs * m, c.cql_samples as i64, A], (Kind::Float, self.device)) * 2.0 - 1.0;
        let o_rep = obs.unsqueeze(1).expand([bs * m, c.cql_samples as i64, n], false).reshape([-1, n]);
        let (r1, r2) = self.critic.net.forward(&o_rep, &uniform.reshape([-1, A]));
        let cql = |r: &Tensor, q: &Tensor| (r.view([bs * m, -1]).logsumexp(&[1i64][..], false) - q).mean(Kind::Float);
        let cql_loss = cql(&r1, &q1) + cql(&r2, &q2);
        self.critic.step(&(&td_loss + &cql_loss * c.cql_alpha));
        (td_loss.double_value(&[]), cql_loss.double_value(&[]))
    }

    /// Q₁ of `samples [N,S,6]` at `obs [N,n]` → `[N,S]`.
    fn q1_of_samples(&self, obs: &Tensor, samples: &Tensor) -> Tensor {
        let (rows, count, _) = samples.size3().expect("[N, S, 6]");
        let n = obs.size()[1];
        let o = obs.unsqueeze(1).expand([rows, count, n], false).reshape([rows * count, n]);
        self.critic.net.q1(&o, &samples.reshape([rows * count, A])).view([rows, count])
    }
}

impl OfflineAlgorithm for Omar {
    fn name(&self) -> &'static str {
        "omar"
    }

    fn critic_pretrain_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng) -> Result<Losses, LearnError> {
        let b = data.transitions(&data.sample_behavior_transition_slots(rng, self.cfg.batch_size), self.device);
        let (td_loss, cql_loss) = self.critic_update(&b, &b.next_action.view([-1, A]), data.num_uavs as i64);
        self.critic.update_target();
        Ok(vec![("td_loss", td_loss), ("cql_loss", cql_loss)])
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, _progress: f64) -> Result<Losses, LearnError> {
        let c = self.cfg.omar.clone();
        let b = data.transitions(&data.sample_transition_slots(rng, self.cfg.batch_size), self.device);
        let (bs, m, n) = (b.state.size()[0], data.num_uavs as i64, data.observation_len as i64);
        let obs = b.obs.view([bs * m, n]);
        let next = tch::no_grad(|| {
            let next = self.actor.target_forward(&b.next_obs.view([bs * m, n]));
            smoothed_target_action(&next, c.target_noise, c.noise_clip)
        });
        let (td_loss, cql_loss) = self.critic_update(&b, &next, m);

        // Sampling search for a better action than the actor's own.
        let pi = self.actor.policy.forward(&obs);
        let (target_action, q_pi_value) = tch::no_grad(|| {
            let rows = bs * m;
            let mut mean = Tensor::full([rows, 1, A], c.init_mean, (Kind::Float, self.device));
            let mut std = Tensor::full([rows, 1, A], c.init_std, (Kind::Float, self.device));
            let mut best = (
                Tensor::zeros([rows], (Kind::Float, self.device)),
                Tensor::zeros([rows, A], (Kind::Float, self.device)),
            );
            for _ in 0..c.iterations {
                let samples = (&mean + &std * Tensor::randn([rows, c.samples as i64, A], (Kind::Float, self.device)))
                    .clamp(-1.0, 1.0);
                let q = self.q1_of_samples(&obs, &samples);
                let (_, elite) = q.topk(c.elites as i64, 1, true, false);
                let elites = samples.gather(1, &elite.unsqueeze(-1).expand([rows, c.elites as i64, A], false), false);
                mean = elites.mean_dim(1, true, Kind::Float);
                std = elites.std_dim(1, false, true).clamp_min(1e-3);
                let (bq, bi) = q.max_dim(1, false);
                best =
                    (bq, samples.gather(1, &bi.view([rows, 1, 1]).expand([rows, 1, A], false), false).squeeze_dim(1));
            }
            let q_pi = self.critic.net.q1(&obs, &pi.detach());
            let better = best.0.gt_tensor(&q_pi).unsqueeze(1).to_kind(Kind::Float);
            (&best.1 * &better + pi.detach() * (1.0 - &better), q_pi.mean(Kind::Float).double_value(&[]))
        });
        let q_pi = self.critic.net.q1(&obs, &pi);
        let actor_loss = (&pi - &target_action).square().mean(Kind::Float) * c.coef
            - q_pi.mean(Kind::Float) * (1.0 - c.coef)
            + pi.square().mean(Kind::Float) * 1e-3;
        self.actor.policy.step(&actor_loss);
        self.actor.update_target(self.cfg.polyak_tau);
        self.critic.update_target();
        Ok(vec![
            ("td_loss", td_loss),
            ("cql_loss", cql_loss),
            ("actor_loss", actor_loss.double_value(&[])),
            ("q_pi", q_pi_value),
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
        &["td_loss"]
    }
}
