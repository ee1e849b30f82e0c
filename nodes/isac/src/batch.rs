//! Many episodes stepped together, for fast in-process training: flat buffers in, flat buffers out, the
//! same numbers as stepping each `World` alone.

use crate::action::Action;
use crate::config::{ConfigError, WorldConfig};
use crate::world::{StepOutcome, World, WorldError};

pub struct BatchedWorld {
    worlds: Vec<World>,
    outcomes: Vec<StepOutcome>,
}

impl BatchedWorld {
    pub fn new(cfg: WorldConfig, episodes: usize) -> Result<Self, ConfigError> {
        // Each world fits the limit (World::new checks); the batch must too.
        let (bytes, _) = cfg.estimated_bytes();
        let total = bytes.saturating_mul(episodes as u128) as f64;
        if total > cfg.memory_limit_bytes() {
            let reason = format!(
                "holds {episodes} worlds of about {:.1} MiB each, {:.1} GiB in all: split the batch or raise it",
                bytes as f64 / 1048576.0,
                total / 1073741824.0
            );
            return Err(ConfigError::Invalid { key: "memory_limit_mb", reason });
        }
        let world = World::new(cfg)?;
        Ok(BatchedWorld { worlds: vec![world; episodes], outcomes: vec![StepOutcome::default(); episodes] })
    }

    pub fn len(&self) -> usize {
        self.worlds.len()
    }

    pub fn is_empty(&self) -> bool {
        self.worlds.is_empty()
    }

    pub fn worlds(&self) -> &[World] {
        &self.worlds
    }

    /// What the last `step` produced, one per episode.
    pub fn outcomes(&self) -> &[StepOutcome] {
        &self.outcomes
    }

    /// Resets episode `i` with `seeds[i]`.
    pub fn reset(&mut self, seeds: &[u64]) {
        for (w, &s) in self.worlds.iter_mut().zip(seeds) {
            w.reset(s);
        }
    }

    pub fn reset_one(&mut self, index: usize, seed: u64) {
        self.worlds[index].reset(seed);
    }

    /// All local observations, `[episode][uav][feature]` flattened.
    pub fn observations_into(&self, out: &mut [f32]) {
        let Some(first) = self.worlds.first() else { return };
        let (m, n) = (first.num_uavs(), first.observation_len());
        for (e, w) in self.worlds.iter().enumerate() {
            for uav in 0..m {
                let start = (e * m + uav) * n;
                w.observe_into(uav, &mut out[start..start + n]);
            }
        }
    }

    /// Steps every episode with its joint action, `actions[episode * M + uav]`.
    pub fn step(&mut self, actions: &[Action]) -> Result<&[StepOutcome], WorldError> {
        let m = self.worlds.first().map_or(0, World::num_uavs);
        if actions.len() != m * self.worlds.len() {
            return Err(WorldError::ActionCount { got: actions.len(), expected: m * self.worlds.len() });
        }
        for ((w, out), joint) in self.worlds.iter_mut().zip(&mut self.outcomes).zip(actions.chunks(m.max(1))) {
            w.step_into(joint, out)?;
        }
        Ok(&self.outcomes)
    }
}
