//! `launch_scripts/fleet.sh` as a user runs it: a table and metrics.jsonl on success, a non-zero exit and
//! no orphans when a node fails.

use aeris_bag::reader::{Bag, ReadMode};
use aeris_sitl::*;
use std::process::{Command, Stdio};

fn fleet_sh(args: &[&str]) -> std::process::Output {
    // Make sure the binaries exist; the script itself is told not to build.
    binary("world");
    Command::new(workspace_root().join("launch_scripts/fleet.sh")).args(args).arg("--no-build").output().unwrap()
}

#[test]
fn fleet_script_runs_a_fleet_from_a_params_file_and_prints_the_table() {
    let _lock = fleet_lock();
    let dir = TempDir::new("fleetsh").unwrap();
    let domain = unique_domain().to_string();
    let params = workspace_root().join("launch_scripts/config/fleet.yaml");
    let out = fleet_sh(&[
        "--uavs",
        "3",
        "--episodes",
        "2",
        "--horizon",
        "50",
        "--seed",
        "4",
        "--domain",
        &domain,
        "--params-file",
        params.to_str().unwrap(),
        "--out",
        dir.path().to_str().unwrap(),
        "--overlay-dir",
        workspace_root().join("launch_scripts/config/overlay").to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("episode") && stdout.contains("mean"), "{stdout}");
    let reports = read_reports(&dir.path().join("metrics.jsonl")).unwrap();
    assert_eq!(reports.len(), 2);
    // The params file's `/world` section sets seed 1, but the script's --seed flag wins.
    let cfg = isac::WorldConfig { horizon: 50, ..Default::default() };
    assert_eq!(reports, in_process(&cfg, 4, 2, &|_| Box::new(isac::HeuristicPolicy::new(&cfg))));
}

#[test]
fn fleet_script_fails_when_a_node_fails() {
    let _lock = fleet_lock();
    let dir = TempDir::new("fleetsh-fail").unwrap();
    let domain = unique_domain().to_string();
    let out = fleet_sh(&[
        "--uavs",
        "2",
        "--episodes",
        "1",
        "--policy",
        "no-such-policy",
        "--domain",
        &domain,
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("exited early"), "{stderr}");
    let log = std::fs::read_to_string(dir.path().join("actor0.log")).unwrap();
    assert!(log.contains("unknown policy `no-such-policy`: not `heuristic` and no checkpoint"), "{log}");
}

#[test]
fn two_namespaced_fleets_share_a_domain_without_crosstalk() {
    let _lock = fleet_lock();
    binary("world");
    let domain = unique_domain().to_string();
    let dirs = [TempDir::new("fleet-a").unwrap(), TempDir::new("fleet-b").unwrap()];
    let bag = dirs[0].path().join("bag");
    // Same domain, same UAV indices, different seeds: any sample crossing between the fleets would change
    // a fleet's numbers or cost it fallbacks.
    let fleets = [("/fleet_a", "4"), ("/fleet_b", "5")].iter().zip(&dirs).map(|((ns, seed), dir)| {
        let mut args = vec!["--uavs", "3", "--episodes", "2", "--horizon", "40", "--seed", seed];
        args.extend(["--domain", &domain, "--namespace", ns, "--out", dir.path().to_str().unwrap(), "--no-build"]);
        if *ns == "/fleet_a" {
            args.extend(["--record", bag.to_str().unwrap()]);
        }
        let mut script = Command::new(workspace_root().join("launch_scripts/fleet.sh"));
        script.args(&args).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
    });
    let fleets: Vec<_> = fleets.collect();
    for fleet in fleets {
        let out = fleet.wait_with_output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let cfg = isac::WorldConfig { horizon: 40, ..Default::default() };
    for (dir, seed) in dirs.iter().zip([4, 5]) {
        let reports = read_reports(&dir.path().join("metrics.jsonl")).unwrap();
        assert_eq!(reports, in_process(&cfg, seed, 2, &|_| Box::new(isac::HeuristicPolicy::new(&cfg))), "seed {seed}");
    }
    // The recorder ran in /fleet_a and recorded that fleet only.
    let (messages, _) = Bag::open(&bag).unwrap().read_all(ReadMode::Strict).unwrap();
    let topics: std::collections::BTreeSet<String> = messages.into_iter().map(|m| m.topic).collect();
    assert_eq!(topics.len(), 9, "{topics:?}");
    assert!(topics.iter().all(|t| t.starts_with("/fleet_a/")), "{topics:?}");
}
