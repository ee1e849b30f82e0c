//! The AERIS messages of a slot, built from the world model: the world node publishes exactly these, and
//! in-process runs (the SITL tests' bag writer) can log the same messages without DDS. They live with the
//! node, not in the world model, which knows nothing of ROS messages.

use aeris_msgs::{
    ColorRGBA, EpisodeCommit, Header, Marker, MarkerArray, Point, Pose, Quaternion, Time, UavObservation, Vector3,
    WorldState,
};
use isac::roads::RoadGraph;
use isac::{ActionStatus, StepOutcome, World, WorldConfig};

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

/// The `/world/state` of a slot just stepped: `global_state` is the state the actions were taken in, and
/// `attempt` the world start that flies it (its `WorldState.attempt`). `world` is the world after the step:
/// at the episode's last slot its state is the one the episode ends in, which no later slot carries, so
/// that slot's message holds it as `next_global_state`.
pub fn state_message(
    world: &World,
    (episode, attempt): (u64, u64),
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
        attempt,
        next_global_state: if outcome.done { world.global_state() } else { Vec::new() },
    }
}

/// The `/world/commit` of a finished episode flown by `attempt`: sent once the recorders hold it.
pub fn commit_message(cfg: &WorldConfig, report: &isac::EpisodeReport, attempt: u64) -> EpisodeCommit {
    EpisodeCommit {
        header: stamp(cfg, report.episode + 1, 0),
        episode: report.episode.min(u32::MAX as u64) as u32,
        attempt,
        slots: report.slots as u32,
        episode_return: report.episode_return,
    }
}

/// Markers per slot for a fleet of M UAVs, K users and L targets: M UAVs, K users, L targets, one association
/// line list, K beam arrows and M safety spheres.
pub fn markers_per_slot(m: usize, k: usize, l: usize) -> usize {
    m + k + l + 1 + k + m
}

/// The scene of the current slot as `visualization_msgs/MarkerArray` in the `world` frame (RViz2, Foxglove):
/// UAVs (spheres), users (cylinders), targets (cubes), association lines, one arrow per served user from its
/// UAV toward it (width ∝ beam power share), and each UAV's d_min/2 safety sphere, red while it is in a
/// collision-risk pair. Ids are stable per namespace, so each slot's array replaces the previous one.
pub fn scene_markers(world: &World, episode: u64) -> MarkerArray {
    let cfg = world.config();
    let header = stamp(cfg, episode, world.slot());
    let color = |r: f32, g: f32, b: f32, a: f32| ColorRGBA { r, g, b, a };
    let identity = Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 };
    let marker = |ns: &str, id: usize, ty: i32, at: Point, scale: (f64, f64, f64), c: ColorRGBA| Marker {
        header: header.clone(),
        ns: ns.to_string(),
        id: id as i32,
        r#type: ty,
        action: Marker::ADD,
        pose: Pose { position: at, orientation: identity.clone() },
        scale: Vector3 { x: scale.0, y: scale.1, z: scale.2 },
        color: c,
        ..Default::default()
    };
    let uavs = world.uav_positions();
    let users: Vec<[f64; 2]> = world.user_positions().collect();
    let targets: Vec<[f64; 2]> = world.target_positions().collect();
    let p = |x: f64, y: f64, z: f64| Point { x, y, z };
    let mut out = Vec::with_capacity(markers_per_slot(uavs.len(), users.len(), targets.len()));
    for (i, q) in uavs.iter().enumerate() {
        out.push(marker("uavs", i, Marker::SPHERE, p(q.x, q.y, q.z), (8.0, 8.0, 4.0), color(0.1, 0.3, 0.9, 1.0)));
    }
    for (i, u) in users.iter().enumerate() {
        out.push(marker("users", i, Marker::CYLINDER, p(u[0], u[1], 1.0), (4.0, 4.0, 2.0), color(0.1, 0.7, 0.2, 1.0)));
    }
    for (i, t) in targets.iter().enumerate() {
        out.push(marker("targets", i, Marker::CUBE, p(t[0], t[1], 1.0), (5.0, 5.0, 2.0), color(0.9, 0.5, 0.0, 1.0)));
    }
    let mut links =
        marker("association", 0, Marker::LINE_LIST, p(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), color(0.6, 0.6, 0.6, 0.8));
    for (uav, q) in uavs.iter().enumerate() {
        for &u in world.served_users(uav) {
            links.points.extend([p(q.x, q.y, q.z), p(users[u][0], users[u][1], 1.0)]);
        }
        for &t in world.sensed_targets(uav) {
            links.points.extend([p(q.x, q.y, q.z), p(targets[t][0], targets[t][1], 1.0)]);
        }
    }
    out.push(links);
    let p_max = cfg.max_power.max(1e-12);
    for (u, user) in users.iter().enumerate() {
        let server = (0..uavs.len()).find(|&m| world.served_users(m).contains(&u));
        let mut arrow = marker("beams", u, Marker::ARROW, p(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), color(0.9, 0.9, 0.1, 0.9));
        if let Some(m) = server {
            let q = uavs[m];
            // A quarter of the way toward the user, as thick as its share of the power budget.
            let end = p(q.x + 0.25 * (user[0] - q.x), q.y + 0.25 * (user[1] - q.y), q.z + 0.25 * (1.0 - q.z));
            let share = (world.beam_power(u) / p_max).clamp(0.0, 1.0);
            arrow.points = vec![p(q.x, q.y, q.z), end];
            arrow.scale = Vector3 { x: 0.5 + 2.0 * share, y: 1.0 + 3.0 * share, z: 2.0 };
        } else {
            arrow.action = Marker::DELETE;
        }
        out.push(arrow);
    }
    let d_min = cfg.safety_distance;
    for (i, q) in uavs.iter().enumerate() {
        let at_risk = uavs.iter().enumerate().any(|(j, o)| j != i && (o - q).norm() < d_min);
        let c = if at_risk { color(0.95, 0.1, 0.1, 0.35) } else { color(0.2, 0.8, 0.3, 0.15) };
        out.push(marker("safety", i, Marker::SPHERE, p(q.x, q.y, q.z), (d_min, d_min, d_min), c));
    }
    MarkerArray { markers: out }
}

/// Height of the drawn streets: just above the ground, under users and targets (drawn at 1 m).
const ROAD_DRAW_HEIGHT: f64 = 0.2;

/// A road scene's street graph as `visualization_msgs/MarkerArray` in the scene's `world` frame: one
/// `LINE_LIST` with a segment per pair of consecutive polyline points of every edge, 3 m wide, so RViz2 and
/// Foxglove draw the streets the users and targets walk on under the UAVs. Stamped at the first slot.
pub fn road_markers(cfg: &WorldConfig, roads: &RoadGraph) -> MarkerArray {
    let at = |q: &[f64; 2]| Point { x: q[0], y: q[1], z: ROAD_DRAW_HEIGHT };
    let points = roads.edges().iter().flat_map(|e| e.points.windows(2).flat_map(|w| [at(&w[0]), at(&w[1])])).collect();
    let streets = Marker {
        header: stamp(cfg, 0, 0),
        ns: "roads".to_string(),
        id: 0,
        r#type: Marker::LINE_LIST,
        action: Marker::ADD,
        pose: Pose {
            position: Point { x: 0.0, y: 0.0, z: 0.0 },
            orientation: Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
        },
        scale: Vector3 { x: 3.0, y: 0.0, z: 0.0 },
        color: ColorRGBA { r: 0.45, g: 0.45, b: 0.5, a: 0.9 },
        points,
        ..Default::default()
    };
    MarkerArray { markers: vec![streets] }
}
