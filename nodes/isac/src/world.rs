//! One episode of the multi-UAV ISAC world (docs/world-model.md "World model"). The world node steps this same type
//! once per slot, and the in-process simulator and trainers step it (or a batch of it) as fast as they can.

use crate::action::{resolve_action, Action, ActionStatus, FALLBACK_ACTION};
use crate::channel::{fill_steering, gain_between, geometry, link, Link, C64};
use crate::config::WorldConfig;
use crate::mobility::{move_uav, place_uavs, GroundEntity};
use aeris_msgs::layout::{ObservationLayout, ACTION_SIZE, FAR_NEIGHBOUR, NEIGHBOURS};
use nalgebra::{DMatrix, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WorldError {
    #[error("episode is over after {horizon} slots: reset before stepping again")]
    EpisodeOver { horizon: usize },
    #[error("got {got} actions for a fleet of {expected} UAVs")]
    ActionCount { got: usize, expected: usize },
}

/// What one slot produced: the reward and its terms, and what was applied.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StepOutcome {
    /// The slot whose actions were applied (0-based).
    pub slot: usize,
    /// Team reward r_t.
    pub reward: f64,
    /// Each UAV's share of r_t; they sum to `reward`.
    pub local_rewards: Vec<f64>,
    /// U_comm = Σ_k R_k.
    pub sum_rate: f64,
    /// Target links whose beampattern gain reached the threshold.
    pub sensing_passes: usize,
    /// Σ tanh(Δ / max(Γ, ε)) over target links.
    pub margin_sum: f64,
    /// Target links below the threshold.
    pub sensing_violations: usize,
    /// N_col: UAV pairs closer than d_min.
    pub collision_pairs: usize,
    /// The actions as applied (clamped, or the fallback).
    pub applied: Vec<Action>,
    pub status: Vec<ActionStatus>,
    pub done: bool,
}

impl StepOutcome {
    /// ζ N_vio + c_col N_col for this slot.
    pub fn violation_cost(&self, cfg: &WorldConfig) -> f64 {
        cfg.reward.violation * self.sensing_violations as f64 + cfg.reward.collision * self.collision_pairs as f64
    }
}

/// Who serves whom: per UAV, its entities nearest first.
#[derive(Debug, Clone)]
struct Association {
    cap: usize,
    server: Vec<usize>,
    served: Vec<usize>,
    count: Vec<usize>,
}

impl Association {
    fn new(uavs: usize, entities: usize, cap: usize) -> Self {
        Association {
            cap,
            server: vec![usize::MAX; entities],
            served: vec![usize::MAX; uavs * cap],
            count: vec![0; uavs],
        }
    }

    fn of(&self, uav: usize) -> &[usize] {
        &self.served[uav * self.cap..uav * self.cap + self.count[uav]]
    }

    /// Quota association: all (entity, UAV) pairs by 3-D distance, ties by entity then UAV index; a pair is
    /// taken while the entity is free and the UAV below its cap. `links[uav * n + entity]`.
    fn assign(&mut self, links: &[Link], uavs: usize, scratch: &mut Vec<(f64, u32, u32)>) {
        let entities = self.server.len();
        scratch.clear();
        for uav in 0..uavs {
            for e in 0..entities {
                scratch.push((links[uav * entities + e].distance, e as u32, uav as u32));
            }
        }
        // Distances are positive, so their bit patterns sort like the numbers themselves.
        scratch.sort_unstable_by_key(|&(d, e, uav)| (d.to_bits(), e, uav));
        self.server.fill(usize::MAX);
        self.count.fill(0);
        for &(_, e, uav) in scratch.iter() {
            let (e, uav) = (e as usize, uav as usize);
            if self.server[e] == usize::MAX && self.count[uav] < self.cap {
                self.server[e] = uav;
                self.served[uav * self.cap + self.count[uav]] = e;
                self.count[uav] += 1;
            }
        }
    }
}

