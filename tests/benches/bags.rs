//! Bag throughput: writer, reader + decode (and PyPI rosbags on the same bag, as a ratio), and the
//! recorder node over DDS at a fleet's full rate (M = 6) and under a synthetic flood, with message loss.
//!
//! Run: `cargo bench -p aeris-sitl --bench bags` (`-- --quick` for smaller sizes).

use aeris_bag::{aeris_topic_spec, Bag, BagWriter, ReadMode, WriterOptions};
use aeris_msgs::{from_cdr, to_cdr, UavAction, UavObservation, WorldState};
use aeris_sitl::record_in_process;
use aeris_sitl::*;
use std::process::Command;
use std::time::{Duration, Instant};

fn decode(m: &aeris_bag::RawMessage) -> bool {
    match m.type_name.as_str() {
        "aeris_msgs/msg/WorldState" => from_cdr::<WorldState>(&m.data).is_ok(),
        "aeris_msgs/msg/UavObservation" => from_cdr::<UavObservation>(&m.data).is_ok(),
        "aeris_msgs/msg/UavAction" => from_cdr::<UavAction>(&m.data).is_ok(),
        "aeris_msgs/msg/EpisodeSummary" => from_cdr::<aeris_msgs::EpisodeSummary>(&m.data).is_ok(),
        _ => from_cdr::<aeris_msgs::Clock>(&m.data).is_ok(),
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let dir = TempDir::new("bagbench").unwrap();

    // Writer: 300-byte UavObservation payloads, one core.
    let n = if quick { 50_000 } else { 300_000 };
    let obs = UavObservation { features: vec![0.5; 64], ..Default::default() };
    let payload = to_cdr(&obs).unwrap();
    let path = dir.path().join("synthetic");
    let mut w = BagWriter::create(&path, WriterOptions::default()).unwrap();
    let id = w.add_topic(aeris_topic_spec("/uav0/observation").unwrap()).unwrap();
    let start = Instant::now();
    for i in 0..n {
        w.write(id, i as u64, i as u64, &payload).unwrap();
    }
    w.finish().unwrap();
    let write_rate = n as f64 / start.elapsed().as_secs_f64();
    println!("writer: {n} messages of {} bytes: {write_rate:.0} msg/s", payload.len());

    // Reader + decode of a real fleet log (in-process heuristic fleet, the world node's messages).
    let episodes = if quick { 5 } else { 30 };
    let cfg = isac::WorldConfig::default();
    let mut world = isac::World::new(cfg.clone()).unwrap();
    let mut policies: Vec<Box<dyn isac::Policy>> =
        (0..3).map(|_| Box::new(isac::HeuristicPolicy::new(&cfg)) as Box<dyn isac::Policy>).collect();
    let log = dir.path().join("log");
    let mut w = BagWriter::create(&log, WriterOptions::default()).unwrap();
    record_in_process(&mut w, &mut world, &mut policies, 3, 0..episodes).unwrap();
    w.finish().unwrap();
    let bag = Bag::open(&log).unwrap();
    let mut best = f64::INFINITY;
    let mut count = 0;
    for _ in 0..3 {
        let start = Instant::now();
        let mut ok = 0;
        bag.for_each(ReadMode::Strict, |m| ok += decode(&m) as usize).unwrap();
        best = best.min(start.elapsed().as_secs_f64());
        count = ok;
    }
    let read_rate = count as f64 / best;
    println!("reader + decode: {count} messages: {read_rate:.0} msg/s");
    let py = Command::new(venv_python())
        .arg(workspace_root().join("tests/python/rosbags_peer.py"))
        .args(["time", log.to_str().unwrap()])
        .output()
        .unwrap();
    if py.status.success() {
        let v: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
        let py_rate = v["messages"].as_f64().unwrap() / v["seconds"].as_f64().unwrap();
        println!("rosbags (Python) reader + deserialize: {py_rate:.0} msg/s; ours is {:.1}x", read_rate / py_rate);
    } else {
        println!("rosbags comparison skipped: {}", String::from_utf8_lossy(&py.stderr));
    }

    // Recorder at a 6-UAV fleet's full rate.
    let domain = unique_domain();
    let bag_dir = dir.path().join("fleet6");
    let mut recorder = spawn_recorder(domain, &bag_dir, &["--uavs", "6"], &dir.path().join("rec.log")).unwrap();
    let _actors = spawn_actors(domain, 0..6, ACTOR_RECORDED, dir.path());
    let (eps, horizon) = if quick { (2, 200) } else { (10, 200) };
    let args: Vec<String> =
        ["--uavs", "6", "--episodes", &eps.to_string(), "--horizon", &horizon.to_string(), "--timeout-ms", "5000"]
            .iter()
            .map(|s| s.to_string())
            .chain(["--ros-args".into(), "-p".into(), "wait_for_recorder:=true".into()])
            .collect();
    let mut world = spawn_world(domain, &args, &dir.path().join("w.log")).unwrap();
    assert!(world.wait_for(Duration::from_secs(600)).unwrap().success());
    Command::new("kill").args(["-INT", &recorder.id().to_string()]).status().unwrap();
    assert!(recorder.wait_for(Duration::from_secs(30)).unwrap().success());
    let (msgs, _) = Bag::open(&bag_dir).unwrap().read_all(ReadMode::Strict).unwrap();
    let expected = eps * horizon * (2 * 6 + 2) + eps;
    let span =
        (msgs.iter().map(|m| m.log_time).max().unwrap() - msgs.iter().map(|m| m.log_time).min().unwrap()) as f64 / 1e9;
    println!(
        "recorder, M = 6 fleet at full speed: {} of {expected} messages recorded (lost {}), {:.0} msg/s sustained",
        msgs.len().min(expected as usize),
        (expected as usize).saturating_sub(msgs.len()),
        msgs.len() as f64 / span
    );

    // Synthetic flood: one publisher as fast as it can.
    let flood_n: usize = if quick { 20_000 } else { 100_000 };
    let domain = unique_domain();
    let flood_dir = dir.path().join("flood");
    let mut recorder =
        spawn_recorder(domain, &flood_dir, &["--topics", "/uav0/action"], &dir.path().join("flood.log")).unwrap();
    std::env::set_var("ROS_DOMAIN_ID", domain.to_string());
    let mut node = aeris_ros::RosNode::new("/", "flood", &aeris_ros::RosArgs::default()).unwrap();
    let publisher = node.publisher::<UavAction>("/uav0/action", aeris_ros::qos::ACTION).unwrap();
    let spinner = node.spinner().unwrap();
    let ex = smol::Executor::new();
    ex.spawn(spinner).detach();
    let elapsed = smol::block_on(ex.run(async {
        while publisher.get_subscription_count(&node.node) == 0 {
            smol::Timer::after(Duration::from_millis(10)).await;
        }
        let start = Instant::now();
        for i in 0..flood_n {
            let msg = UavAction { slot: i as u32, action: vec![0.1; 6], ..Default::default() };
            while publisher.publish(msg.clone()).is_err() {
                smol::Timer::after(Duration::from_micros(100)).await;
            }
        }
        let e = start.elapsed().as_secs_f64();
        smol::Timer::after(Duration::from_millis(1500)).await;
        e
    }));
    Command::new("kill").args(["-INT", &recorder.id().to_string()]).status().unwrap();
    assert!(recorder.wait_for(Duration::from_secs(30)).unwrap().success());
    let (msgs, _) = Bag::open(&flood_dir).unwrap().read_all(ReadMode::Strict).unwrap();
    println!(
        "recorder under a flood: {flood_n} published at {:.0} msg/s, {} recorded (lost {})",
        flood_n as f64 / elapsed,
        msgs.len(),
        flood_n.saturating_sub(msgs.len())
    );
}
