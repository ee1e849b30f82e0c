//! Oversized sizes through every entry point that sizes buffers from its input: a clear error naming the
//! key and the limit, exit code 1, no abort, and no large allocation (each runs under a 3 GiB address-space
//! limit, which the sizes here would pass by orders of magnitude: 2.7 TiB and 143 GiB).

use aeris_sitl::{binary, workspace_root, TempDir};
use std::process::Command;

fn run_bounded(name: &str, args: &[&str]) -> (Option<i32>, String) {
    let mut shell = Command::new("bash");
    shell.arg("-c").arg(r#"ulimit -v 3000000; exec "$0" "$@""#).arg(binary(name)).args(args);
    let out = shell.current_dir(workspace_root()).output().expect("bash runs");
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn every_entry_point_refuses_oversized_worlds_clearly() {
    let dir = TempDir::new("oversized").unwrap();
    let users = dir.path().join("users.yaml");
    std::fs::write(&users, "num_users: 300000000\n").unwrap();
    let users = users.to_str().unwrap();
    let json = dir.path().join("eval.json");
    let json = json.to_str().unwrap();
    let td3 = dir.path().join("td3");
    let td3 = td3.to_str().unwrap();
    let cases: Vec<(&str, Vec<&str>, &str)> = vec![
        ("aeris-sim", vec!["--uavs", "100000"], "`num_uavs`"),
        ("aeris-sim", vec!["--config", users], "`num_users`"),
        ("world", vec!["--uavs", "100000", "--episodes", "1"], "`num_uavs`"),
        ("world", vec!["--ros-args", "-p", "world.num_uavs:=100000"], "`num_uavs`"),
        ("world", vec!["--config", users], "`num_users`"),
        ("actor", vec!["--uav-id", "0", "--ros-args", "-p", "world.num_uavs:=100000"], "`num_uavs`"),
        ("actor", vec!["--uav-id", "0", "--config", users], "`num_users`"),
        ("trainer", vec!["evaluate", "--policy", "heuristic", "--uavs", "100000", "--out", json], "`num_uavs`"),
        ("trainer", vec!["evaluate", "--policy", "heuristic", "--config", users, "--out", json], "`num_users`"),
        ("trainer", vec!["td3", "--preset", "smoke", "--uavs", "100000", "--out", td3], "`num_uavs`"),
        ("trainer", vec!["capture", "--uavs", "100000", "--out", td3], "`num_uavs`"),
        (
            "trainer",
            vec!["critic-probe", "--bag", "bags/sample_heuristic_m3", "--fit", "1", "--uavs", "100000"],
            "`num_uavs`",
        ),
    ];
    let mut failures = Vec::new();
    for (name, args, key) in &cases {
        let (code, stderr) = run_bounded(name, args);
        let clear = stderr.contains(key) && stderr.contains("memory_limit_mb = 4096");
        let aborted = stderr.contains("memory allocation") || stderr.contains("panicked");
        if code != Some(1) || !clear || aborted {
            failures.push(format!("{name} {args:?}: exit {code:?}\n{stderr}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n---\n"));
    assert!(!std::path::Path::new(json).exists() && !std::path::Path::new(td3).exists(), "a refused run wrote output");
}

#[test]
fn a_replay_buffer_beyond_the_limit_is_refused_before_it_is_allocated() {
    let dir = TempDir::new("oversized-replay").unwrap();
    let cfg = dir.path().join("td3.yaml");
    std::fs::write(&cfg, "replay_capacity: 2000000000\n").unwrap();
    let out = dir.path().join("td3");
    let (code, stderr) = run_bounded(
        "trainer",
        &["td3", "--preset", "smoke", "--td3-config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()],
    );
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("`replay_capacity` (2000000000)") && stderr.contains("memory_limit_mb"), "{stderr}");
}