impl WorldConfig {
    /// Bytes a `World` of this config allocates (what grows with its sizes), and the key that drives the
    /// estimate: `num_users`, `num_targets` or `antennas` where given, `num_uavs` where they follow from it.
    /// Saturating, so that absurd sizes estimate as huge instead of wrapping.
    pub fn estimated_bytes(&self) -> (u128, &'static str) {
        use std::mem::size_of;
        let (m, k, l, nt) =
            (self.num_uavs as u128, self.num_users() as u128, self.num_targets() as u128, self.antennas as u128);
        let c64 = size_of::<C64>() as u128;
        let link = size_of::<Link>() as u128;
        // Links and channel columns per (UAV, entity) pair; beams per user; association tables; the scratch
        // of the pair sort; per-entity state; observation and global-state buffers.
        let per_user_pair = link + nt.saturating_mul(c64) + 16;
        let users = m.saturating_mul(k).saturating_mul(per_user_pair);
        let targets = m.saturating_mul(l).saturating_mul(link + 16);
        let entities = (k + l).saturating_mul(size_of::<GroundEntity>() as u128 + 24) + k.saturating_mul(nt * c64);
        let observations = m.saturating_mul(16 * (k + l) + 64);
        let total = users.saturating_add(targets).saturating_add(entities).saturating_add(observations);
        let key = if self.antennas > 1024 {
            "antennas"
        } else if users >= targets {
            if self.num_users.is_some() {
                "num_users"
            } else {
                "num_uavs"
            }
        } else if self.num_targets.is_some() {
            "num_targets"
        } else {
            "num_uavs"
        };
        (total, key)
    }
}

/// One episode's state.
#[derive(Debug, Clone)]
pub struct World {
    cfg: WorldConfig,
    /// The road graph of `mobility: road`, shared by clones.
    roads: Option<std::sync::Arc<crate::roads::RoadGraph>>,
    layout: ObservationLayout,
    rng: ChaCha8Rng,
    seed: u64,
    slot: usize,
    uavs: Vec<Vector3<f64>>,
    users: Vec<GroundEntity>,
    targets: Vec<GroundEntity>,
    user_assoc: Association,
    target_assoc: Association,
    /// `[uav * K + user]`, geometry of the current slot.
    user_links: Vec<Link>,
    /// Column `uav * K + user`: h = √β · a(u) (plus the scattered part under Rician fading).
    user_channels: DMatrix<C64>,
    /// `[uav * L + target]`.
    target_links: Vec<Link>,
    /// Column `user`: the beam its serving UAV forms toward it this slot.
    beams: DMatrix<C64>,
    steering_scratch: DMatrix<C64>,
    last_rate: Vec<f64>,
    last_margin: Vec<f64>,
    prev_action: Vec<Action>,
    prev_local_reward: Vec<f64>,
    pair_scratch: Vec<(f64, u32, u32)>,
}

impl World {
    /// A world ready for `reset`. The config is validated here.
    pub fn new(cfg: WorldConfig) -> Result<World, crate::config::ConfigError> {
        cfg.validate()?;
        let (m, k, l, nt) = (cfg.num_uavs, cfg.num_users(), cfg.num_targets(), cfg.antennas);
        let mut world = World {
            roads: cfg.load_roads()?.map(std::sync::Arc::new),
            layout: cfg.observation_layout(),
            rng: ChaCha8Rng::seed_from_u64(0),
            seed: 0,
            slot: 0,
            uavs: vec![Vector3::zeros(); m],
            users: vec![GroundEntity::default(); k],
            targets: vec![GroundEntity::default(); l],
            user_assoc: Association::new(m, k, cfg.users_per_uav()),
            target_assoc: Association::new(m, l, cfg.targets_per_uav()),
            user_links: vec![Link { distance: 0.0, cosine: 0.0, gain: 0.0 }; m * k],
            user_channels: DMatrix::zeros(nt, m * k),
            target_links: vec![Link { distance: 0.0, cosine: 0.0, gain: 0.0 }; m * l],
            beams: DMatrix::zeros(nt, k),
            steering_scratch: DMatrix::zeros(nt, 1),
            last_rate: vec![0.0; k],
            last_margin: vec![0.0; l],
            prev_action: vec![FALLBACK_ACTION; m],
            prev_local_reward: vec![0.0; m],
            pair_scratch: Vec::with_capacity(m * k.max(l)),
            cfg,
        };
        world.reset(0);
        Ok(world)
    }

    pub fn config(&self) -> &WorldConfig {
        &self.cfg
    }

    /// The road graph ground entities walk on (`mobility: road`).
    pub fn roads(&self) -> Option<&crate::roads::RoadGraph> {
        self.roads.as_deref()
    }

    pub fn layout(&self) -> ObservationLayout {
        self.layout
    }

