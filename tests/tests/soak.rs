//! The soak's five-minute variant (docs/benchmarks.md "Soak"): a 6-UAV fleet over DDS with a recorder that
//! splits its bag every 20 MB and an echo subscriber, 600 episodes of 200 slots, checked against the
//! hour-long run's targets (the last window's p99 against the first's, no fallbacks, as many slots in the
//! bag as the world stepped), except that RSS may grow up to 15% per 100k slots, not 2%: over 100k slots
//! the same run measured the world at −0.5% and at +7.2%, so only a leak of tens of bytes a slot or more
//! shows at this length; the hour-long run judges 2%.

use aeris_sitl::fleet_lock;
use aeris_sitl::soak::{run, SoakConfig};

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
    };
    let report = run(config).expect("the soak runs to its end");
    // Shown on failure: the whole table, so a miss can be read without a rerun.
    print!("{}", report.table());
    assert_eq!(report.world_slots, 120_000);
    let failures = report.failures_with_rss_limit(0.15);
    assert!(failures.is_empty(), "missed: {failures:?}");
}
