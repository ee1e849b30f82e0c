//! Golden values of the world model: one seeded heuristic episode's per-slot metrics and one slot's full
//! global state and observation, as text snapshots (`tests/snapshots/`). Determinism tests only say a run
//! repeats itself; these say it still computes what it computed when the snapshot was accepted, so a
//! change to the model shows up as a reviewable diff. After an intended change: `INSTA_UPDATE=always cargo
//! test -p isac --test golden`, then read the diff before committing it.

use isac::{HeuristicPolicy, Policy, World, WorldConfig};
use std::fmt::Write as _;

/// Six significant digits: below any modelling change, above libm's last-bit differences.
fn num(v: f64) -> String {
    format!("{v:.6e}")
}

fn episode(cfg: &WorldConfig, seed: u64, state_slot: usize) -> (String, String) {
    let mut world = World::new(cfg.clone()).unwrap();
    let mut policies: Vec<HeuristicPolicy> = (0..cfg.num_uavs).map(|_| HeuristicPolicy::new(cfg)).collect();
    world.reset(seed);
    let mut metrics = String::from("slot reward sum_rate passes margin_sum violations collisions local_rewards\n");
    let mut state = String::new();
    while !world.is_done() {
        let slot = world.slot();
        if slot == state_slot {
            writeln!(state, "global state at slot {slot}:").unwrap();
            for chunk in world.global_state().chunks(8) {
                writeln!(state, "{}", chunk.iter().map(|v| num(*v as f64)).collect::<Vec<_>>().join(" ")).unwrap();
            }
            writeln!(state, "observation of UAV 0 at slot {slot}:").unwrap();
            for chunk in world.observation(0).chunks(8) {
                writeln!(state, "{}", chunk.iter().map(|v| num(*v as f64)).collect::<Vec<_>>().join(" ")).unwrap();
            }
        }
        let actions: Vec<_> =
            policies.iter_mut().enumerate().map(|(u, p)| p.act(&world.observation(u)).unwrap()).collect();
        let out = world.step(&actions).unwrap();
        let local: Vec<String> = out.local_rewards.iter().map(|r| num(*r)).collect();
        writeln!(
            metrics,
            "{} {} {} {} {} {} {} [{}]",
            out.slot,
            num(out.reward),
            num(out.sum_rate),
            out.sensing_passes,
            num(out.margin_sum),
            out.sensing_violations,
            out.collision_pairs,
            local.join(" ")
        )
        .unwrap();
    }
    (metrics, state)
}

#[test]
fn a_seeded_heuristic_episode_matches_its_golden_values() {
    let cfg = WorldConfig { num_uavs: 3, ..Default::default() };
    let (metrics, state) = episode(&cfg, 7, 10);
    insta::assert_snapshot!("heuristic_m3_seed7_metrics", metrics);
    insta::assert_snapshot!("heuristic_m3_seed7_slot10_state", state);
}

#[test]
fn a_seeded_rician_episode_of_four_uavs_matches_its_golden_values() {
    // A second channel model (Rician K = 6 dB) and fleet size, so each has its own golden trace.
    let cfg = WorldConfig { num_uavs: 4, rician_k_db: Some(6.0), horizon: 40, ..Default::default() };
    let (metrics, _) = episode(&cfg, 11, 0);
    insta::assert_snapshot!("heuristic_m4_rician_seed11_metrics", metrics);
}
