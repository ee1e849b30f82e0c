use super::*;
use crate::{episode_seed, HeuristicPolicy, NoisyPolicy};

/// Logged-like slots: the heuristic with noise flies episodes, each slot's joint action and the geometry
/// it ended in.
fn flown_slots(cfg: &WorldConfig, slots: usize, seed: u64) -> Vec<(Vec<Action>, SlotPositions)> {
    let mut world = World::new(cfg.clone()).unwrap();
    world.reset(episode_seed(seed, 0));
    let mut policies: Vec<NoisyPolicy> = (0..cfg.num_uavs)
        .map(|u| NoisyPolicy::new(Box::new(HeuristicPolicy::new(cfg)), 0.3, seed + u as u64))
        .collect();
    let mut out = Vec::new();
    while out.len() < slots && !world.is_done() {
        let joint: Vec<Action> =
            policies.iter_mut().enumerate().map(|(u, p)| p.act(&world.observation(u)).unwrap()).collect();
        world.step(&joint).unwrap();
        out.push((joint, world.positions()));
    }
    out
}

#[test]
fn the_optimum_never_scores_below_the_logged_beams_and_keeps_the_movement() {
    let cfg = WorldConfig::default();
    let mut scratch = World::new(cfg.clone()).unwrap();
    let search = BeamSearch::default();
    let mut gains = Vec::new();
    for (joint, end) in flown_slots(&cfg, 40, 3) {
        let optimum = optimum_at(&mut scratch, &end, &joint, &search);
        assert!(optimum.reward >= optimum.start_reward, "{optimum:?}");
        assert!(optimum.reward >= optimum.best_response_reward - GAIN_EPSILON, "the polish starts from the better");
        for (label, logged) in optimum.joint.iter().zip(&joint) {
            assert_eq!(label[..3], logged[..3], "movement is never changed");
        }
        // The reported reward is the label's own at that geometry.
        scratch.place(&end);
        assert_eq!(scratch.slot_reward(&optimum.joint).reward, optimum.reward);
        gains.push(optimum.reward - optimum.start_reward);
    }
    let better = gains.iter().filter(|&&g| g > 1e-6).count();
    assert!(better * 2 > gains.len(), "noisy beams leave gains in most slots: {gains:?}");
}

#[test]
fn a_dimension_the_reward_does_not_read_keeps_its_starting_value() {
    // One UAV with one user: only δ₁ steers a beam, and a single user gets all the power, so δ₂ and ρ
    // change nothing and must stay as logged.
    let cfg = WorldConfig { num_uavs: 1, num_users: Some(1), ..WorldConfig::default() };
    let mut scratch = World::new(cfg.clone()).unwrap();
    for (joint, end) in flown_slots(&cfg, 20, 5) {
        let optimum = optimum_at(&mut scratch, &end, &joint, &BeamSearch::default());
        assert_eq!(optimum.joint[0][4..6], joint[0][4..6], "{optimum:?}");
    }
}

#[test]
fn the_local_optimizer_sees_what_the_world_will_hold_when_nothing_walks_and_no_one_interferes() {
    // One UAV, users and targets at rest: its observation plus its own move say exactly where everything
    // ends, so its local best response is the joint optimum at the true end-of-slot geometry.
    let cfg = WorldConfig { num_uavs: 1, ground_max_speed: 0.0, ground_speed_sigma: 0.0, ..WorldConfig::default() };
    let mut world = World::new(cfg.clone()).unwrap();
    world.reset(11);
    let mut scratch = World::new(cfg.clone()).unwrap();
    let mut local = LocalBeamOptimizer::new(&cfg, BeamSearch::default()).unwrap();
    let mut heuristic = NoisyPolicy::new(Box::new(HeuristicPolicy::new(&cfg)), 0.3, 1);
    for _ in 0..30 {
        let observation = world.observation(0);
        let action = heuristic.act(&observation).unwrap();
        let refined = local.refine(&observation, &action).unwrap();
        let end = world.end_of_slot_positions(&[action]).unwrap();
        let optimum = optimum_at(&mut scratch, &end, &[action], &BeamSearch::default());
        scratch.place(&end);
        let local_reward = scratch.slot_reward(&[refined]).reward;
        // The observation holds positions in f32: the two searches may part only where that rounding
        // tips a comparison, by a sliver.
        assert!(
            (local_reward - optimum.reward).abs() <= 1e-6 * optimum.reward.abs().max(1.0),
            "{refined:?} {optimum:?}"
        );
        assert_eq!(refined[..3], action[..3]);
        world.step(&[action]).unwrap();
    }
}

#[test]
fn the_oracle_beats_its_base_at_every_slot_it_flies() {
    let cfg = WorldConfig::default();
    let mut world = World::new(cfg.clone()).unwrap();
    world.reset(episode_seed(9, 0));
    let mut scratch = World::new(cfg.clone()).unwrap();
    let mut base = HeuristicPolicy::new(&cfg);
    for _ in 0..20 {
        let joint: Vec<Action> = (0..cfg.num_uavs).map(|u| base.act(&world.observation(u)).unwrap()).collect();
        let mut oracle = joint.clone();
        oracle_beams(&world, &mut scratch, &mut oracle, &BeamSearch::default());
        let base_reward = world.clone().step(&joint).unwrap().reward;
        let oracle_reward = world.step(&oracle).unwrap().reward;
        assert!(oracle_reward >= base_reward, "{oracle_reward} < {base_reward}");
    }
}

#[test]
fn bad_input_is_an_error_or_left_to_the_world() {
    let cfg = WorldConfig::default();
    let mut local = LocalBeamOptimizer::new(&cfg, BeamSearch::default()).unwrap();
    let world = World::new(cfg.clone()).unwrap();
    let observation = world.observation(0);
    assert!(matches!(local.refine(&observation[1..], &[0.0; 6]), Err(PolicyError::ObservationSize { .. })));
    let mut broken = observation.clone();
    broken[4] = f32::NAN;
    assert!(local.refine(&broken, &[0.0; 6]).is_err());
    // A non-finite action is the world's to reject whole (the fallback): passed on unchanged.
    let nan = [f32::NAN, 0.0, 0.0, 0.0, 0.0, 0.0];
    assert!(local.refine(&observation, &nan).unwrap()[0].is_nan());
}
