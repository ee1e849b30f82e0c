//! Beams as a known optimisation. Beams move nothing: UAVs move on an action's movement dimensions, ground
//! entities walk on the world's own random stream, and the beams (δ₁, δ₂, ρ) are formed after the slot's
//! association. So the best beams of a slot, given where everything ends up, are a pure function of the
//! world model, and one search serves three purposes (docs/world-model.md "Beams as a known optimisation"):
//!
//! - [`joint_optimum`] at a logged slot's end-of-slot geometry: each UAV's best response to the others'
//!   logged beams, then a joint polish. Offline labels, the `trainer headroom` measure, and the
//!   global-state oracle of evaluation.
//! - [`LocalBeamOptimizer`]: one UAV's best response from what its own observation holds, in a one-UAV
//!   world rebuilt from that observation. Deployable: it reads nothing another UAV knows.
//!
//! The search over one UAV's (δ₁, δ₂, ρ) ∈ [−1, 1]³ is a coarse grid followed by a compass refinement
//! (each coordinate ± a step, the step halved when no move improves). The slot reward has thresholds (a
//! target link passes or fails), so a gradient would not see a pass one grid cell away; the grid does. A
//! candidate replaces the incumbent only when it gains more than [`GAIN_EPSILON`], so the result never
//! scores below the beams it started from, and dimensions that do not matter (a second beam for a UAV
//! with one user) keep their starting values.

use crate::action::Action;
use crate::config::{Mobility, WorldConfig};
use crate::mobility::move_uav;
use crate::policy::{BatchPolicy, Policy, PolicyError};
use crate::world::{SlotPositions, StepOutcome, World};
use nalgebra::Vector3;

/// The action dimensions that form beams: δ₁, δ₂ (steering residuals) and ρ (power split).
pub const BEAM_DIMS: std::ops::Range<usize> = 3..6;

/// The least reward gain a search step must make to be taken (below it, floating-point noise).
pub const GAIN_EPSILON: f64 = 1e-9;

/// How hard the search looks. The defaults are what every label, reference controller and headroom
/// figure of this project uses.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BeamSearch {
    /// Points per dimension of the coarse grid over [−1, 1] (7: steps of 1/3 with 0 among them, 343
    /// candidates a UAV).
    pub grid: usize,
    /// The compass refinement's first step.
    pub refine_step: f32,
    /// How often the refinement halves its step (6: down to 0.125 / 64 ≈ 0.002).
    pub refine_halvings: usize,
    /// Rounds of the joint polish: each refines every UAV's beams in turn with the others' current ones.
    pub polish_rounds: usize,
}

impl Default for BeamSearch {
    fn default() -> Self {
        BeamSearch { grid: 7, refine_step: 0.125, refine_halvings: 6, polish_rounds: 2 }
    }
}

impl BeamSearch {
    fn grid_points(&self) -> Vec<f32> {
        let n = self.grid.max(2);
        (0..n).map(|i| -1.0 + 2.0 * i as f32 / (n - 1) as f32).collect()
    }
}

/// The slot reward of `joint` in a world placed at a slot's end-of-slot geometry ([`World::place`]).
struct Scorer<'w> {
    world: &'w mut World,
    out: StepOutcome,
    evaluations: usize,
}

impl Scorer<'_> {
    fn score(&mut self, joint: &[Action]) -> f64 {
        self.evaluations += 1;
        self.world.slot_reward_into(joint, &mut self.out);
        self.out.reward
    }
}

