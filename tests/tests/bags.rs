//! Bags recorded from a live fleet, read by an independent implementation (PyPI rosbags) and the other way
//! round; a recorder killed with SIGKILL loses (almost) nothing.

use aeris_bag::writer::RECORDER_FLUSH_EVERY;
use aeris_bag::{load_dataset, Bag, ReadMode};
use aeris_sitl::*;
use std::process::Command;
use std::time::{Duration, Instant};

fn python(args: &[&str]) -> serde_json::Value {
    let py = venv_python();
    assert!(py.exists(), "run launch_scripts/setup.sh first: {} is missing", py.display());
    let out = Command::new(py).arg(workspace_root().join("tests/python/rosbags_peer.py")).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "rosbags_peer {args:?} failed:\n{stderr}");
    assert!(!stderr.to_lowercase().contains("warn"), "rosbags warned:\n{stderr}");
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn rosbags_decodes_every_message_of_a_bag_recorded_from_a_live_fleet() {
    let _lock = fleet_lock();
    let dir = TempDir::new("livebag").unwrap();
    let bag_dir = dir.path().join("live");
    let out = Command::new(workspace_root().join("launch_scripts/fleet.sh"))
        .args(["--no-build", "--uavs", "3", "--episodes", "2", "--horizon", "100", "--seed", "8", "--compress"])
        .args([
            "--domain",
            &unique_domain().to_string(),
            "--record",
            bag_dir.to_str().unwrap(),
            "--out",
            dir.path().to_str().unwrap(),
        ])
        .output()
        .unwrap();
    binary("recorder");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bag = Bag::open(&bag_dir).unwrap();
    let (msgs, report) = bag.read_all(ReadMode::Strict).unwrap();
    assert!(report.is_complete());
    let mut ours = std::collections::BTreeMap::<String, u64>::new();
    for m in &msgs {
        *ours.entry(m.topic.clone()).or_default() += 1;
    }
    // 2 episodes × 100 slots of each UAV's observation and action, the state and the clock; 2 summaries and
    // 2 commits.
    // An observation the world re-sent (no action within retry_ms on a loaded machine) is recorded too, and
    // so is the action an actor repeats for it unless the copies queued up: a UAV's observations may exceed
    // 200 and its actions lie between 200 and its observations. Nothing may be missing.
    let count = |topic: &str| ours.get(topic).copied().unwrap_or(0);
    let mut expected: std::collections::BTreeMap<String, u64> =
        [("/world/state".to_string(), 200), ("/clock".to_string(), 200), ("/world/episode".to_string(), 2)].into();
    expected.insert("/world/commit".to_string(), 2);
    for u in 0..3 {
        let (observations, actions) = (count(&format!("/uav{u}/observation")), count(&format!("/uav{u}/action")));
        let in_range = observations >= 200 && (200..=observations).contains(&actions);
        expected.insert(format!("/uav{u}/observation"), if in_range { observations } else { 200 });
        expected.insert(format!("/uav{u}/action"), if in_range { actions } else { 200 });
    }
    assert_eq!(ours, expected, "messages per topic in the live bag");
    let theirs = python(&["read", bag_dir.to_str().unwrap()]);
    for key in ["counts", "anyreader_counts"] {
        let counts: std::collections::BTreeMap<String, u64> = serde_json::from_value(theirs[key].clone()).unwrap();
        assert_eq!(counts, ours, "{key}");
    }
    let ds = load_dataset(&bag, ReadMode::Strict, false).unwrap();
    assert_eq!(theirs["first_reward"].as_f64().unwrap(), ds.episodes[0].rewards[0]);
    // Our RIHS01 hashes are rosbags' for every AERIS type.
    let meta = bag.metadata.unwrap();
    let rihs = &theirs["rihs01"];
    for t in &meta.rosbag2_bagfile_information.topics_with_message_count {
        if let Some(h) = rihs.get(&t.topic_metadata.type_name) {
            assert_eq!(h.as_str().unwrap(), t.topic_metadata.type_description_hash, "{}", t.topic_metadata.type_name);
        }
    }
    assert_eq!(
        rihs.as_object().unwrap().len(),
        7,
        "UavObservation, UavAction, WorldState, EpisodeSummary, EpisodeCommit, TrainerProgress, RecorderStatus"
    );
}

