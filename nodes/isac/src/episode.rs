//! One episode from its seed to its report: the slot loop every runner shares — in-process rollouts, the
//! world node over DDS and the in-process bag writer — whatever supplies the joint action.

use crate::{episode_seed, Action, ActionStatus, EpisodeAccumulator, EpisodeReport, StepOutcome, World, WorldError};

pub struct EpisodeRun<'w> {
    world: &'w mut World,
    episode: u64,
    seed: u64,
    acc: EpisodeAccumulator,
    outcome: StepOutcome,
}

impl<'w> EpisodeRun<'w> {
    /// Episode `episode` of the run seeded `run_seed`, seeded the way every runner seeds it.
    pub fn start(world: &'w mut World, run_seed: u64, episode: u64) -> Self {
        Self::with_seed(world, episode, episode_seed(run_seed, episode))
    }

    /// Episode `episode` from an explicit world seed.
    pub fn with_seed(world: &'w mut World, episode: u64, seed: u64) -> Self {
        world.reset(seed);
        EpisodeRun { world, episode, seed, acc: EpisodeAccumulator::default(), outcome: StepOutcome::default() }
    }

    /// The world as it is now (before the next slot's step).
    pub fn world(&self) -> &World {
        &*self.world
    }

    pub fn is_done(&self) -> bool {
        self.world.is_done()
    }

    /// Applies `joint` and counts the slot. `status` says why each UAV flies what it flies where the
    /// caller decided it (the world node's fallbacks for a silent or rejected UAV); `None` takes the
    /// world's own resolution of each action. Returns the world after the step and the slot's outcome.
    pub fn step(
        &mut self,
        joint: &[Action],
        status: Option<&[ActionStatus]>,
    ) -> Result<(&World, &StepOutcome), WorldError> {
        self.world.step_into(joint, &mut self.outcome)?;
        self.acc.add(self.world.config(), &self.outcome, status.unwrap_or(&self.outcome.status));
        Ok((&*self.world, &self.outcome))
    }

    /// The accumulator, to count messages the caller dropped or rejected during the episode.
    pub fn accumulator(&mut self) -> &mut EpisodeAccumulator {
        &mut self.acc
    }

    pub fn finish(self) -> EpisodeReport {
        self.acc.finish(self.episode, self.seed, self.world.num_uavs())
    }
}