/// A UAV's best response: `joint[uav]`'s beams searched with the other UAVs' actions held, at the
/// geometry `world` is placed at. Returns the best score; `joint[uav]` holds the best beams.
fn best_response(scorer: &mut Scorer, joint: &mut [Action], uav: usize, search: &BeamSearch) -> f64 {
    let start = joint[uav];
    let mut best = scorer.score(joint);
    let mut best_beams = [start[3], start[4], start[5]];
    let points = search.grid_points();
    for &rho in &points {
        for &d2 in &points {
            for &d1 in &points {
                joint[uav][3..6].copy_from_slice(&[d1, d2, rho]);
                let value = scorer.score(joint);
                if value > best + GAIN_EPSILON {
                    best = value;
                    best_beams = [d1, d2, rho];
                }
            }
        }
    }
    joint[uav][3..6].copy_from_slice(&best_beams);
    let coordinates: Vec<(usize, usize)> = BEAM_DIMS.map(|d| (uav, d)).collect();
    best = refine(scorer, joint, &coordinates, best, search);
    keep_unneeded_changes_out(scorer, joint, &coordinates, &[start], uav, best)
}

/// Compass refinement of `coordinates` ((uav, dimension) pairs) from score `best`; returns the new best.
fn refine(
    scorer: &mut Scorer,
    joint: &mut [Action],
    coordinates: &[(usize, usize)],
    mut best: f64,
    search: &BeamSearch,
) -> f64 {
    const PASSES_PER_STEP: usize = 8;
    let mut step = search.refine_step;
    for _ in 0..=search.refine_halvings {
        for _ in 0..PASSES_PER_STEP {
            let mut moved = false;
            for &(uav, dim) in coordinates {
                let old = joint[uav][dim];
                for direction in [1.0f32, -1.0] {
                    let new = (old + direction * step).clamp(-1.0, 1.0);
                    if new == old {
                        continue;
                    }
                    joint[uav][dim] = new;
                    let value = scorer.score(joint);
                    if value > best + GAIN_EPSILON {
                        best = value;
                        moved = true;
                        break;
                    }
                    joint[uav][dim] = old;
                }
            }
            if !moved {
                break;
            }
        }
        step /= 2.0;
    }
    best
}

/// Puts each coordinate back to its value in `start` (indexed from `first_uav`) wherever that costs
/// nothing: a dimension the reward does not depend on stays as it was.
fn keep_unneeded_changes_out(
    scorer: &mut Scorer,
    joint: &mut [Action],
    coordinates: &[(usize, usize)],
    start: &[Action],
    first_uav: usize,
    mut best: f64,
) -> f64 {
    for &(uav, dim) in coordinates {
        let (current, original) = (joint[uav][dim], start[uav - first_uav][dim]);
        if current == original {
            continue;
        }
        joint[uav][dim] = original;
        let value = scorer.score(joint);
        if value >= best - GAIN_EPSILON {
            best = best.max(value);
        } else {
            joint[uav][dim] = current;
        }
    }
    best
}

/// What the search found at one slot.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamOptimum {
    /// The slot reward of the joint action searched from.
    pub start_reward: f64,
    /// Each UAV's best response to the others' starting beams, all applied at once, and its reward.
    pub best_responses: Vec<Action>,
    pub best_response_reward: f64,
    /// After the joint polish: the label. Never scores below `start_reward`.
    pub joint: Vec<Action>,
    pub reward: f64,
    /// Slot rewards computed (the search's cost).
    pub evaluations: usize,
}

/// The best beams for `start`'s movement at the geometry `world` is placed at ([`World::place`]): each
/// UAV's best response to the others' beams of `start`, then the better of those (applied together) and
/// `start` polished jointly. Movement dimensions are never changed.
pub fn joint_optimum(world: &mut World, start: &[Action], search: &BeamSearch) -> BeamOptimum {
    let mut scorer = Scorer { world, out: StepOutcome::default(), evaluations: 0 };
    let start_reward = scorer.score(start);
    let mut best_responses = start.to_vec();
    for uav in 0..start.len() {
        let mut trial = start.to_vec();
        best_response(&mut scorer, &mut trial, uav, search);
        best_responses[uav] = trial[uav];
    }
    let best_response_reward = scorer.score(&best_responses);
    let (mut joint, mut reward) = if best_response_reward > start_reward + GAIN_EPSILON {
        (best_responses.clone(), best_response_reward)
    } else {
        (start.to_vec(), start_reward)
    };
    let coordinates: Vec<(usize, usize)> = (0..start.len()).flat_map(|uav| BEAM_DIMS.map(move |d| (uav, d))).collect();
    for _ in 0..search.polish_rounds {
        for uav in 0..start.len() {
            reward = refine(&mut scorer, &mut joint, &coordinates[uav * 3..uav * 3 + 3], reward, search);
        }
    }
    reward = keep_unneeded_changes_out(&mut scorer, &mut joint, &coordinates, start, 0, reward);
    BeamOptimum { start_reward, best_responses, best_response_reward, joint, reward, evaluations: scorer.evaluations }
}

