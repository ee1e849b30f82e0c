//! TD3+BC (Fujimoto & Gu 2021), with the shared local actor and centralized twin critics Q(s, a_joint):
//! critic as TD3 (target policy smoothing, clipped double Q), and every `policy_delay` steps
//!   L_π = −λ·mean Q₁(s, π(o)) + MSE(π(o), a),  λ = α / mean|Q₁| (detached);
//! observations normalized (o − μ)/(σ + 1e-3) as the reference does.

use super::actors::{target_of, MlpPolicy};
use super::data::OfflineData;
use super::{Losses, OfflineAlgorithm, OfflineConfig};
use crate::nets::{MlpActor, TwinCritic};
use crate::{smoothed_target_action, soft_update, LearnError};
use aeris_msgs::layout::ACTION_SIZE;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, nn::OptimizerConfig, Device, Kind, Tensor};

pub struct Td3Bc {
    actor: MlpPolicy,
    actor_target_vs: nn::VarStore,
    actor_target: MlpActor,
    critic_vs: nn::VarStore,
    critic: TwinCritic,
    critic_target_vs: nn::VarStore,
    critic_target: TwinCritic,
    critic_opt: nn::Optimizer,
    cfg: OfflineConfig,
    steps: usize,
    device: Device,
}

impl Td3Bc {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        let actor = MlpPolicy::new(cfg, data, false, None, device)?;
        let (actor_target_vs, actor_target) = target_of(&actor.vs, |p| MlpActor::new(p, actor.net.config.clone()))?;
        let critic_vs = nn::VarStore::new(device);
        let (s, a) = (data.state_len, data.joint_action_len());
        let critic = TwinCritic::new(&critic_vs.root(), s, a, &cfg.critic_hidden);
        let (critic_target_vs, critic_target) =
            target_of(&critic_vs, |p| TwinCritic::new(p, s, a, &cfg.critic_hidden))?;
        let critic_opt = nn::Adam::default().build(&critic_vs, cfg.critic_learning_rate)?;
        Ok(Td3Bc {
            actor,
            actor_target_vs,
            actor_target,
            critic_vs,
            critic,
            critic_target_vs,
            critic_target,
            critic_opt,
            cfg: cfg.clone(),
            steps: 0,
            device,
        })
    }
}

impl OfflineAlgorithm for Td3Bc {
    fn name(&self) -> &'static str {
        "td3_bc"
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, _progress: f64) -> Result<Losses, LearnError> {
        let c = &self.cfg.td3_bc;
        let b = data.transitions(&data.sample_slots(rng, self.cfg.batch_size), self.device);
        let n = b.state.size()[0];
        let y = tch::no_grad(|| {
            let next = self.actor_target.forward(&b.next_obs.view([-1, data.observation_len as i64]));
            let next = smoothed_target_action(&next, c.target_noise, c.noise_clip).view([n, -1]);
            &b.reward + (1.0 - &b.done) * self.cfg.gamma * self.critic_target.min_q(&b.next_state, &next)
        });
        let (q1, q2) = self.critic.forward(&b.state, &b.action);
        let critic_loss = (&q1 - &y).square().mean(Kind::Float) + (&q2 - &y).square().mean(Kind::Float);
        self.critic_opt.backward_step(&critic_loss);
        self.steps += 1;
        let mut losses =
            vec![("critic_loss", critic_loss.double_value(&[])), ("q_mean", q1.mean(Kind::Float).double_value(&[]))];
        if self.steps.is_multiple_of(c.policy_delay) {
            let pi = self.actor.forward(&b.obs);
            let q = self.critic.forward(&b.state, &pi.view([n, -1])).0;
            let lambda = c.alpha / q.abs().mean(Kind::Float).detach().clamp_min(1e-6);
            let bc = (&pi - b.action.view([n, data.num_uavs as i64, ACTION_SIZE as i64])).square().mean(Kind::Float);
            let actor_loss = -(lambda * q.mean(Kind::Float)) + &bc;
            self.actor.step(&actor_loss);
            soft_update(&mut self.actor_target_vs, &self.actor.vs, self.cfg.polyak_tau);
            soft_update(&mut self.critic_target_vs, &self.critic_vs, self.cfg.polyak_tau);
            losses.push(("actor_loss", actor_loss.double_value(&[])));
            losses.push(("bc_mse", bc.double_value(&[])));
        }
        Ok(losses)
    }

    fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor {
        self.actor.act(data, slots)
    }

    fn save_actor(&self, data: &OfflineData, training: serde_json::Value, path: &Path) -> Result<PathBuf, LearnError> {
        self.actor.save(data, self.name(), training, path)
    }

    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        let mut v = self.actor.stores();
        v.extend([
            ("actor_target", &self.actor_target_vs),
            ("critic", &self.critic_vs),
            ("critic_target", &self.critic_target_vs),
        ]);
        v
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        let mut v = self.actor.stores_mut();
        v.extend([
            ("actor_target", &mut self.actor_target_vs),
            ("critic", &mut self.critic_vs),
            ("critic_target", &mut self.critic_target_vs),
        ]);
        v
    }

    fn resume_at(&mut self, steps: usize) {
        self.steps = steps;
    }

    fn falling_losses(&self) -> &'static [&'static str] {
        // Its BC term is a regularizer pulled against λ·Q, so only the TD regression must fall.
        &["critic_loss"]
    }
}
