//! The in-process runner as a user calls it: its JSON lines equal the library's rollout bit for bit, and a
//! bad config fails with a message that names the key.

use aeris_sitl::{binary, read_reports, run_to_end, TempDir};
use isac::{rollouts, HeuristicPolicy, Policy, World, WorldConfig};
use std::time::Duration;

#[test]
fn sim_binary_reports_what_the_library_computes() {
    let dir = TempDir::new("sim").unwrap();
    let metrics = dir.path().join("metrics.jsonl");
    let stdout = run_to_end(
        "aeris-sim",
        &["--uavs", "4", "--episodes", "2", "--seed", "77", "--horizon", "50", "--metrics", metrics.to_str().unwrap()],
        Duration::from_secs(60),
    )
    .unwrap();
    assert!(stdout.contains("mean"), "{stdout}");
    let from_binary = read_reports(&metrics).unwrap();

    let cfg = WorldConfig { num_uavs: 4, horizon: 50, ..Default::default() };
    let mut world = World::new(cfg.clone()).unwrap();
    let mut policies: Vec<Box<dyn Policy>> =
        (0..4).map(|_| Box::new(HeuristicPolicy::new(&cfg)) as Box<dyn Policy>).collect();
    let expected = rollouts(&mut world, &mut policies, 77, 0..2).unwrap();
    assert_eq!(from_binary, expected);
}

#[test]
fn bad_config_is_a_clear_error_not_a_panic() {
    let dir = TempDir::new("badcfg").unwrap();
    let cfg = dir.path().join("world.yaml");
    std::fs::write(&cfg, "num_uavs: 3\nnum_users: 7\n").unwrap();
    let out =
        std::process::Command::new(binary("aeris-sim")).args(["--config", cfg.to_str().unwrap()]).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "exit code");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("`num_users` (7) must be a multiple of num_uavs (3)"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}
