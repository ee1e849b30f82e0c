//! Decision Transformer (Chen et al. 2021) on each UAV's local history, shared by all UAVs: return-
//! conditioned causal Transformer, MSE to the logged action at every position of a K-slot window,
//! returns-to-go ÷ a return scale, AdamW with warm-up and gradient clipping; at run time R̂ starts at the
//! log's best local return and each observed reward is subtracted. Same size as STAR-CRDT's actor.

use super::actors::{action_error, SequenceActor};
use super::algorithm::{Losses, OfflineAlgorithm};
use super::config::OfflineConfig;
use super::data::{masked_mean, OfflineData, ReturnToGo};
use crate::LearnError;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, Device, Tensor};

pub struct Dt {
    actor: SequenceActor,
    window_slots: usize,
    device: Device,
}

impl Dt {
    pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<Self, LearnError> {
        Ok(Dt { actor: SequenceActor::new(cfg, data, device)?, window_slots: cfg.window_slots(), device })
    }
}

impl OfflineAlgorithm for Dt {
    fn name(&self) -> &'static str {
        "dt"
    }

    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, _progress: f64) -> Result<Losses, LearnError> {
        let w = data.windows(
            &data.sample_slots(rng, self.window_slots),
            self.actor.context(),
            ReturnToGo::Logged,
            self.device,
        );
        let loss = masked_mean(&action_error(&self.actor.forward(&w, true), &w.act), &self.actor.target_mask(&w));
        self.actor.step(&loss);
        Ok(vec![("action_mse", loss.double_value(&[]))])
    }

    fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor {
        self.actor.act(data, slots)
    }

    fn save_actor(&self, data: &OfflineData, training: serde_json::Value, path: &Path) -> Result<PathBuf, LearnError> {
        self.actor.save(data, self.name(), training, path)
    }

    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        vec![("actor", &self.actor.vs)]
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![("actor", &mut self.actor.vs)]
    }

    fn resume_at(&mut self, steps: usize) {
        self.actor.set_steps(steps);
    }

    fn falling_losses(&self) -> &'static [&'static str] {
        &["action_mse"]
    }
}
