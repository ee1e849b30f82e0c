//! Access control with DDS Security on (SROS2-style keystore from launch_scripts/security.sh, ros2-client's
//! `security` feature): the fleet flies exactly as in-process, a participant without credentials cannot
//! reach the world at all, and a fleet member's credentials cannot steer another UAV.

use aeris_sitl::linkemu::Impairment;
use aeris_sitl::netns::HostFleet;
use aeris_sitl::*;
use isac::{HeuristicPolicy, Policy, WorldConfig};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// SROS2's variables that turn DDS Security on, enforced, with `keystore`'s credentials.
fn security_env(keystore: &Path) -> [(&'static str, String); 3] {
    [
        ("ROS_SECURITY_ENABLE", "true".into()),
        ("ROS_SECURITY_STRATEGY", "Enforce".into()),
        ("ROS_SECURITY_KEYSTORE", keystore.display().to_string()),
    ]
}

fn secure(cmd: &mut Command, domain: u16, keystore: &Path) {
    cmd.env("ROS_DOMAIN_ID", domain.to_string()).envs(security_env(keystore));
}

fn spawn_secure(name: &str, bin: &str, args: &[&str], domain: u16, keystore: &Path, log: &Path) -> ChildGuard {
    let log = std::fs::File::create(log).unwrap();
    let mut cmd = Command::new(binary(bin));
    cmd.args(args).stdout(log.try_clone().unwrap()).stderr(log);
    secure(&mut cmd, domain, keystore);
    ChildGuard::spawn(name, &mut cmd).unwrap()
}

/// The reports with their stale actions zeroed: a stale action (an answer to a re-sent observation landing
/// after its slot) is timing, not flight.
fn unstale(reports: Vec<isac::EpisodeReport>) -> Vec<isac::EpisodeReport> {
    reports.into_iter().map(|r| isac::EpisodeReport { stale_actions: 0, ..r }).collect()
}

fn keystore(dir: &Path, uavs: usize) -> std::path::PathBuf {
    // security.sh reads the enclaves from the built aeris-topic.
    binary("aeris-topic");
    let keystore = dir.join("keystore");
    let out = Command::new(workspace_root().join("launch_scripts/security.sh"))
        .args(["--keystore", keystore.to_str().unwrap(), "--uavs", &uavs.to_string()])
        .output()
        .unwrap();
    assert!(out.status.success(), "security.sh: {}", String::from_utf8_lossy(&out.stderr));
    keystore
}

#[test]
fn with_dds_security_on_no_outsider_and_no_other_uav_can_steer_uav_0() {
    let _lock = fleet_lock();
    let dir = TempDir::new("security").unwrap();
    let keystore = keystore(dir.path(), 3);
    let domain = unique_domain();
    let horizon = 60u32;
    let actors: Vec<ChildGuard> = (0..3)
        .map(|u| {
            let ns = format!("__ns:=/uav{u}");
            spawn_secure(
                &format!("actor{u}"),
                "actor",
                &["--ros-args", "-r", &ns],
                domain,
                &keystore,
                &dir.path().join(format!("actor{u}.log")),
            )
        })
        .collect();
    // UAV 1's credentials, acting for UAV 0: a fleet member is only allowed to publish its own topics.
    let mut member = spawn_secure(
        "impostor",
        "actor",
        &[
            "--ros-args",
            "-r",
            "__ns:=/uav0",
            "-r",
            "__node:=impostor",
            "--enclave",
            "/uav1/actor",
            "-p",
            "action_noise_std:=0.8",
        ],
        domain,
        &keystore,
        &dir.path().join("impostor.log"),
    );
    // A participant without credentials, publishing well-formed actions for UAV 0 all the time.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let outsider = {
        let stop = stop.clone();
        std::thread::spawn(move || rogue::run(domain, stop, rogue::Mode::Blind { horizon }))
    };
    let metrics = dir.path().join("metrics.jsonl");
    let args = [
        "--uavs",
        "3",
        "--episodes",
        "1",
        "--seed",
        "41",
        "--horizon",
        &horizon.to_string(),
        "--timeout-ms",
        "10000",
        "--startup-timeout-s",
        "60",
        "--metrics",
        metrics.to_str().unwrap(),
    ];
    let mut world = spawn_secure("world", "world", &args, domain, &keystore, &dir.path().join("world.log"));
    let fleet: Vec<&ChildGuard> = actors.iter().chain([&member]).collect();
    let status =
        world.wait_for_or_report(Duration::from_secs(180), dir.path(), &fleet).unwrap_or_else(|e| panic!("{e}"));
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let sent = outsider.join().unwrap();
    let log = std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default();
    assert!(status.success(), "world failed: {log}");
    assert!(log.contains("DDS Security on: enclave /world"), "{log}");
    let reports = read_reports(&metrics).unwrap();
    let cfg = WorldConfig { num_uavs: 3, horizon: horizon as usize, ..Default::default() };
    let reference = in_process(&cfg, 41, 1, &|_| Box::new(HeuristicPolicy::new(&cfg)) as Box<dyn Policy>);
    let r = &reports[0];
    let member_status = member.wait_for(Duration::from_secs(10)).unwrap();
    let member_log = std::fs::read_to_string(dir.path().join("impostor.log")).unwrap_or_default();
    // DDS Security refuses the writer locally (the world, checking remote permissions, would not match it either).
    assert!(
        !member_status.success() && member_log.contains("Not allowed to create a DataWriter to topic rt/uav0/action"),
        "{member_log}"
    );
    println!(
        "security on: the outsider sent {sent} well-formed actions for UAV 0, UAV 1's credentials were refused a writer on /uav0/action; \
         the world received none of them (impostor {}, malformed {}, non-finite {}) and flew the in-process episode (return {:.2})",
        r.rejected_impostor, r.rejected_malformed, r.rejected_non_finite, r.episode_return
    );
    assert!(sent >= 100, "the outsider kept trying ({sent})");
    assert_eq!(
        (r.rejected_impostor, r.rejected_malformed, r.rejected_non_finite),
        (0, 0, 0),
        "nothing unauthorized reached the world\n{log}\n{member_log}"
    );
    assert_eq!(unstale(reports), unstale(reference), "{log}");
}

