//! How things move: ground users and targets on a bounded random walk, UAVs by their actions.

use crate::action::Action;
use crate::config::WorldConfig;
use crate::roads::{RoadGraph, RoadPosition};
use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};

/// A ground user or target: position on the plane (z = 0) and velocity per slot; on a road world, also
/// its place on the road graph.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GroundEntity {
    pub position: Vector2<f64>,
    pub velocity: Vector2<f64>,
    pub road: Option<RoadPosition>,
}

impl GroundEntity {
    pub fn at(x: f64, y: f64) -> Self {
        GroundEntity { position: Vector2::new(x, y), velocity: Vector2::zeros(), road: None }
    }

    /// At rest, uniform over the area, or over the roads' length when there are roads.
    pub fn uniform<R: Rng>(cfg: &WorldConfig, roads: Option<&RoadGraph>, rng: &mut R) -> Self {
        match roads {
            None => Self::at(rng.random_range(0.0..=cfg.area_x), rng.random_range(0.0..=cfg.area_y)),
            Some(graph) => {
                let road = RoadPosition::uniform(graph, rng);
                let [x, y] = road.point(graph);
                GroundEntity { road: Some(road), ..Self::at(x, y) }
            }
        }
    }

    /// One slot of ground motion. Off road, the bounded Brownian walk: v ← clip_norm(v + N(0, σ_v² I), v_max),
    /// p ← p + v, mirrored at the walls with that velocity component negated. On a road, `RoadPosition::walk`.
    pub fn walk<R: Rng>(&mut self, cfg: &WorldConfig, roads: Option<&RoadGraph>, rng: &mut R) {
        match (roads, self.road.as_mut()) {
            (Some(graph), Some(road)) => {
                road.walk(graph, cfg.ground_max_speed, cfg.ground_speed_sigma, rng);
                let [x, y] = road.point(graph);
                let next = Vector2::new(x, y);
                self.velocity = next - self.position;
                self.position = next;
            }
            _ => {
                let nx: f64 = StandardNormal.sample(rng);
                let ny: f64 = StandardNormal.sample(rng);
                let mut v = self.velocity + Vector2::new(nx, ny) * cfg.ground_speed_sigma;
                let speed = v.norm();
                if speed > cfg.ground_max_speed {
                    v *= cfg.ground_max_speed / speed;
                }
                let mut p = self.position + v;
                for (axis, limit) in [(0, cfg.area_x), (1, cfg.area_y)] {
                    if p[axis] < 0.0 {
                        p[axis] = -p[axis];
                        v[axis] = -v[axis];
                    } else if p[axis] > limit {
                        p[axis] = 2.0 * limit - p[axis];
                        v[axis] = -v[axis];
                    }
                }
                self.position = p;
                self.velocity = v;
            }
        }
    }
}

/// Moves a UAV by V_max · a[0..3] (rescaled to norm V_max if longer) and clamps it to the flight volume.
pub fn move_uav(cfg: &WorldConfig, q: &mut Vector3<f64>, action: &Action) {
    let mut d = Vector3::new(action[0] as f64, action[1] as f64, action[2] as f64) * cfg.uav_max_displacement;
    let length = d.norm();
    if length > cfg.uav_max_displacement {
        d *= cfg.uav_max_displacement / length;
    }
    *q += d;
    q.x = q.x.clamp(0.0, cfg.area_x);
    q.y = q.y.clamp(0.0, cfg.area_y);
    q.z = q.z.clamp(cfg.altitude_min, cfg.altitude_max);
}

/// Initial UAV positions: uniform over the area and altitude band, rejection-sampled to start 2·d_min
/// apart. Large fleets in a small area cannot always be packed that far apart, so after many failed draws
/// the spacing asked for is halved (then dropped): the episode still starts, deterministically.
pub fn place_uavs<R: Rng>(cfg: &WorldConfig, rng: &mut R, uavs: &mut [Vector3<f64>]) {
    const TRIES_PER_SPACING: usize = 2_000;
    let mut spacing = 2.0 * cfg.safety_distance;
    let mut placed = 0;
    let mut failures = 0;
    while placed < uavs.len() {
        let candidate = Vector3::new(
            rng.random_range(0.0..=cfg.area_x),
            rng.random_range(0.0..=cfg.area_y),
            rng.random_range(cfg.altitude_min..=cfg.altitude_max),
        );
        if uavs[..placed].iter().all(|q| (q - candidate).norm() >= spacing) {
            uavs[placed] = candidate;
            placed += 1;
            failures = 0;
        } else {
            failures += 1;
            if failures == TRIES_PER_SPACING {
                spacing = if spacing > cfg.safety_distance / 2.0 { spacing / 2.0 } else { 0.0 };
                failures = 0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn reflection_at_walls_mirrors_position_and_velocity() {
        let cfg = WorldConfig { ground_speed_sigma: 0.0, ..Default::default() };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let mut e = GroundEntity { position: Vector2::new(0.2, 499.9), velocity: Vector2::new(-0.5, 0.0), road: None };
        e.walk(&cfg, None, &mut rng);
        assert!((e.position.x - 0.3).abs() < 1e-12, "{:?}", e.position);
        assert!((e.velocity.x - 0.5).abs() < 1e-12);
        let mut e = GroundEntity { position: Vector2::new(250.0, 499.9), velocity: Vector2::new(0.0, 0.4), road: None };
        e.walk(&cfg, None, &mut rng);
        assert!((e.position.y - 499.7).abs() < 1e-9, "{:?}", e.position);
        assert!((e.velocity.y + 0.4).abs() < 1e-12);
    }

    #[test]
    fn uav_displacement_is_rescaled_and_clamped() {
        let cfg = WorldConfig::default();
        let mut q = Vector3::new(100.0, 100.0, 120.0);
        move_uav(&cfg, &mut q, &[1.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
        let step = 5.0 / 2f64.sqrt();
        assert!((q - Vector3::new(100.0 + step, 100.0 + step, 120.0)).norm() < 1e-12);
        let mut q = Vector3::new(1.0, 499.0, 149.0);
        move_uav(&cfg, &mut q, &[-1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(q.x, 0.0);
        move_uav(&cfg, &mut q, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(q.z, 150.0);
    }

    #[test]
    fn placement_keeps_spacing_and_packs_large_fleets() {
        let cfg = WorldConfig::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut uavs = vec![Vector3::zeros(); 6];
        place_uavs(&cfg, &mut rng, &mut uavs);
        for a in 0..6 {
            for b in a + 1..6 {
                assert!((uavs[a] - uavs[b]).norm() >= 60.0);
            }
        }
        let mut many = vec![Vector3::zeros(); 128];
        place_uavs(&cfg, &mut rng, &mut many);
        assert!(many.iter().all(|q| q.z >= 100.0 && q.z <= 150.0));
    }
}