#[test]
fn our_reader_decodes_bags_that_rosbags_wrote_in_every_compression_mode_and_metadata_version() {
    // Metadata version 9 in every mode, and the older version 8 (QoS as a YAML string).
    for (mode, version) in [("none", "9"), ("file", "9"), ("message", "9"), ("none", "8")] {
        let dir = TempDir::new(&format!("rosbags-{mode}-{version}")).unwrap();
        let bag_dir = dir.path().join("bag");
        let written = python(&["write", bag_dir.to_str().unwrap(), mode, version]);
        let expected: Vec<Vec<f32>> = serde_json::from_value(written["written"].clone()).unwrap();
        let bag = Bag::open(&bag_dir).unwrap();
        let meta_version = bag.metadata.as_ref().map(|m| m.rosbag2_bagfile_information.version);
        assert_eq!(
            meta_version.map(|v| v.to_string()).as_deref(),
            Some(version),
            "metadata.yaml was read, not skipped"
        );
        let (msgs, report) = bag.read_all(ReadMode::Strict).unwrap();
        assert!(report.is_complete(), "{mode}: {}", report.describe());
        let actions: Vec<aeris_msgs::UavAction> = msgs.iter().map(|m| aeris_msgs::from_cdr(&m.data).unwrap()).collect();
        assert_eq!(actions.len(), 50, "{mode}");
        for (i, (a, want)) in actions.iter().zip(&expected).enumerate() {
            assert_eq!(a.slot as usize, i);
            assert_eq!(&a.action, want, "{mode} message {i}");
        }
        // The lone storage file reads the same without metadata.yaml.
        let lone = Bag::open(&bag.files[0]).unwrap();
        if mode != "message" {
            assert_eq!(lone.read_all(ReadMode::Strict).unwrap().0, msgs, "{mode} lone file");
        }
    }
}

/// Complete episodes the world finishes before the recorder is killed (about 16,000 messages).
const KILL_AFTER_EPISODES: usize = 10;

#[test]
fn a_recorder_killed_with_sigkill_loses_almost_nothing() {
    let _lock = fleet_lock();
    let dir = TempDir::new("sigkill").unwrap();
    let domain = unique_domain();
    let killed_dir = dir.path().join("killed");
    let reference_dir = dir.path().join("reference");
    let mut killed = spawn_recorder(domain, &killed_dir, &["--uavs", "3"], &dir.path().join("killed.log")).unwrap();
    let mut reference =
        spawn_recorder(domain, &reference_dir, &["--uavs", "3"], &dir.path().join("reference.log")).unwrap();
    let _actors = spawn_actors(domain, 0..3, &[], dir.path());
    let metrics = dir.path().join("metrics.jsonl");
    let args: Vec<String> = [
        "--uavs",
        "3",
        "--episodes",
        "200",
        "--seed",
        "2",
        "--timeout-ms",
        "5000",
        "--metrics",
        metrics.to_str().unwrap(),
    ]
    .iter()
    .map(|s| s.to_string())
    .chain(["--ros-args".into(), "-p".into(), "wait_for_recorder:=true".into()])
    .collect();
    let mut world = spawn_world(domain, &args, &dir.path().join("world.log")).unwrap();
    let started = Instant::now();
    // Kill after a fixed amount of traffic, not a fixed time: on a loaded machine the fleet runs slower.
    let episodes_done = || std::fs::read_to_string(&metrics).unwrap_or_default().lines().count();
    while episodes_done() < KILL_AFTER_EPISODES && started.elapsed() < Duration::from_secs(180) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let kill_ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64;
    Command::new("kill").args(["-KILL", &killed.id().to_string()]).status().unwrap();
    let _ = killed.wait_for(Duration::from_secs(5));
    std::thread::sleep(Duration::from_millis(500));
    world.kill();
    Command::new("kill").args(["-INT", &reference.id().to_string()]).status().unwrap();
    assert!(reference.wait_for(Duration::from_secs(10)).unwrap().success());
    assert!(!killed_dir.join("metadata.yaml").exists(), "a killed recorder never wrote its metadata");

    let (ref_msgs, _) = Bag::open(&reference_dir).unwrap().read_all(ReadMode::Strict).unwrap();
    let before_kill = ref_msgs.iter().filter(|m| m.log_time <= kill_ns).count();
    let bag = Bag::open(&killed_dir).unwrap();
    assert!(bag.read_all(ReadMode::Strict).is_err(), "the killed bag is not complete");
    let (salvaged, report) = bag.read_all(ReadMode::Salvage).unwrap();
    let ratio = salvaged.len().min(before_kill) as f64 / before_kill as f64;
    println!(
        "SIGKILL after {:.1} s: {} messages published before the kill (reference recorder), {} salvaged ({:.4}%): {}",
        started.elapsed().as_secs_f64() - 0.5,
        before_kill,
        salvaged.len(),
        100.0 * ratio,
        report.describe()
    );
    // Eight messages a slot (clock, state, three observations, three actions), 200 slots an episode.
    assert!(before_kill > KILL_AFTER_EPISODES * 1600, "the fleet ran long enough to measure ({before_kill})");
    // What the killed recorder had not flushed is lost: its open flush batch, and what DDS had handed to the
    // reference recorder but not yet to it (the two see the same stream a few messages apart).
    let lost = before_kill - salvaged.len().min(before_kill);
    assert!(lost <= 2 * RECORDER_FLUSH_EVERY, "lost {lost} messages ({:.4}% salvaged)", 100.0 * ratio);
    // What was salvaged is a prefix of the stream: states from slot 0 on, none missing.
    let ds = load_dataset(&bag, ReadMode::Salvage, true).unwrap();
    assert!(ds.report.duplicate_states == 0 && ds.episodes.iter().rev().skip(1).all(|e| e.complete));
}
