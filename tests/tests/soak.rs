//! The soak's five-minute variant (docs/benchmarks.md "Soak"): a 6-UAV fleet over DDS with a recorder that
//! splits its bag every 20 MB (and once more writing one file) and an echo subscriber, 600 episodes of 200 slots, checked as the hour-long
//! run is (RSS growth after warm-up, the later half's p99 against the earlier half's, each by its
//! quietest window, over the machine's slowdown, no fallbacks, no reader set aside, as many slots in the
//! bag as the world stepped), with the limits a shared 2-core machine can judge in five minutes (`SoakTargets::FIVE_MINUTES`: RSS 15% per 100k slots, p99 ×2), not
//! the hour's 2% and ×1.25.

use aeris_sitl::soak::{heap_troughs_kb, run, SoakConfig, SoakTargets};
use aeris_sitl::{fleet_lock, spawn_actor, spawn_world, unique_domain, TempDir};
use std::time::Duration;

/// The five-minute soak with the recorder splitting its bag every `split_mb` MB, or writing one file.
fn five_minute_soak(split_mb: Option<u64>) {
    let _lock = fleet_lock();
    let config = SoakConfig {
        uavs: 6,
        episodes: 600,
        horizon: 200,
        split_mb,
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

#[test]
fn a_five_minute_soak_grows_no_process_slows_no_slot_and_loses_no_slot() {
    five_minute_soak(Some(20));
}

/// Without splitting, an unpatched mcap writer kept every chunk's index until the file's end: the recorder
/// grew by about 200 B a slot (about 50% per 100k slots here), far above the 15%.
#[test]
fn a_five_minute_soak_recording_one_file_grows_no_process() {
    five_minute_soak(None);
}

/// What a world keeps per episode: 20,000 one-slot episodes, paced at 2,000 a second, against one heuristic
/// actor and no other reader. Before, the world kept each episode's report for its exit table (136 B an
/// episode) and RustDDS kept up to 8,192 samples of every topic no reader matched; either lifted the
/// heap's troughs by megabytes over this run. Now the troughs stay within 0.4 MB of the first span's
/// here; the allowance is 1 MB. Paced, each span of 4,000 episodes lasts at least 2 s (a cleaning of
/// every writer) on any machine, and there are always five of them (unpaced, a fast machine flew the
/// whole run in under three 2-second spans and the test could not judge).
#[test]
fn a_world_that_flies_twenty_thousand_episodes_keeps_nothing_per_episode() {
    let _lock = fleet_lock();
    let dir = TempDir::new("world-heap").unwrap();
    let domain = unique_domain();
    let _actor = spawn_actor(domain, 0, &["--policy", "heuristic"], &dir.path().join("actor.log")).unwrap();
    let args: Vec<String> =
        ["--uavs", "1", "--horizon", "1", "--episodes", "20000", "--real-time-factor", "2000", "--ros-args"]
            .into_iter()
            .chain(["--log-level", "aeris_world:=debug"])
            .map(String::from)
            .collect();
    let log = dir.path().join("world.log");
    let mut world = spawn_world(domain, &args, &log).unwrap();
    let status = world.wait_for(Duration::from_secs(300)).unwrap();
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "the world failed ({status}):\n{text}");
    // The first span starts from the heap before any sample was sent, the baseline; the last one's
    // samples are still in flight when the world stops, so it is left out.
    let troughs = heap_troughs_kb(&text, 4_000);
    assert_eq!(troughs.len(), 5, "one trough per 4,000 episodes: {troughs:?}");
    let whole = &troughs[..troughs.len() - 1];
    let (least, most) = (whole.iter().min().unwrap(), whole.iter().max().unwrap());
    println!("heap troughs, KB per 4,000 episodes: {troughs:?}");
    assert!(most - least <= 1024, "the heap's troughs rose {} KB over the run: {troughs:?}", most - least);
}
