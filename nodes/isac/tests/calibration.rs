//! The world model's calibration (docs/world-model.md "World model"): the heuristic controller at M = 3 over 20
//! seeded episodes lands near the paper's ranges. The figures are printed
//! (`cargo test -p isac --test calibration -- --nocapture`).

use isac::{episode_seed, format_table, rollout, HeuristicPolicy, Policy, World, WorldConfig};

#[test]
fn heuristic_at_three_uavs_lands_in_the_calibration_band() {
    let cfg = WorldConfig::default();
    let mut world = World::new(cfg.clone()).unwrap();
    let mut policies: Vec<Box<dyn Policy>> =
        (0..3).map(|_| Box::new(HeuristicPolicy::new(&cfg)) as Box<dyn Policy>).collect();
    let reports: Vec<_> =
        (0..20).map(|e| rollout(&mut world, &mut policies, e, episode_seed(2026, e)).unwrap()).collect();
    println!("{}", format_table(&reports));
    let mean = isac::metrics::mean_report(&reports).unwrap();
    let (comm, pass) = (mean[1], mean[2]);
    println!("calibration: comm {comm:.3}, pass {pass:.3}, margin {:.3}, coll.risk {:.3}", mean[3], mean[4]);
    assert!((2.5..=3.7).contains(&comm), "sum rate {comm} outside [2.5, 3.7]");
    assert!((0.45..=0.75).contains(&pass), "pass rate {pass} outside [0.45, 0.75]");
}
