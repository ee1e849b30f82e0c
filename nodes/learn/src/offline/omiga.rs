//! OMIGA (Wang et al. 2023), offline MARL with implicit global-to-local value regularization, on the shared
//! local Gaussian actor. Local twin Q_i(o_i, a_i) and V_i(o_i) (parameters shared by the UAVs), mixed by
//! non-negative weights w(s) ≥ 0 and a bias b(s) from the global state:
//!   Q_tot = Σ_i w_i Q_i + b regressed to r + γ(Σ_i w_i(s') V_i(o'_i) + b(s'));
//!   z_i = clamp((w_i Q̄_i − w_i V_i)/α, ±10), L_V = mean(exp(z − m) + exp(−m)·w_i V_i/α), m = max(max z, −1);
//!   L_π = −mean(exp(z_i) · log π(a_i | o_i)) (weights detached, clipped at 100).
//! Neither value regression involves the actor, so the critics' pre-fit is the same two updates.

use super::actors::MlpPolicy;
use super::algorithm::{Losses, OfflineAlgorithm};
use super::config::OfflineConfig;
use super::critic::CriticInput;
use super::data::{OfflineData, TransitionBatch};
use crate::nets::{Mlp, TwinCritic, ValueNet};

use crate::{soft_update, target_of, LearnError};
use aeris_msgs::layout::ACTION_SIZE;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, nn::OptimizerConfig, Device, Kind, Tensor};

pub struct Omiga {
    actor: MlpPolicy,
    /// Local Q_i and the mixer (w, b): trained together by the Q_tot regression.
    q_vs: nn::VarStore,
    q: TwinCritic,
    mixer_w: Mlp,
    mixer_b: Mlp,
    q_target_vs: nn::VarStore,
    q_target: TwinCritic,
    v_vs: nn::VarStore,
    v: ValueNet,
    q_opt: nn::Optimizer,
    v_opt: nn::Optimizer,
    cfg: OfflineConfig,
    device: Device,
}

impl Omiga {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        let actor = MlpPolicy::new(cfg, data, true, None, device)?;
        let (n, m, s) = (data.observation_len, data.num_uavs, data.state_len);
        let q_vs = nn::VarStore::new(device);
        let q = CriticInput::Local.twin(&(q_vs.root() / "local"), data, cfg);
        let mixer_w = Mlp::new(&(q_vs.root() / "mixer_w"), s, &cfg.critic_hidden[..1.min(cfg.critic_hidden.len())], m);
        let mixer_b = Mlp::new(&(q_vs.root() / "mixer_b"), s, &cfg.critic_hidden[..1.min(cfg.critic_hidden.len())], 1);
        let (q_target_vs, q_target) = target_of(&q_vs, |p| {
            let local = CriticInput::Local.twin(&(p / "local"), data, cfg);
            // The target holds the mixer too (same layout), only its local critics are read.
            let _ = Mlp::new(&(p / "mixer_w"), s, &cfg.critic_hidden[..1.min(cfg.critic_hidden.len())], m);
            let _ = Mlp::new(&(p / "mixer_b"), s, &cfg.critic_hidden[..1.min(cfg.critic_hidden.len())], 1);
            local
        })?;
        let v_vs = nn::VarStore::new(device);
        let v = ValueNet::new(&v_vs.root(), n, &cfg.critic_hidden);
        let q_opt = nn::Adam::default().build(&q_vs, cfg.critic_learning_rate)?;
        let v_opt = nn::Adam::default().build(&v_vs, cfg.critic_learning_rate)?;
        Ok(Omiga {
            actor,
            q_vs,
            q,
            mixer_w,
            mixer_b,
            q_target_vs,
            q_target,
            v_vs,
            v,
            q_opt,
            v_opt,
            cfg: cfg.clone(),
            device,
        })
    }

    /// (w `[B,M]` ≥ 0, b `[B]`).
    fn mix(&self, state: &Tensor) -> (Tensor, Tensor) {
        (self.mixer_w.forward(state).abs(), self.mixer_b.forward(state).squeeze_dim(1))
    }

    /// The Q_tot regression, the global-to-local value regularization and the target's Polyak step;
    /// returns (L_Q, L_V, z `[B,M]`).
    fn critic_update(&mut self, b: &TransitionBatch, data: &OfflineData) -> (f64, f64, Tensor) {
        let alpha = self.cfg.omiga.alpha;
        let (bs, m, n) = (b.state.size()[0], data.num_uavs as i64, data.observation_len as i64);
        let obs = b.obs.view([bs * m, n]);
        let act = b.action.view([bs * m, ACTION_SIZE as i64]);
        let y = tch::no_grad(|| {
            let (w2, b2) = self.mix(&b.next_state);
            let v2 = self.v.forward(&b.next_obs.view([bs * m, n])).view([bs, m]);
            &b.reward + ((w2 * v2).sum_dim_intlist(1, false, Kind::Float) + b2) * self.cfg.gamma
        });
        let (w, bias) = self.mix(&b.state);
        let (q1, q2) = self.q.forward(&obs, &act);
        let total = |q: &Tensor| (&w * q.view([bs, m])).sum_dim_intlist(1, false, Kind::Float) + &bias;
        let q_loss = (total(&q1) - &y).square().mean(Kind::Float) + (total(&q2) - &y).square().mean(Kind::Float);
        self.q_opt.backward_step(&q_loss);

        let (w, q_bar) = tch::no_grad(|| (self.mix(&b.state).0, self.q_target.min_q(&obs, &act).view([bs, m])));
        let v = self.v.forward(&obs).view([bs, m]);
        let z = ((&w * &q_bar - &w * &v) / alpha).clamp(-10.0, 10.0);
        let max_z = z.max().detach().clamp_min(-1.0);
        let v_loss = ((&z - &max_z).exp() + (-&max_z).exp() * &w * &v / alpha).mean(Kind::Float);
        self.v_opt.backward_step(&v_loss);
        soft_update(&mut self.q_target_vs, &self.q_vs, self.cfg.polyak_tau);
        (q_loss.double_value(&[]), v_loss.double_value(&[]), z.detach())
    }
}

