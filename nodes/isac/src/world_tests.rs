//! The world model against values worked out by hand, with closed forms written independently of the code.

use super::*;
use std::f64::consts::PI;

/// |a(u)ᴴ a(v)|² for an N-element half-wavelength ULA: the Dirichlet kernel (sin(Nx/2) / sin(x/2))², x = π(v − u).
fn array_factor(n: usize, u: f64, v: f64) -> f64 {
    let x = PI * (v - u);
    if x.abs() < 1e-12 {
        return (n * n) as f64;
    }
    ((n as f64 * x / 2.0).sin() / (x / 2.0).sin()).powi(2)
}

/// β by hand: 10 dB reference, Al-Hourani urban, for a UAV at height h over a horizontal offset r.
fn path_gain(h: f64, r: f64) -> f64 {
    let d2 = h * h + r * r;
    let theta = (h / d2.sqrt()).asin() * 180.0 / PI;
    let p = 1.0 / (1.0 + 9.61 * (-0.16 * (theta - 9.61)).exp());
    let eta = p * 1.0 + (1.0 - p) * 20.0;
    10f64.powf((10.0 - eta) / 10.0) / d2
}

fn two_uav_world() -> World {
    let cfg = WorldConfig { num_uavs: 2, num_users: Some(2), num_targets: Some(2), ..Default::default() };
    let mut w = World::new(cfg).unwrap();
    set_positions(
        &mut w,
        &[Vector3::new(100.0, 100.0, 100.0), Vector3::new(300.0, 100.0, 100.0)],
        &[[100.0, 100.0], [300.0, 100.0]],
        &[[150.0, 100.0], [300.0, 300.0]],
    );
    w
}

#[test]
fn sinr_with_two_uavs_and_interference() {
    let mut w = two_uav_world();
    assert_eq!(w.served_users(0), &[0]);
    assert_eq!(w.served_users(1), &[1]);
    let out = w.slot_reward(&[[0.0; 6], [0.0; 6]]);

    // Both beams point straight down (u = 0) with the whole P_max = 0.1 over N_t = 4 elements.
    let signal = path_gain(100.0, 0.0) * 0.1 / 4.0 * array_factor(4, 0.0, 0.0);
    // UAV 1's beam leaks to user 0, seen from UAV 1 at u = (100 − 300) / √(200² + 100²).
    let u_cross = -200.0 / (200f64.powi(2) + 100f64.powi(2)).sqrt();
    let interference = path_gain(100.0, 200.0) * 0.1 / 4.0 * array_factor(4, u_cross, 0.0);
    let sinr = signal / (1e-4 + interference);
    let rate = (1.0 + sinr).log2();
    // The geometry is symmetric, so both users get the same rate.
    assert!((out.sum_rate - 2.0 * rate).abs() < 1e-9, "{} vs {}", out.sum_rate, 2.0 * rate);
    assert!(interference > 0.0 && interference < signal);
}

#[test]
fn beampattern_gain_against_distance_dependent_threshold() {
    let mut w = two_uav_world();
    assert_eq!(w.sensed_targets(0), &[0]);
    assert_eq!(w.sensed_targets(1), &[1]);
    let out = w.slot_reward(&[[0.0; 6], [0.0; 6]]);

    // Target 0 from UAV 0: offset (50, 0, −100), u = 50 / √12500; the beam points at u = 0.
    let d0 = (50f64.powi(2) + 100f64.powi(2)).sqrt();
    let g0 = 0.1 / 4.0 * array_factor(4, 50.0 / d0, 0.0);
    let threshold0 = 2e-6 * d0 * d0;
    let margin0 = g0 - threshold0;
    // Target 1 from UAV 1: straight along y, u = 0, so the full array gain P_max · N_t.
    let d1 = (200f64.powi(2) + 100f64.powi(2)).sqrt();
    let g1 = 0.1 * 4.0;
    let threshold1 = 2e-6 * d1 * d1;
    let margin1 = g1 - threshold1;
    let passes = [margin0, margin1].iter().filter(|m| **m >= 0.0).count();
    assert_eq!(out.sensing_passes, passes);
    assert_eq!(out.sensing_violations, 2 - passes);
    let normalized = (margin0 / threshold0).tanh() + (margin1 / threshold1).tanh();
    assert!((out.margin_sum - normalized).abs() < 1e-12, "{} vs {normalized}", out.margin_sum);
    // Worked by hand: g0 = 0.025 · (sin(2x) / sin(x/2))² with x = π · 0.4472 = 1.405, so
    // 0.025 · (0.326 / 0.646)² ≈ 0.00637, below Γ = 2e-6 · 12500 = 0.025: a violation. Target 1 passes.
    assert!((g0 - 0.00637).abs() < 1e-4, "g0 = {g0}");
    assert!(margin0 < 0.0 && margin1 > 0.0);
    assert_eq!((out.sensing_passes, out.sensing_violations), (1, 1));
}

