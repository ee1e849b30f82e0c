//! ROS 2 logging conventions on a real node: its log events reach `/rosout` (rcl_interfaces/msg/Log, logger
//! name `world`), `--log-level` filters stderr and `/rosout` alike, `--disable-rosout-logs` keeps them off the
//! graph. One test in this binary: it sets ROS_DOMAIN_ID for its own listener.

use aeris_ros::ros2_client::{Log, Subscription};
use aeris_ros::{qos, RosArgs, RosNode};
use aeris_sitl::*;
use std::time::{Duration, Instant};

/// Runs a world with no actors (every UAV falls back, which it warns about) for one short episode with
/// `ros_args`; returns what it printed on stderr and the `/rosout` messages from logger `world`.
fn world_logs(node: &RosNode, rosout: &Subscription<Log>, domain: u16, ros_args: &[&str]) -> (String, Vec<Log>) {
    let dir = TempDir::new("rosout").unwrap();
    let log_path = dir.path().join("world.log");
    let mut args: Vec<String> =
        ["--uavs", "3", "--episodes", "1", "--horizon", "5", "--timeout-ms", "20"].map(String::from).into();
    args.extend(["--ros-args", "-p", "startup_timeout_s:=1.0"].map(String::from));
    args.extend(ros_args.iter().map(|s| s.to_string()));
    let mut world = spawn_world(domain, &args, &log_path).unwrap();
    let mut received = Vec::new();
    let started = Instant::now();
    let mut exited_at = None;
    // Listen until a second after the world left (its last messages are in flight when it exits).
    while exited_at.is_none_or(|t: Instant| t.elapsed() < Duration::from_secs(1)) {
        assert!(started.elapsed() < Duration::from_secs(60), "the world did not finish");
        while let Ok(Some((log, _))) = rosout.take() {
            if log.name == "world" {
                received.push(log);
            }
        }
        if exited_at.is_none() && world.try_wait().unwrap().is_some() {
            exited_at = Some(Instant::now());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = node;
    (std::fs::read_to_string(&log_path).unwrap(), received)
}

#[test]
fn node_logs_reach_rosout_and_follow_log_level() {
    let domain = unique_domain();
    // Safe: the only test of this binary, before any thread of ours starts.
    std::env::set_var("ROS_DOMAIN_ID", domain.to_string());
    let mut node =
        RosNode::new("/", "rosout_listener", &RosArgs { rosout: Some(false), ..Default::default() }).unwrap();
    let topic = node.context.get_rosout_topic();
    let depth = aeris_ros::ros2_client::qos::History::KeepLast { depth: 1000 };
    let rosout: Subscription<Log> =
        node.node.create_subscription(&topic, Some(qos::reliable_volatile().history(depth))).unwrap();
    let spinner = node.spinner().unwrap();
    std::thread::spawn(move || smol::block_on(spinner));

    // Default: info and above, on stderr and on /rosout.
    let (stderr, logs) = world_logs(&node, &rosout, domain, &[]);
    assert!(stderr.contains("episode 0: return"), "{stderr}");
    let episode = logs.iter().find(|l| l.msg.starts_with("episode 0: return"));
    let episode = episode.unwrap_or_else(|| panic!("no episode line on /rosout among {logs:?}"));
    assert_eq!(episode.level, Log::INFO);
    assert!(episode.file.ends_with("world/src/lib.rs") && episode.line > 0, "{episode:?}");
    assert!(logs.iter().any(|l| l.level == Log::WARN && l.msg.contains("falls back")), "{logs:?}");

    // --log-level warn: the info lines are gone from both, the warnings stay.
    let (stderr, logs) = world_logs(&node, &rosout, domain, &["--log-level", "warn"]);
    assert!(!stderr.contains("episode 0: return") && stderr.contains("falls back"), "{stderr}");
    assert!(!logs.is_empty() && logs.iter().all(|l| l.level >= Log::WARN), "{logs:?}");

    // A logger-specific level beats the global one (NAME is the Rust module path).
    let (stderr, _) = world_logs(&node, &rosout, domain, &["--log-level", "error", "--log-level", "aeris_world:=info"]);
    assert!(stderr.contains("episode 0: return"), "{stderr}");

    // --disable-rosout-logs: stderr as before, nothing on the graph.
    let (stderr, logs) = world_logs(&node, &rosout, domain, &["--disable-rosout-logs"]);
    assert!(stderr.contains("episode 0: return"), "{stderr}");
    assert!(logs.is_empty(), "{logs:?}");

    // A severity ROS 2 does not have is refused by name.
    let (stderr, _) = world_logs(&node, &rosout, domain, &["--log-level", "loud"]);
    assert!(stderr.contains("--log-level `loud` is not [NAME:=]LEVEL"), "{stderr}");
}
