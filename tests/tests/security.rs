//! Access control with DDS Security on (SROS2-style keystore from launch_scripts/security.sh, ros2-client's
//! `security` feature): the fleet flies exactly as in-process, a participant without credentials cannot
//! reach the world at all, and a fleet member's credentials cannot steer another UAV.

use aeris_sitl::*;
use isac::{HeuristicPolicy, Policy, WorldConfig};
use std::path::Path;
use std::process::Command;
use std::time::Duration;

fn secure(cmd: &mut Command, domain: u16, keystore: &Path) {
    cmd.env("ROS_DOMAIN_ID", domain.to_string())
        .env("ROS_SECURITY_ENABLE", "true")
        .env("ROS_SECURITY_STRATEGY", "Enforce")
        .env("ROS_SECURITY_KEYSTORE", keystore);
}

fn spawn_secure(name: &str, bin: &str, args: &[&str], domain: u16, keystore: &Path, log: &Path) -> ChildGuard {
    let log = std::fs::File::create(log).unwrap();
    let mut cmd = Command::new(binary(bin));
    cmd.args(args).stdout(log.try_clone().unwrap()).stderr(log);
    secure(&mut cmd, domain, keystore);
    ChildGuard::spawn(name, &mut cmd).unwrap()
}

fn keystore(dir: &Path) -> std::path::PathBuf {
    // security.sh reads the enclaves from the built aeris-topic.
    binary("aeris-topic");
    let keystore = dir.join("keystore");
    let out = Command::new(workspace_root().join("launch_scripts/security.sh"))
        .args(["--keystore", keystore.to_str().unwrap(), "--uavs", "3"])
        .output()
        .unwrap();
    assert!(out.status.success(), "security.sh: {}", String::from_utf8_lossy(&out.stderr));
    keystore
}

#[test]
fn with_dds_security_on_no_outsider_and_no_other_uav_can_steer_uav_0() {
    let _lock = fleet_lock();
    let dir = TempDir::new("security").unwrap();
    let keystore = keystore(dir.path());
    let domain = unique_domain();
    let horizon = 60u32;
    let _actors: Vec<ChildGuard> = (0..3)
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
    let status = world.wait_for(Duration::from_secs(180)).unwrap();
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
    // A stale action (an answer to a re-sent observation landing after its slot) is timing, not flight.
    let unstale = |mut r: isac::EpisodeReport| {
        r.stale_actions = 0;
        r
    };
    assert_eq!(
        reports.into_iter().map(unstale).collect::<Vec<_>>(),
        reference.into_iter().map(unstale).collect::<Vec<_>>(),
        "{log}"
    );
}
