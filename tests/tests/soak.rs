//! The soak's five-minute variant (docs/benchmarks.md "Soak"): a 6-UAV fleet over DDS with a recorder that
//! splits its bag every 20 MB and an echo subscriber, 600 episodes of 200 slots, checked as the hour-long
//! run is (RSS growth after warm-up, the last window's p99 against the first's over the machine's
//! slowdown, no fallbacks, as many slots in the bag as the world stepped), with the limits a shared 2-core
//! machine can judge in five minutes (`SoakTargets::FIVE_MINUTES`: RSS 15% per 100k slots, p99 ×2), not
//! the hour's 2% and ×1.25.

use aeris_sitl::fleet_lock;
use aeris_sitl::soak::{run, SoakConfig, SoakTargets};

#[test]
fn a_five_minute_soak_grows_no_process_slows_no_slot_and_loses_no_slot() {
    let _lock = fleet_lock();
    let config = SoakConfig {
        uavs: 6,
        episodes: 600,
        horizon: 200,
        split_mb: 20,
        window_slots: 20_000,
        sample_s: 2.0,
        out: None,
        targets: SoakTargets::FIVE_MINUTES,
    };
    let report = run(config).expect("the soak runs to its end");
    // Shown on failure: the whole table, so a miss can be read without a rerun.
    print!("{}", report.table());
    assert_eq!(report.world_slots, 120_000);
    let failures = report.failures();
    assert!(failures.is_empty(), "missed: {failures:?}");
}