/// The label of one logged slot: [`joint_optimum`] with the world placed at `end` (where every UAV, user
/// and target was at the end of the slot).
pub fn optimum_at(world: &mut World, end: &SlotPositions, logged: &[Action], search: &BeamSearch) -> BeamOptimum {
    world.place(end);
    joint_optimum(world, logged, search)
}

/// One UAV's beams chosen from its own observation: a one-UAV world holding the users and target the
/// observation shows, the UAV where its own action's movement takes it, and the best response there.
/// What the observation does not hold is left out: other UAVs' interference, and how far users walk in
/// the slot (at most `ground_max_speed`). Deployable on a UAV: it reads nothing but that UAV's
/// observation.
pub struct LocalBeamOptimizer {
    cfg: WorldConfig,
    /// One-UAV worlds by the number of users the observation shows (0 ..= users per UAV).
    worlds: Vec<World>,
    search: BeamSearch,
}

impl LocalBeamOptimizer {
    pub fn new(cfg: &WorldConfig, search: BeamSearch) -> Result<Self, crate::ConfigError> {
        let users = cfg.users_per_uav();
        let worlds = (0..=users)
            .map(|k| {
                World::new(WorldConfig {
                    num_uavs: 1,
                    num_users: Some(k),
                    num_targets: Some(cfg.targets_per_uav()),
                    mobility: Mobility::Random,
                    road_scene: None,
                    // The UAV knows the line-of-sight channel its observation's geometry gives, not a
                    // fading draw.
                    rician_k_db: None,
                    ..cfg.clone()
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(LocalBeamOptimizer { cfg: cfg.clone(), worlds, search })
    }

    /// `action` with its beams replaced by the best response at the geometry `observation` shows after
    /// `action`'s move. A malformed observation is an error; a non-finite action is returned unchanged
    /// (the world rejects it whole).
    pub fn refine(&mut self, observation: &[f32], action: &Action) -> Result<Action, PolicyError> {
        let layout = self.cfg.observation_layout();
        if observation.len() != layout.len() {
            return Err(PolicyError::ObservationSize { got: observation.len(), expected: layout.len() });
        }
        if observation.iter().any(|v| !v.is_finite()) {
            return Err(PolicyError::Failed("the beam optimizer got a non-finite observation".into()));
        }
        if action.iter().any(|v| !v.is_finite()) {
            return Ok(*action);
        }
        let cfg = &self.cfg;
        let (lx, zspan) = (cfg.area_x, cfg.altitude_max - cfg.altitude_min);
        let before = Vector3::new(
            observation[0] as f64 * lx,
            observation[1] as f64 * cfg.area_y,
            cfg.altitude_min + observation[2] as f64 * zspan,
        );
        let mut uav = before;
        move_uav(cfg, &mut uav, action);
        // Relative coordinates are in units of Lx from the UAV's position before its move.
        let ground =
            |start: usize| [before.x + observation[start] as f64 * lx, before.y + observation[start + 1] as f64 * lx];
        let users: Vec<[f64; 2]> = (0..layout.user_slots)
            .filter(|&s| observation[layout.user(s) + 5] > 0.5)
            .map(|s| ground(layout.user(s)))
            .collect();
        if users.is_empty() {
            // No beam is formed, so no beam dimension matters.
            return Ok(*action);
        }
        // A target the observation does not show is placed far away: it fails whatever the beams, a
        // constant that changes no choice.
        let far = [cfg.area_x * 1e3, cfg.area_y * 1e3];
        let targets: Vec<[f64; 2]> = (0..layout.target_slots)
            .map(|s| if observation[layout.target(s) + 4] > 0.5 { ground(layout.target(s)) } else { far })
            .collect();
        let world = &mut self.worlds[users.len()];
        world.place(&SlotPositions { uavs: vec![uav], users, targets });
        let optimum = joint_optimum(world, std::slice::from_ref(action), &self.search);
        Ok(optimum.joint[0])
    }
}

/// A base policy's movement with its beams from [`LocalBeamOptimizer`]: the deployable reference
/// controller `local-beams:BASE`, over one UAV's [`Policy`] or, for batched evaluation, a [`BatchPolicy`]
/// of many rows (the base acts on every row in one call, then each row's beams are optimized from that
/// row's own observation).
pub struct LocalBeams<P> {
    base: P,
    optimizer: LocalBeamOptimizer,
    name: String,
}

/// [`LocalBeams`] over a batched base.
pub type LocalBeamsBatch = LocalBeams<Box<dyn BatchPolicy>>;

impl<P> LocalBeams<P> {
    fn around(base: P, base_name: &str, cfg: &WorldConfig, search: BeamSearch) -> Result<Self, crate::ConfigError> {
        Ok(LocalBeams {
            base,
            optimizer: LocalBeamOptimizer::new(cfg, search)?,
            name: format!("local-beams:{base_name}"),
        })
    }
}

impl LocalBeams<Box<dyn Policy>> {
    pub fn new(base: Box<dyn Policy>, cfg: &WorldConfig, search: BeamSearch) -> Result<Self, crate::ConfigError> {
        let name = base.name().to_string();
        Self::around(base, &name, cfg, search)
    }
}

impl LocalBeams<Box<dyn BatchPolicy>> {
    pub fn batch(
        base: Box<dyn BatchPolicy>,
        cfg: &WorldConfig,
        search: BeamSearch,
    ) -> Result<Self, crate::ConfigError> {
        let name = base.name().to_string();
        Self::around(base, &name, cfg, search)
    }
}

impl Policy for LocalBeams<Box<dyn Policy>> {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        self.base.reset();
    }

    fn act(&mut self, observation: &[f32]) -> Result<Action, PolicyError> {
        let action = self.base.act(observation)?;
        self.optimizer.refine(observation, &action)
    }
}

impl BatchPolicy for LocalBeams<Box<dyn BatchPolicy>> {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset_rows(&mut self, rows: usize) {
        self.base.reset_rows(rows);
    }

    fn act_rows(&mut self, observations: &[f32], actions: &mut [Action]) -> Result<(), PolicyError> {
        self.base.act_rows(observations, actions)?;
        let n = observations.len() / actions.len().max(1);
        for (observation, action) in observations.chunks(n.max(1)).zip(actions.iter_mut()) {
            *action = self.optimizer.refine(observation, action)?;
        }
        Ok(())
    }
}

/// The global-state oracle of evaluation: `joint`'s beams replaced by the joint optimum at the geometry
/// the slot will end in. The world's own step with `joint`'s movement is simulated on a copy (the walk of
/// users and targets does not depend on the beams), so the oracle knows every position exactly. Not
/// deployable: no UAV knows where the others' users will be.
pub fn oracle_beams(world: &World, scratch: &mut World, joint: &mut [Action], search: &BeamSearch) {
    let Some(end) = world.end_of_slot_positions(joint) else { return };
    let optimum = optimum_at(scratch, &end, joint, search);
    joint.copy_from_slice(&optimum.joint);
}

#[cfg(test)]
#[path = "beams_tests.rs"]
mod tests;
