//! The one interface every offline method implements: the training driver ([`super::training`]) runs any
//! of them through it, the same way.

use super::data::OfflineData;
use crate::LearnError;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use tch::{nn, Tensor};

/// Named scalar losses of one step, e.g. `("q_loss", 0.3)`.
pub type Losses = Vec<(&'static str, f64)>;

/// What the driver needs from an algorithm.
pub trait OfflineAlgorithm {
    fn name(&self) -> &'static str;
    /// One gradient step of every network the algorithm trains. `progress` ∈ [0, 1] is the fraction of the
    /// budget done (for λ and trust schedules).
    fn train_step(&mut self, data: &OfflineData, rng: &mut ChaCha8Rng, progress: f64) -> Result<Losses, LearnError>;
    /// One gradient step of the algorithm's critics alone, on targets that do not involve its actor (IQL's
    /// V, or Q of the log's own next action): `critic_pretrain_steps` of them run before the actor's first
    /// step, so no actor follows an untrained critic. An algorithm without critics does nothing.
    fn critic_pretrain_step(&mut self, _data: &OfflineData, _rng: &mut ChaCha8Rng) -> Result<Losses, LearnError> {
        Ok(Vec::new())
    }
    /// The deterministic joint action `[V, M, 6]` the actor takes at `slots`, from the history a deployed
    /// actor would have there.
    fn act(&self, data: &OfflineData, slots: &[usize]) -> Tensor;
    /// Writes the deployable actor checkpoint.
    fn save_actor(&self, data: &OfflineData, training: serde_json::Value, path: &Path) -> Result<PathBuf, LearnError>;
    /// Every network (actor, critics, targets) for the resumable state.
    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)>;
    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)>;
    /// Called after a resume with the number of steps already done.
    fn resume_at(&mut self, _steps: usize) {}
    /// The losses a smoke run on a small log must bring down (the supervised and TD regressions).
    fn falling_losses(&self) -> &'static [&'static str];
}
