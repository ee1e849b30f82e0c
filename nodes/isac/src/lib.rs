//! The multi-UAV ISAC world model of AERIS (docs/world-model.md "World model") as a pure library: no ROS, no torch.
//!
//! `World` is one episode; `BatchedWorld` steps many at once for training; `Policy` is what drives a UAV
//! from its local observation; `rollout` runs a fleet of policies for one episode in-process, the reference
//! that the ROS 2 graph must reproduce exactly.

pub mod action;
pub mod batch;
pub mod beams;
pub mod channel;
pub mod config;
pub mod episode;
pub mod metrics;
pub mod mobility;
pub mod policy;
pub mod roads;
pub mod world;

pub use action::{resolve_action, Action, ActionStatus, FALLBACK_ACTION};
pub use batch::BatchedWorld;
pub use beams::{BeamOptimum, BeamSearch, LocalBeamOptimizer, LocalBeams, LocalBeamsBatch};
pub use config::{ConfigError, Mobility, RewardWeights, WorldConfig};
pub use episode::EpisodeRun;
pub use metrics::{format_table, EpisodeAccumulator, EpisodeReport, EpisodeTable};
pub use policy::{BatchPolicy, HeuristicPolicy, NoisyPolicy, PerRow, Policy, PolicyError};
pub use world::{SlotPositions, StepOutcome, World, WorldError};

/// The seed of episode `episode` of a run seeded with `run_seed` (SplitMix64 of both), so runs with
/// different seeds draw unrelated episodes and every runner numbers them the same way.
pub fn episode_seed(run_seed: u64, episode: u64) -> u64 {
    fn splitmix64(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    splitmix64(run_seed ^ splitmix64(episode))
}

#[derive(Debug, thiserror::Error)]
pub enum RolloutError {
    #[error("{expected} UAVs need {expected} policies, got {got}")]
    PolicyCount { got: usize, expected: usize },
    #[error("UAV {uav}: {source}")]
    Policy {
        uav: usize,
        #[source]
        source: PolicyError,
    },
    #[error("batched policy: {0}")]
    BatchPolicy(#[source] PolicyError),
    #[error(transparent)]
    World(#[from] WorldError),
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// Runs episodes `episodes` of the run seeded `run_seed` (episode e from `episode_seed(run_seed, e)`), the
/// way every runner numbers and seeds them.
pub fn rollouts(
    world: &mut World,
    policies: &mut [Box<dyn Policy>],
    run_seed: u64,
    episodes: std::ops::Range<u64>,
) -> Result<Vec<EpisodeReport>, RolloutError> {
    rollouts_observed(world, policies, run_seed, episodes, &mut |_, _| {})
}

/// [`rollouts`], calling `on_slot` after every slot with the world (positions, association) and the slot's
/// outcome (the applied joint action, the reward terms).
pub fn rollouts_observed(
    world: &mut World,
    policies: &mut [Box<dyn Policy>],
    run_seed: u64,
    episodes: std::ops::Range<u64>,
    on_slot: &mut dyn FnMut(&World, &StepOutcome),
) -> Result<Vec<EpisodeReport>, RolloutError> {
    episodes.map(|e| rollout_observed(world, policies, e, episode_seed(run_seed, e), on_slot)).collect()
}

/// [`rollouts_observed`] with every episode stepped in lockstep (they all last `horizon` slots) and the
/// policy acting once per slot on all (episode, UAV) rows: the same episodes, seeds and metrics. `on_slot`
/// gets each episode's index in `episodes` with its world and outcome, episode by episode within a slot.
pub fn batched_rollouts(
    cfg: &WorldConfig,
    policy: &mut dyn BatchPolicy,
    run_seed: u64,
    episodes: std::ops::Range<u64>,
    on_slot: &mut dyn FnMut(usize, &World, &StepOutcome),
) -> Result<Vec<EpisodeReport>, RolloutError> {
    batched_rollouts_overseen(cfg, policy, run_seed, episodes, &mut |_, _| {}, on_slot)
}

/// [`batched_rollouts`] with `oversee` shown each episode's world and the joint action its UAVs chose,
/// which it may change before the world applies it: for controllers that read more than a UAV's own
/// observation (the global-state oracle of `isac::beams::oracle_beams`), so evaluation only.
pub fn batched_rollouts_overseen(
    cfg: &WorldConfig,
    policy: &mut dyn BatchPolicy,
    run_seed: u64,
    episodes: std::ops::Range<u64>,
    oversee: &mut dyn FnMut(&World, &mut [Action]),
    on_slot: &mut dyn FnMut(usize, &World, &StepOutcome),
) -> Result<Vec<EpisodeReport>, RolloutError> {
    let ids: Vec<u64> = episodes.collect();
    let mut batch = BatchedWorld::new(cfg.clone(), ids.len())?;
    let seeds: Vec<u64> = ids.iter().map(|&e| episode_seed(run_seed, e)).collect();
    batch.reset(&seeds);
    let m = cfg.num_uavs;
    let rows = ids.len() * m;
    policy.reset_rows(rows);
    let n = batch.worlds().first().map_or(0, World::observation_len);
    let mut observations = vec![0.0; rows * n];
    let mut actions = vec![FALLBACK_ACTION; rows];
    let mut acc = vec![EpisodeAccumulator::default(); ids.len()];
    while batch.worlds().first().is_some_and(|w| !w.is_done()) {
        batch.observations_into(&mut observations);
        policy.act_rows(&observations, &mut actions).map_err(RolloutError::BatchPolicy)?;
        for (world, joint) in batch.worlds().iter().zip(actions.chunks_mut(m.max(1))) {
            oversee(world, joint);
        }
        batch.step(&actions)?;
        for (i, ((a, out), world)) in acc.iter_mut().zip(batch.outcomes()).zip(batch.worlds()).enumerate() {
            a.add(cfg, out, &out.status);
            on_slot(i, world, out);
        }
    }
    Ok(ids.iter().zip(&seeds).zip(&acc).map(|((&e, &s), a)| a.finish(e, s, m)).collect())
}

/// Runs one whole episode from `seed`, one policy per UAV, and reports its metrics.
pub fn rollout(
    world: &mut World,
    policies: &mut [Box<dyn Policy>],
    episode: u64,
    seed: u64,
) -> Result<EpisodeReport, RolloutError> {
    rollout_observed(world, policies, episode, seed, &mut |_, _| {})
}

fn rollout_observed(
    world: &mut World,
    policies: &mut [Box<dyn Policy>],
    episode: u64,
    seed: u64,
    on_slot: &mut dyn FnMut(&World, &StepOutcome),
) -> Result<EpisodeReport, RolloutError> {
    let m = world.num_uavs();
    if policies.len() != m {
        return Err(RolloutError::PolicyCount { got: policies.len(), expected: m });
    }
    let mut run = EpisodeRun::with_seed(world, episode, seed);
    for p in policies.iter_mut() {
        p.reset();
    }
    let mut observation = vec![0.0; run.world().observation_len()];
    let mut actions = vec![FALLBACK_ACTION; m];
    while !run.is_done() {
        for (uav, p) in policies.iter_mut().enumerate() {
            run.world().observe_into(uav, &mut observation);
            actions[uav] = p.act(&observation).map_err(|source| RolloutError::Policy { uav, source })?;
        }
        let (world, outcome) = run.step(&actions, None)?;
        on_slot(world, outcome);
    }
    Ok(run.finish())
}
