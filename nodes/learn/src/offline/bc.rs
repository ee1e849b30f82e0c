//! Behavior cloning: the shared deterministic tanh MLP actor regressed (MSE) onto every UAV's logged action
//! from its normalized local observation. `bc_labels` regresses the same actor onto the log's beam labels
//! instead (the logged movement, the labels' beams; `aeris_learn::labels`): the companion that shows what
//! the labels alone give, without a Transformer, a local history, critics or a trust gate.

use super::actors::MlpPolicy;
use super::algorithm::{Losses, OfflineAlgorithm};
use super::config::OfflineConfig;
use super::data::OfflineData;
use crate::LearnError;
use aeris_msgs::layout::ACTION_SIZE;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, Device, Kind, Tensor};

pub struct Bc {
    actor: MlpPolicy,
    batch_size: usize,
    /// Regress the beam labels rather than the logged actions.
    labels: bool,
    device: Device,
}

impl Bc {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        Ok(Bc {
            actor: MlpPolicy::new(cfg, data, false, None, device)?,
            batch_size: cfg.batch_size,
            labels: false,
            device,
        })
    }

    /// `bc_labels`: the same actor on the log's beam labels.
    pub fn on_labels(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        if !data.has_labels() {
            return Err(LearnError::InvalidConfig(
                "bc_labels needs the log's beam labels (`trainer train` attaches them; aeris_learn::labels)".into(),
            ));
        }
        Ok(Bc { labels: true, ..Self::new(cfg, data, device)? })
    }
}

impl OfflineAlgorithm for Bc {
    fn name(&self) -> &'static str {
        if self.labels {
            "bc_labels"
        } else {
            "bc"
        }
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, _progress: f64) -> Result<Losses, LearnError> {
        let slots = data.sample_slots(rng, self.batch_size);
        let b = data.transitions(&slots, self.device);
        let target = match data.label_actions(&slots, self.device).filter(|_| self.labels) {
            Some((labelled_actions, _)) => labelled_actions,
            None => b.action.view([b.obs.size()[0], data.num_uavs as i64, ACTION_SIZE as i64]),
        };
        let loss = (self.actor.forward(&b.obs) - target).square().mean(Kind::Float);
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