#[test]
fn beam_residual_and_power_split_follow_the_action() {
    let cfg = WorldConfig { num_uavs: 1, num_users: Some(2), num_targets: Some(1), ..Default::default() };
    let mut w = World::new(cfg).unwrap();
    set_positions(&mut w, &[Vector3::new(250.0, 250.0, 100.0)], &[[250.0, 250.0], [350.0, 250.0]], &[[250.0, 260.0]]);
    assert_eq!(w.served_users(0), &[0, 1]);
    let rho = 0.5f32;
    let out = w.slot_reward(&[[0.0, 0.0, 0.0, 0.4, 0.0, rho]]);
    // User 0 below (u = 0), steered to u = 0.2 by δ₁ = 0.4, power 0.1 · 1.5 / 2; user 1 at u = 100/√20000.
    let steered = 0.5 * 0.4f32 as f64;
    let (p1, p2) = (0.1 * 0.75, 0.1 * 0.25);
    let u1 = 100.0 / 20000f64.sqrt();
    let g = |u: f64, h: f64, r: f64| path_gain(h, r) * array_factor(4, u, 0.0);
    let s0 = p1 / 4.0 * g(steered, 100.0, 0.0);
    let i0 = p2 / 4.0 * path_gain(100.0, 0.0) * array_factor(4, u1, 0.0);
    let s1 = p2 / 4.0 * path_gain(100.0, 100.0) * array_factor(4, u1, u1);
    let i1 = p1 / 4.0 * path_gain(100.0, 100.0) * array_factor(4, u1, steered);
    let want = (1.0 + s0 / (1e-4 + i0)).log2() + (1.0 + s1 / (1e-4 + i1)).log2();
    assert!((out.sum_rate - want).abs() < 1e-9, "{} vs {want}", out.sum_rate);
    assert!((w.transmit_power(0) - 0.1).abs() < 1e-15);
}

#[test]
fn association_breaks_distance_ties_by_index() {
    let cfg = WorldConfig { num_uavs: 2, num_users: Some(4), num_targets: Some(2), ..Default::default() };
    let mut w = World::new(cfg).unwrap();
    // Users 0, 1 and 2 are all √12500 m from UAV 0, which takes two: the lower indices.
    set_positions(
        &mut w,
        &[Vector3::new(100.0, 100.0, 100.0), Vector3::new(400.0, 100.0, 100.0)],
        &[[100.0, 150.0], [100.0, 50.0], [150.0, 100.0], [400.0, 100.0]],
        &[[400.0, 100.0], [100.0, 100.0]],
    );
    assert_eq!(w.served_users(0), &[0, 1]);
    // UAV 1 holds user 3 (directly below, nearest) and then user 2.
    assert_eq!(w.served_users(1), &[3, 2]);
    assert_eq!(w.sensed_targets(0), &[1]);
    assert_eq!(w.sensed_targets(1), &[0]);
}

#[test]
fn collision_risk_counts_close_pairs_and_splits_their_cost() {
    let cfg = WorldConfig { num_uavs: 3, ..Default::default() };
    let mut w = World::new(cfg).unwrap();
    set_positions(
        &mut w,
        &[Vector3::new(100.0, 100.0, 100.0), Vector3::new(120.0, 100.0, 100.0), Vector3::new(400.0, 400.0, 100.0)],
        &[[100.0, 100.0], [110.0, 100.0], [120.0, 100.0], [130.0, 100.0], [400.0, 400.0], [410.0, 400.0]],
        &[[100.0, 110.0], [120.0, 110.0], [400.0, 410.0]],
    );
    let out = w.slot_reward(&[[0.0; 6]; 3]);
    assert_eq!(out.collision_pairs, 1);
    let total: f64 = out.local_rewards.iter().sum();
    assert!((total - out.reward).abs() < 1e-12);
}