/// The authentication handshake outlives ten lost tries: for its first 25 s the actor hears nothing, for
/// the next 25 s the world hears nothing. Whichever of the two sends the handshake request (the one with
/// the lower GUID), all ten of its tries fall in a silent window before the other has even discovered it.
/// Unpatched RustDDS then never sent the request again, and the world flew without its UAV (the code's
/// account of a CI run whose secure fleet overran); the seventh AERIS patch refills the tries each time the
/// remote announces itself.
#[test]
fn a_handshake_whose_first_ten_tries_are_lost_still_completes() {
    let _lock = fleet_lock();
    let dir = TempDir::new("handshake").unwrap();
    let keystore = keystore(dir.path(), 1);
    let domain = unique_domain();
    let f = HostFleet::start_emulated_with_env("k", 1, domain, 15, false, &security_env(&keystore));
    let silent = |from: u64, to: u64| Impairment {
        blackouts: vec![(Duration::from_secs(from), Duration::from_secs(to))],
        ..Default::default()
    };
    // Host 0 is the world's, host 1 the actor's; the windows count from now.
    f.emulator().set(1, None, Some(silent(0, 25)));
    f.emulator().set(0, None, Some(silent(25, 50)));
    let args = "--uavs 1 --episodes 1 --seed 43 --horizon 10 --timeout-ms 10000 --startup-timeout-s 100";
    let (reports, seconds, log) = f.run_world(domain, &args.split(' ').map(String::from).collect::<Vec<_>>());
    assert!(!log.contains("not every actor was discovered"), "the handshake never completed:\n{log}");
    let cfg = WorldConfig { num_uavs: 1, horizon: 10, ..Default::default() };
    let reference = in_process(&cfg, 43, 1, &|_| Box::new(HeuristicPolicy::new(&cfg)) as Box<dyn Policy>);
    assert_eq!(unstale(reports.unwrap()), unstale(reference), "{log}");
    println!("the secure fleet authenticated after 50 s of silent windows and flew its episode ({seconds:.1} s)");
}