    pub fn num_uavs(&self) -> usize {
        self.cfg.num_uavs
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The next slot to be stepped (0 right after reset).
    pub fn slot(&self) -> usize {
        self.slot
    }

    pub fn is_done(&self) -> bool {
        self.slot >= self.cfg.horizon
    }

    pub fn uav_positions(&self) -> &[Vector3<f64>] {
        &self.uavs
    }

    pub fn user_positions(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.users.iter().map(|u| [u.position.x, u.position.y])
    }

    pub fn target_positions(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.targets.iter().map(|t| [t.position.x, t.position.y])
    }

    /// Users UAV `uav` serves this slot, nearest first.
    pub fn served_users(&self, uav: usize) -> &[usize] {
        self.user_assoc.of(uav)
    }

    /// Targets UAV `uav` senses this slot, nearest first.
    pub fn sensed_targets(&self, uav: usize) -> &[usize] {
        self.target_assoc.of(uav)
    }

    /// Starts a new episode; the same seed always gives the same episode, bit for bit.
    pub fn reset(&mut self, seed: u64) {
        self.seed = seed;
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        self.slot = 0;
        place_uavs(&self.cfg, &mut self.rng, &mut self.uavs);
        for entity in self.users.iter_mut().chain(self.targets.iter_mut()) {
            *entity = GroundEntity::uniform(&self.cfg, self.roads.as_deref(), &mut self.rng);
        }
        self.last_rate.fill(0.0);
        self.last_margin.fill(0.0);
        self.prev_action.fill(FALLBACK_ACTION);
        self.prev_local_reward.fill(0.0);
        self.update_geometry();
    }

    /// Association and channels for the current positions.
    fn update_geometry(&mut self) {
        let (m, k, l) = (self.cfg.num_uavs, self.users.len(), self.targets.len());
        let fading = self.cfg.rician_k_db.map(|db| 10f64.powf(db / 10.0));
        for uav in 0..m {
            let q = self.uavs[uav];
            for (user, entity) in self.users.iter().enumerate() {
                let index = uav * k + user;
                let l = link(&self.cfg, &q, entity.position.x, entity.position.y);
                self.user_links[index] = l;
                let mut column = self.user_channels.column_mut(index);
                fill_steering(l.cosine, &mut column);
                match fading {
                    None => {
                        let amplitude = l.gain.sqrt();
                        column.iter_mut().for_each(|e| *e *= amplitude);
                    }
                    Some(kappa) => {
                        let los = (kappa / (kappa + 1.0)).sqrt();
                        let scatter = (1.0 / (2.0 * (kappa + 1.0))).sqrt();
                        for element in column.iter_mut() {
                            let re: f64 = StandardNormal.sample(&mut self.rng);
                            let im: f64 = StandardNormal.sample(&mut self.rng);
                            *element = (*element * los + C64::new(re, im) * scatter) * l.gain.sqrt();
                        }
                    }
                }
            }
            for (target, entity) in self.targets.iter().enumerate() {
                // Sensing needs no path gain: the threshold Γ0·d² carries the distance.
                let (distance, cosine) = geometry(&q, entity.position.x, entity.position.y);
                self.target_links[uav * l + target] = Link { distance, cosine, gain: f64::NAN };
            }
        }
        self.user_assoc.assign(&self.user_links, m, &mut self.pair_scratch);
        self.target_assoc.assign(&self.target_links, m, &mut self.pair_scratch);
    }

    /// Applies one joint action (one per UAV, in UAV order) and advances one slot.
    pub fn step(&mut self, actions: &[Action]) -> Result<StepOutcome, WorldError> {
        let mut out = StepOutcome::default();
        self.step_into(actions, &mut out)?;
        Ok(out)
    }

    /// `step` without allocating: `out` is overwritten.
    pub fn step_into(&mut self, actions: &[Action], out: &mut StepOutcome) -> Result<(), WorldError> {
        let m = self.cfg.num_uavs;
        if self.is_done() {
            return Err(WorldError::EpisodeOver { horizon: self.cfg.horizon });
        }
        if actions.len() != m {
            return Err(WorldError::ActionCount { got: actions.len(), expected: m });
        }
        out.slot = self.slot;
        out.applied.clear();
        out.status.clear();
        for raw in actions {
            let (action, status) = resolve_action(raw);
            out.applied.push(action);
            out.status.push(status);
        }

        for (q, a) in self.uavs.iter_mut().zip(&out.applied) {
            move_uav(&self.cfg, q, a);
        }
        for entity in self.users.iter_mut().chain(self.targets.iter_mut()) {
            entity.walk(&self.cfg, self.roads.as_deref(), &mut self.rng);
        }
        self.update_geometry();
        self.form_beams(&out.applied);
        self.evaluate(out);

        self.prev_action.copy_from_slice(&out.applied);
        self.prev_local_reward.copy_from_slice(&out.local_rewards);
        self.slot += 1;
        out.done = self.is_done();
        Ok(())
    }

    /// w = √(p/N_t) · a(clip(u + s·δ, −1, 1)) toward each served user; p₁ = P_max(1 + ρ)/2 and the rest of
    /// P_max split evenly over the other users (a UAV with one user gives it P_max).
    fn form_beams(&mut self, actions: &[Action]) {
        let (k, nt) = (self.users.len(), self.cfg.antennas as f64);
        self.beams.fill(C64::new(0.0, 0.0));
        for (uav, action) in actions.iter().enumerate() {
            let served = self.user_assoc.of(uav);
            let n = served.len();
            let rho = action[5] as f64;
            for (slot, &user) in served.iter().enumerate() {
                let power = match (n, slot) {
                    (1, _) => self.cfg.max_power,
                    (_, 0) => self.cfg.max_power * (1.0 + rho) / 2.0,
                    _ => self.cfg.max_power * (1.0 - rho) / 2.0 / (n - 1) as f64,
                };
                let residual = if slot < 2 { action[3 + slot] as f64 } else { 0.0 };
                let cosine = self.user_links[uav * k + user].cosine;
                let steered = (cosine + self.cfg.beam_residual_scale * residual).clamp(-1.0, 1.0);
                let mut beam = self.beams.column_mut(user);
                fill_steering(steered, &mut beam);
                let amplitude = (power / nt).sqrt();
                beam.iter_mut().for_each(|e| *e *= amplitude);
            }
        }
    }

    /// SINR, rates, beampattern gains, collisions and the reward of the beams just formed.
    fn evaluate(&mut self, out: &mut StepOutcome) {
        let cfg = &self.cfg;
        let (m, k, l) = (cfg.num_uavs, self.users.len(), self.targets.len());
        out.local_rewards.clear();
        out.local_rewards.resize(m, 0.0);
        out.sum_rate = 0.0;
        out.sensing_passes = 0;
        out.sensing_violations = 0;
        out.margin_sum = 0.0;

        for uav in 0..m {
            for &user in self.user_assoc.of(uav) {
                let mut signal = 0.0;
                let mut interference = 0.0;
                for other in 0..m {
                    let h = self.user_channels.column(other * k + user);
                    for &beam_user in self.user_assoc.of(other) {
                        let power = gain_between(&h, &self.beams.column(beam_user));
                        if other == uav && beam_user == user {
                            signal = power;
                        } else {
                            interference += power;
                        }
                    }
                }
                let sinr = signal / (cfg.noise_power + interference);
                let rate = cfg.bandwidth * (1.0 + sinr).log2();
                self.last_rate[user] = rate;
                out.sum_rate += rate;
                out.local_rewards[uav] += cfg.reward.rate * rate;
            }
            for &target in self.target_assoc.of(uav) {
                let tl = self.target_links[uav * l + target];
                let mut steering = self.steering_scratch.column_mut(0);
                fill_steering(tl.cosine, &mut steering);
                let beampattern_gain: f64 = self
                    .user_assoc
                    .of(uav)
                    .iter()
                    .map(|&user| gain_between(&self.steering_scratch.column(0), &self.beams.column(user)))
                    .sum();
                let threshold = cfg.sensing_threshold_coeff * tl.distance * tl.distance;
                let margin = beampattern_gain - threshold;
                let normalized = (margin / threshold.max(cfg.margin_epsilon)).tanh();
                self.last_margin[target] = normalized;
                out.margin_sum += normalized;
                let share = if margin >= 0.0 {
                    out.sensing_passes += 1;
                    cfg.reward.pass
                } else {
                    out.sensing_violations += 1;
                    -cfg.reward.violation
                };
                out.local_rewards[uav] += share + cfg.reward.margin * normalized;
            }
        }

        out.collision_pairs = 0;
        for a in 0..m {
            for b in a + 1..m {
                if (self.uavs[a] - self.uavs[b]).norm() < cfg.safety_distance {
                    out.collision_pairs += 1;
                    // Each UAV of a risky pair carries half its cost.
                    out.local_rewards[a] -= cfg.reward.collision / 2.0;
                    out.local_rewards[b] -= cfg.reward.collision / 2.0;
                }
            }
        }
        out.reward = cfg.reward.rate * out.sum_rate
            + cfg.reward.pass * out.sensing_passes as f64
            + cfg.reward.margin * out.margin_sum
            - cfg.reward.violation * out.sensing_violations as f64
            - cfg.reward.collision * out.collision_pairs as f64;
    }

    /// Length of one UAV's local observation.
    pub fn observation_len(&self) -> usize {
        self.layout.len()
    }

    /// UAV `uav`'s local observation of the current slot (layout in `aeris_msgs::layout`).
    pub fn observe_into(&self, uav: usize, out: &mut [f32]) {
        let cfg = &self.cfg;
        let layout = self.layout;
        let (k, lx) = (self.users.len(), cfg.area_x);
        let q = self.uavs[uav];
        out.fill(0.0);
        out[0] = (q.x / lx) as f32;
        out[1] = (q.y / cfg.area_y) as f32;
        out[2] = ((q.z - cfg.altitude_min) / (cfg.altitude_max - cfg.altitude_min)) as f32;
        let relative = |out: &mut [f32], x: f64, y: f64| {
            out[0] = ((x - q.x) / lx) as f32;
            out[1] = ((y - q.y) / lx) as f32;
            out[2] = (-q.z / lx) as f32;
        };
        for (slot, &user) in self.user_assoc.of(uav).iter().enumerate() {
            let o = &mut out[layout.user(slot)..layout.user(slot + 1)];
            let p = self.users[user].position;
            relative(o, p.x, p.y);
            let gain_db = 10.0 * self.user_links[uav * k + user].gain.log10();
            o[3] = ((gain_db + 60.0) / 20.0) as f32;
            o[4] = self.last_rate[user] as f32;
            o[5] = 1.0;
        }
        for (slot, &target) in self.target_assoc.of(uav).iter().enumerate() {
            let o = &mut out[layout.target(slot)..layout.target(slot + 1)];
            let p = self.targets[target].position;
            relative(o, p.x, p.y);
            o[3] = self.last_margin[target] as f32;
            o[4] = 1.0;
        }
        let mut nearest = [(f64::INFINITY, usize::MAX); NEIGHBOURS];
        for (other, p) in self.uavs.iter().enumerate() {
            if other == uav {
                continue;
            }
            let d = (p - q).norm();
            if let Some(pos) = nearest.iter().position(|&(best, _)| d < best) {
                nearest[pos..].rotate_right(1);
                nearest[pos] = (d, other);
            }
        }
        for (slot, &(d, other)) in nearest.iter().enumerate() {
            let o = &mut out[layout.neighbour(slot)..layout.neighbour(slot) + 4];
            if other == usize::MAX {
                o[3] = FAR_NEIGHBOUR;
                continue;
            }
            let rel = (self.uavs[other] - q) / 100.0;
            o[0] = rel.x as f32;
            o[1] = rel.y as f32;
            o[2] = rel.z as f32;
            o[3] = ((d / cfg.safety_distance) as f32).min(FAR_NEIGHBOUR);
        }
        let pa = layout.previous_action();
        out[pa..pa + ACTION_SIZE].copy_from_slice(&self.prev_action[uav]);
        out[layout.previous_reward()] = self.prev_local_reward[uav] as f32;
    }

    pub fn observation(&self, uav: usize) -> Vec<f32> {
        let mut out = vec![0.0; self.observation_len()];
        self.observe_into(uav, &mut out);
        out
    }

    /// Length of the global state: 3M UAV coordinates, 2K user and 2L target coordinates, the K·M and L·M
    /// one-hot association, then the M local observations.
    pub fn global_state_len(&self) -> usize {
        let (m, k, l) = (self.cfg.num_uavs, self.users.len(), self.targets.len());
        3 * m + 2 * k + 2 * l + k * m + l * m + m * self.observation_len()
    }

    /// The centralized critics' view of the current slot.
    pub fn global_state_into(&self, out: &mut Vec<f32>) {
        let cfg = &self.cfg;
        let m = cfg.num_uavs;
        out.clear();
        for q in &self.uavs {
            out.extend([
                (q.x / cfg.area_x) as f32,
                (q.y / cfg.area_y) as f32,
                ((q.z - cfg.altitude_min) / (cfg.altitude_max - cfg.altitude_min)) as f32,
            ]);
        }
        for e in self.users.iter().chain(&self.targets) {
            out.extend([(e.position.x / cfg.area_x) as f32, (e.position.y / cfg.area_y) as f32]);
        }
        for assoc in [&self.user_assoc, &self.target_assoc] {
            for &server in &assoc.server {
                out.extend((0..m).map(|uav| if uav == server { 1.0 } else { 0.0 }));
            }
        }
        let start = out.len();
        let n = self.observation_len();
        out.resize(start + m * n, 0.0);
        for uav in 0..m {
            self.observe_into(uav, &mut out[start + uav * n..start + (uav + 1) * n]);
        }
    }

    pub fn global_state(&self) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.global_state_len());
        self.global_state_into(&mut out);
        out
    }

    /// ‖w_k‖², the power of user `user`'s beam in the last slot (0 when unserved).
    pub fn beam_power(&self, user: usize) -> f64 {
        self.beams.column(user).norm_squared()
    }

    /// Σ‖w‖² over the beams UAV `uav` formed in the last slot.
    pub fn transmit_power(&self, uav: usize) -> f64 {
        self.user_assoc.of(uav).iter().map(|&user| self.beams.column(user).norm_squared()).sum()
    }

    /// Puts every UAV, user and target where `positions` says (nothing else changes) and recomputes the
    /// association and channels there: the start of a what-if evaluation of a logged slot.
    pub fn place(&mut self, positions: &SlotPositions) {
        self.uavs.copy_from_slice(&positions.uavs);
        for (e, p) in self.users.iter_mut().zip(&positions.users) {
            *e = GroundEntity::at(p[0], p[1]);
        }
        for (e, p) in self.targets.iter_mut().zip(&positions.targets) {
            *e = GroundEntity::at(p[0], p[1]);
        }
        self.update_geometry();
    }

    /// The beams and reward that `actions` (already in the box) would give at the current positions,
    /// without moving anything. The slot reward of a step depends on the action's beam dimensions only
    /// through this, so it prices a beam change exactly (the critic probe's ground truth).
    pub fn slot_reward(&mut self, actions: &[Action]) -> StepOutcome {
        let mut out = StepOutcome::default();
        self.slot_reward_into(actions, &mut out);
        out
    }

    /// `slot_reward` without allocating once `out` has held a slot of this fleet: the beam search's
    /// inner loop.
    pub fn slot_reward_into(&mut self, actions: &[Action], out: &mut StepOutcome) {
        out.applied.clear();
        out.applied.extend_from_slice(actions);
        self.form_beams(actions);
        self.evaluate(out);
    }

    /// Where every UAV, user and target is now.
    pub fn positions(&self) -> SlotPositions {
        SlotPositions {
            uavs: self.uavs.clone(),
            users: self.user_positions().collect(),
            targets: self.target_positions().collect(),
        }
    }

    /// Where everything will be at the end of the next slot if `joint` is applied: the step simulated
    /// on a copy (movement follows the actions, the ground walk the world's own stream, which the beams
    /// do not touch). `None` once the episode is over or for a joint action of the wrong size.
    pub fn end_of_slot_positions(&self, joint: &[Action]) -> Option<SlotPositions> {
        let mut copy = self.clone();
        copy.step(joint).ok()?;
        Some(copy.positions())
    }

    /// The positions a global state (`global_state_into`'s layout) holds, in metres. `None` if `state`
    /// is too short for this world's fleet.
    pub fn positions_in_state(&self, state: &[f32]) -> Option<SlotPositions> {
        let cfg = &self.cfg;
        let (m, k, l) = (cfg.num_uavs, self.users.len(), self.targets.len());
        if state.len() < 3 * m + 2 * (k + l) {
            return None;
        }
        let z_span = cfg.altitude_max - cfg.altitude_min;
        let uavs = (0..m)
            .map(|u| {
                let v = &state[3 * u..3 * u + 3];
                Vector3::new(
                    v[0] as f64 * cfg.area_x,
                    v[1] as f64 * cfg.area_y,
                    cfg.altitude_min + v[2] as f64 * z_span,
                )
            })
            .collect();
        let ground =
            |i: usize| [state[3 * m + 2 * i] as f64 * cfg.area_x, state[3 * m + 2 * i + 1] as f64 * cfg.area_y];
        Some(SlotPositions { uavs, users: (0..k).map(ground).collect(), targets: (k..k + l).map(ground).collect() })
    }
}

/// Where every UAV, user and target is (metres; ground entities at z = 0).
#[derive(Debug, Clone, PartialEq)]
pub struct SlotPositions {
    pub uavs: Vec<Vector3<f64>>,
    pub users: Vec<[f64; 2]>,
    pub targets: Vec<[f64; 2]>,
}

#[cfg(test)]
#[path = "world_tests.rs"]
mod tests;
