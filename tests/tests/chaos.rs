//! The seeded chaos schedule at a small size: a recorded 3-UAV fleet across emulated hosts, faults of
//! every kind drawn at random moments, several at once; every episode is completed and recorded exactly
//! once, nothing recorded is lost, and no process is left. `AERIS_CHAOS_SEED=N` replays another draw.

use aeris_sitl::chaos::{max_concurrent, run, schedule, ChaosConfig};
use aeris_sitl::fleet_lock;

fn config(seed: u64) -> ChaosConfig {
    ChaosConfig {
        uavs: 3,
        episodes: 12,
        horizon: 100,
        seed,
        slots_per_s: 40.0,
        mean_gap_s: 1.2,
        timeout_ms: 200,
        out: None,
    }
}

#[test]
fn the_same_seed_draws_the_same_schedule_and_no_target_takes_two_faults_at_once() {
    let a = schedule(&config(7));
    assert_eq!(a, schedule(&config(7)));
    assert_ne!(a, schedule(&config(8)));
    for (i, p) in a.iter().enumerate() {
        for q in a[i + 1..].iter().filter(|q| q.fault.target() == p.fault.target()) {
            assert!(q.at >= p.at + p.lasting, "{p:?} and {q:?} overlap on one target");
        }
    }
}

#[test]
fn a_seeded_chaos_schedule_loses_no_episode_no_recorded_slot_and_leaves_no_process() {
    let _lock = fleet_lock();
    let seed = std::env::var("AERIS_CHAOS_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(7);
    println!("chaos seed {seed} (AERIS_CHAOS_SEED={seed} replays this draw)");
    let planned = schedule(&config(seed));
    let kinds: std::collections::BTreeSet<usize> = planned.iter().map(|p| p.fault.kind()).collect();
    assert!(kinds.len() >= 6 && max_concurrent(&planned) >= 2, "the draw mixes kinds and overlaps: {planned:?}");
    let report = run(config(seed)).expect("the chaos run");
    print!("{}", report.table());
    assert!(report.injected.iter().sum::<usize>() >= planned.len() / 2, "most planned faults were injected");
    assert!(report.fallbacks > 0, "faults that silence actors cost fallback slots");
    assert!(report.failures().is_empty(), "{:?}", report.failures());
}