#[test]
fn reward_shares_sum_to_the_team_reward_over_an_episode() {
    let mut w = World::new(WorldConfig { num_uavs: 4, horizon: 60, ..Default::default() }).unwrap();
    w.reset(11);
    let mut slot = 0;
    while !w.is_done() {
        let t = slot as f32 * 0.1;
        let actions: Vec<Action> =
            (0..4).map(|m| [t.sin(), (t + m as f32).cos(), 0.3, -0.5, 0.7, (t * 2.0).sin()]).collect();
        let out = w.step(&actions).unwrap();
        let total: f64 = out.local_rewards.iter().sum();
        assert!((total - out.reward).abs() < 1e-9 * out.reward.abs().max(1.0), "slot {slot}");
        slot += 1;
    }
    assert_eq!(slot, 60);
    assert_eq!(w.step(&[[0.0; 6]; 4]), Err(WorldError::EpisodeOver { horizon: 60 }));
}

#[test]
fn observation_carries_the_layout() {
    let mut w = two_uav_world();
    let o = w.observation(0);
    let layout = w.layout();
    assert_eq!(o.len(), layout.len());
    // Own position: x / Lx, y / Ly, (z − 100) / 50.
    assert_eq!(&o[0..3], &[0.2, 0.2, 0.0]);
    // Its one user right below: relative (0, 0, −100/500), present.
    let u = layout.user(0);
    assert_eq!(&o[u..u + 3], &[0.0, 0.0, -0.2]);
    assert_eq!(o[u + 5], 1.0);
    // The only other UAV, 200 m east: (2, 0, 0) and distance 200 / 30 capped at 10 → 6.67.
    let n = layout.neighbour(0);
    assert_eq!(&o[n..n + 3], &[2.0, 0.0, 0.0]);
    assert!((o[n + 3] - 200.0 / 30.0).abs() < 1e-6);
    // No second neighbour: far away.
    assert_eq!(o[layout.neighbour(1) + 3], aeris_msgs::layout::FAR_NEIGHBOUR);
    let out = w.step(&[[0.5, 0.0, 0.0, 0.0, 0.0, 0.0], [0.0; 6]]).unwrap();
    let o = w.observation(0);
    let pa = layout.previous_action();
    assert_eq!(&o[pa..pa + 6], &[0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(o[layout.previous_reward()], out.local_rewards[0] as f32);
    assert_eq!(w.global_state().len(), w.global_state_len());
}

fn set_positions(w: &mut World, uavs: &[Vector3<f64>], users: &[[f64; 2]], targets: &[[f64; 2]]) {
    w.place(&SlotPositions { uavs: uavs.to_vec(), users: users.to_vec(), targets: targets.to_vec() });
}

#[test]
fn a_logged_slot_is_priced_again_from_its_next_state() {
    // The critic probe's ground truth: the positions a step leaves in the global state, with the action
    // it applied, give back that step's reward and terms (to the f32 rounding of logged positions).
    let cfg = WorldConfig::default();
    let mut w = World::new(cfg.clone()).unwrap();
    let mut scratch = World::new(cfg.clone()).unwrap();
    w.reset(crate::episode_seed(3, 0));
    let mut policy = crate::HeuristicPolicy::new(&cfg);
    let mut worst = 0.0f64;
    for slot in 0..60 {
        let mut actions: Vec<Action> =
            (0..cfg.num_uavs).map(|u| crate::Policy::act(&mut policy, &w.observation(u)).unwrap()).collect();
        // Beams off the users too, so the check is not only about steering straight at them.
        actions[slot % cfg.num_uavs][3] = 0.6;
        let out = w.step(&actions).unwrap();
        let positions = scratch.positions_in_state(&w.global_state()).unwrap();
        for (a, b) in positions.uavs.iter().zip(w.uav_positions()) {
            assert!((a - b).norm() < 1e-3, "slot {slot}: UAV at {a:?}, logged {b:?}");
        }
        scratch.place(&positions);
        let again = scratch.slot_reward(&out.applied);
        assert_eq!(
            (again.sensing_passes, again.collision_pairs),
            (out.sensing_passes, out.collision_pairs),
            "slot {slot}"
        );
        worst = worst.max((again.reward - out.reward).abs() / out.reward.abs().max(1.0));
    }
    assert!(worst < 1e-4, "relative reward error {worst}");
    assert!(scratch.positions_in_state(&[0.0; 5]).is_none());
}
