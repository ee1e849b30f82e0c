//! Behavior cloning: the shared deterministic tanh MLP actor regressed (MSE) onto every UAV's logged action
//! from its normalized local observation.

use super::actors::MlpPolicy;
use super::data::OfflineData;
use super::{Losses, OfflineAlgorithm, OfflineConfig};
use crate::LearnError;
use aeris_msgs::layout::ACTION_SIZE;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, Device, Kind, Tensor};

pub struct Bc {
    actor: MlpPolicy,
    batch_size: usize,
    device: Device,
}

impl Bc {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        Ok(Bc { actor: MlpPolicy::new(cfg, data, false, None, device)?, batch_size: cfg.batch_size, device })
    }
}

impl OfflineAlgorithm for Bc {
    fn name(&self) -> &'static str {
        "bc"
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, _progress: f64) -> Result<Losses, LearnError> {
        let b = data.transitions(&data.sample_slots(rng, self.batch_size), self.device);
        let logged = b.action.view([b.obs.size()[0], data.num_uavs as i64, ACTION_SIZE as i64]);
        let loss = (self.actor.forward(&b.obs) - logged).square().mean(Kind::Float);
        self.actor.step(&loss);
        Ok(vec![("bc_mse", loss.double_value(&[]))])
    }

    fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor {
        self.actor.act(data, slots)
    }

    fn save_actor(&self, data: &OfflineData, training: serde_json::Value, path: &Path) -> Result<PathBuf, LearnError> {
        self.actor.save(data, self.name(), training, path)
    }

    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        self.actor.stores()
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        self.actor.stores_mut()
    }

    fn falling_losses(&self) -> &'static [&'static str] {
        &["bc_mse"]
    }
}
