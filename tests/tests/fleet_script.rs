//! `launch_scripts/fleet.sh` as a user runs it: a table and metrics.jsonl on success, a non-zero exit and
//! no orphans when a node fails, nothing left and a finished bag when it is stopped with TERM.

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
    assert!(log.contains("unknown policy `no-such-policy`: not `heuristic`"), "{log}");
    assert!(log.contains("no checkpoint no-such-policy.safetensors exists"), "{log}");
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
    assert_eq!(topics.len(), aeris_msgs::contract::Topic::fleet(3).len(), "every fleet topic: {topics:?}");
    assert!(topics.iter().all(|t| t.starts_with("/fleet_a/")), "{topics:?}");
}

#[test]
fn a_recording_fleet_stopped_with_term_leaves_no_process_and_a_finished_bag() {
    let _lock = fleet_lock();
    binary("world");
    let dir = TempDir::new("fleetsh-term").unwrap();
    let domain = unique_domain().to_string();
    let (bag, metrics) = (dir.path().join("bag"), dir.path().join("metrics.jsonl"));
    let mut script = Command::new(workspace_root().join("launch_scripts/fleet.sh"));
    script.args(["--uavs", "3", "--episodes", "1000", "--horizon", "50", "--seed", "4", "--domain", &domain]);
    script.args(["--out", dir.path().to_str().unwrap(), "--record", bag.to_str().unwrap(), "--no-build"]);
    let mut fleet = ChildGuard::spawn("fleet.sh", script.stdout(Stdio::null()).stderr(Stdio::null())).unwrap();
    let group = fleet.id() as libc::pid_t;
    let start = std::time::Instant::now();
    while read_reports(&metrics).map_or(0, |r| r.len()) < 2 {
        assert!(start.elapsed() < std::time::Duration::from_secs(180), "the fleet finished no 2 episodes in 180 s");
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    // SAFETY: kill(2) on the script's own pid (as systemd or a CI timeout would); no memory is shared.
    unsafe { libc::kill(group, libc::SIGTERM) };
    let status = fleet.wait_for(std::time::Duration::from_secs(60)).unwrap();
    let left = group_outlived(group);
    assert_eq!(status.code(), Some(143), "fleet.sh's exit on TERM");
    assert!(!left, "a process fleet.sh started outlived it");
    Bag::open(&bag).unwrap().read_all(ReadMode::Strict).expect("the bag is finished (summary and footer)");
    let finished = read_reports(&metrics).unwrap().len();
    let out = Command::new(binary("trainer")).arg("inspect").arg(&bag).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains(&format!("episodes: {finished} complete")), "{finished} episodes finished:\n{text}");
}

/// Whether a process of the group fleet.sh led (ChildGuard starts it as a group leader, so every node it
/// started is a member) is still running; any such member is then killed, so a failing test leaves nothing.
fn group_outlived(group: libc::pid_t) -> bool {
    // SAFETY: signal 0 to the group the script led only asks whether any member is left; then clean up.
    let left = unsafe { libc::kill(-group, 0) } == 0;
    // SAFETY: SIGKILL to that group only; no memory is shared.
    unsafe { libc::kill(-group, libc::SIGKILL) };
    left
}

/// A hundred UAVs on this machine: the fleet flies its episode, or is refused in one line naming the limit
/// and the largest fleet that fits, within 3 minutes either way, and leaves nothing running.
#[test]
fn a_fleet_larger_than_the_machine_flies_or_is_refused_in_one_line() {
    let _lock = fleet_lock();
    binary("world");
    let dir = TempDir::new("fleetsh-admission").unwrap();
    let domain = unique_domain().to_string();
    let args = ["--uavs", "100", "--episodes", "1", "--horizon", "5", "--domain", &domain, "--no-build", "--out"];
    let mut cmd = Command::new(workspace_root().join("launch_scripts/fleet.sh"));
    cmd.args(args).arg(dir.path()).stdout(Stdio::null()).stderr(std::fs::File::create(dir.path().join("err")).unwrap());
    let started = std::time::Instant::now();
    let mut fleet = ChildGuard::spawn("fleet.sh", &mut cmd).unwrap();
    let group = fleet.id() as libc::pid_t;
    let status = fleet.wait_for(std::time::Duration::from_secs(180)).expect("fleet.sh within 3 minutes");
    let stderr = std::fs::read_to_string(dir.path().join("err")).unwrap();
    println!("fleet.sh --uavs 100 ended in {:.1} s with {status}: {stderr}", started.elapsed().as_secs_f64());
    if status.success() {
        let reports = read_reports(&dir.path().join("metrics.jsonl")).unwrap();
        assert_eq!((reports.len(), reports[0].slots), (1, 5), "{stderr}");
    } else {
        assert_eq!(status.code(), Some(2), "{stderr}");
        let lines: Vec<&str> = stderr.lines().collect();
        assert_eq!(lines.len(), 1, "one line: {stderr}");
        assert!(lines[0].contains("a fleet of 100 UAVs does not fit this machine"), "{stderr}");
        assert!(lines[0].contains("the largest fleet that fits is"), "{stderr}");
        assert!(!dir.path().join("actor0.log").exists(), "refused before any node started");
    }
    assert!(!group_outlived(group), "a process fleet.sh started outlived it");
}

/// The world applies the same admission by itself, and counts only its own memory when the actors fly on
/// their own computers.
#[test]
fn the_world_refuses_a_fleet_this_machine_cannot_hold_unless_the_actors_fly_elsewhere() {
    let machine = aeris_world::admission::Machine::this().unwrap();
    let too_many = (aeris_world::admission::UAVS_PER_CORE * machine.cores + 1).to_string();
    let world = |extra: &[&str]| {
        Command::new(binary("world")).args(["--uavs", &too_many, "--check-admission"]).args(extra).output().unwrap()
    };
    let refused = world(&[]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    let expected = format!(
        "{} cores keep at most {} actors",
        machine.cores,
        aeris_world::admission::UAVS_PER_CORE * machine.cores
    );
    assert!(stderr.contains(&expected), "{stderr}");
    let elsewhere = world(&["--ros-args", "-p", "actors_on_this_machine:=false"]);
    assert!(elsewhere.status.success(), "{}", String::from_utf8_lossy(&elsewhere.stderr));
}

/// The start-up timeout also covers the creation of the world's endpoints (what a machine swamped by
/// discovery spends minutes on): past it the world exits with one line naming the UAVs it never heard.
#[test]
fn the_start_up_timeout_covers_the_creation_of_the_endpoints() {
    let out = Command::new(binary("world"))
        .args(["--uavs", "3", "--episodes", "1", "--startup-timeout-s", "0.0001"])
        .env("ROS_DOMAIN_ID", unique_domain().to_string())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("start-up timeout: the world's DDS endpoints for 3 UAVs were not all created within 0.0001 s"),
        "{stderr}"
    );
    assert!(stderr.contains("never heard any of UAV 0..2"), "{stderr}");
}
