//! The AERIS messages of a slot, built from the world model: the world node publishes exactly these, and
//! in-process runs can log the same messages without DDS.

use crate::action::ActionStatus;
use crate::config::WorldConfig;
use crate::world::{StepOutcome, World};
use aeris_msgs::{Header, Point, Time, UavObservation, WorldState};

/// Simulation time of slot `slot` of episode `episode`: episodes follow each other on one time line.
pub fn stamp(cfg: &WorldConfig, episode: u64, slot: usize) -> Header {
    let slots = episode as f64 * cfg.horizon as f64 + slot as f64;
    Header::at(Time::from_seconds(slots * cfg.slot_seconds))
}

/// UAV `uav`'s observation of the current slot.
pub fn observation_message(world: &World, uav: usize, episode: u64) -> UavObservation {
    let q = world.uav_positions()[uav];
    UavObservation {
        header: stamp(world.config(), episode, world.slot()),
        episode: episode as u32,
        slot: world.slot() as u32,
        uav_id: uav as u32,
        position: Point { x: q.x, y: q.y, z: q.z },
        user_ids: world.served_users(uav).iter().map(|&u| u as u32).collect(),
        target_ids: world.sensed_targets(uav).iter().map(|&t| t as u32).collect(),
        features: world.observation(uav),
        layout_version: UavObservation::LAYOUT_VERSION,
    }
}

/// The `/world/state` of a slot just stepped: `global_state` is the state the actions were taken in.
pub fn state_message(
    world: &World,
    episode: u64,
    global_state: Vec<f32>,
    outcome: &StepOutcome,
    status: &[ActionStatus],
) -> WorldState {
    WorldState {
        header: stamp(world.config(), episode, outcome.slot),
        episode: episode as u32,
        slot: outcome.slot as u32,
        num_uavs: world.num_uavs() as u32,
        global_state,
        observation_len: world.observation_len() as u32,
        joint_action: outcome.applied.iter().flatten().copied().collect(),
        action_status: status.iter().map(|s| s.code()).collect(),
        reward: outcome.reward,
        local_rewards: outcome.local_rewards.clone(),
        sum_rate: outcome.sum_rate,
        sensing_passes: outcome.sensing_passes as u32,
        sensing_margin_sum: outcome.margin_sum,
        sensing_violations: outcome.sensing_violations as u32,
        collision_risk_pairs: outcome.collision_pairs as u32,
        done: outcome.done,
    }
}