impl OfflineAlgorithm for Omiga {
    fn name(&self) -> &'static str {
        "omiga"
    }

    fn critic_pretrain_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng) -> Result<Losses, LearnError> {
        let b = data.transitions(&data.sample_transition_slots(rng, self.cfg.batch_size), self.device);
        let (q_loss, v_loss, _) = self.critic_update(&b, data);
        Ok(vec![("q_loss", q_loss), ("v_loss", v_loss)])
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, _progress: f64) -> Result<Losses, LearnError> {
        let b = data.transitions(&data.sample_transition_slots(rng, self.cfg.batch_size), self.device);
        let (bs, m) = (b.state.size()[0], data.num_uavs as i64);
        let (q_loss, v_loss, z) = self.critic_update(&b, data);
        let weight = z.detach().exp().clamp_max(100.0);
        let log_prob = self.actor.log_prob(&b.obs, &b.action.view([bs, m, ACTION_SIZE as i64]));
        let actor_loss = -(&weight * &log_prob).mean(Kind::Float);
        self.actor.step(&actor_loss);
        Ok(vec![
            ("q_loss", q_loss),
            ("v_loss", v_loss),
            ("actor_loss", actor_loss.double_value(&[])),
            ("neg_log_likelihood", -log_prob.mean(Kind::Float).double_value(&[])),
        ])
    }

    fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor {
        self.actor.act(data, slots)
    }

    fn save_actor(&self, data: &OfflineData, training: serde_json::Value, path: &Path) -> Result<PathBuf, LearnError> {
        self.actor.save(data, self.name(), training, path)
    }

    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        let mut s = self.actor.stores();
        s.extend([("q", &self.q_vs), ("q_target", &self.q_target_vs), ("v", &self.v_vs)]);
        s
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        let mut s = self.actor.stores_mut();
        s.extend([("q", &mut self.q_vs), ("q_target", &mut self.q_target_vs), ("v", &mut self.v_vs)]);
        s
    }

    fn falling_losses(&self) -> &'static [&'static str] {
        &["q_loss"]
    }
}
