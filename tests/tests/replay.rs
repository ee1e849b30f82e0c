//! Bag replay and scene markers: record a live fleet (with `/world/markers`), play the bag with the player
//! node while a second recorder records it, and the second bag holds the same messages — payload bytes and
//! order — on every topic; PyPI rosbags decodes the markers with its own ROS 2 Jazzy types, the expected
//! number per slot; and `trainer capture` builds, from the replayed topics, the dataset the file gives.
//! The replay runs in another namespace (player, second recorder and capture all in `/replayed`), so the
//! bag of the root fleet drives that namespace's topics.

use aeris_bag::dataset::load_dataset;
use aeris_bag::reader::{Bag, ReadMode};
use aeris_sitl::*;
use std::collections::BTreeMap;
use std::process::Command;
use std::time::Duration;

#[test]
fn record_play_record_gives_the_same_messages_and_rosbags_reads_the_markers() {
    let _lock = fleet_lock();
    let dir = TempDir::new("replay").unwrap();
    let (first, second) = (dir.path().join("first"), dir.path().join("second"));
    let (episodes, horizon) = (2usize, 40usize);

    // 1. A live fleet, recorded with its markers.
    let domain = unique_domain();
    let mut recorder =
        spawn_recorder(domain, &first, &["--uavs", "3", "--markers"], &dir.path().join("rec1.log")).unwrap();
    let _actors = spawn_actors(domain, 0..3, ACTOR_RECORDED, dir.path());
    let args: Vec<String> = [
        "--uavs",
        "3",
        "--episodes",
        &episodes.to_string(),
        "--horizon",
        &horizon.to_string(),
        "--seed",
        "4",
        "--timeout-ms",
        "5000",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain(["--ros-args".into(), "-p".into(), "wait_for_recorder:=true".into()])
    .collect();
    let mut world = spawn_world(domain, &args, &dir.path().join("world.log")).unwrap();
    assert!(
        world.wait_for(Duration::from_secs(120)).unwrap().success(),
        "{}",
        std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default()
    );
    std::thread::sleep(Duration::from_millis(500));
    recorder.interrupt_and_wait(Duration::from_secs(20)).unwrap();
    let recorded = messages_by_topic(&first);
    let markers_per_slot = aeris_world::messages::markers_per_slot(3, 6, 3);
    assert_eq!(recorded["/world/markers"].len(), episodes * horizon, "one MarkerArray per slot");

    // 2. Play it into namespace /replayed on a fresh domain while a second recorder listens there.
    let domain = unique_domain();
    let in_ns = ["--ros-args", "-r", "__ns:=/replayed"];
    let recorder_args = [&["--uavs", "3", "--markers"][..], &in_ns].concat();
    let mut recorder = spawn_recorder(domain, &second, &recorder_args, &dir.path().join("rec2.log")).unwrap();
    // ... and the trainer builds its dataset from the same live topics.
    let third = dir.path().join("captured");
    let capture_log = dir.path().join("capture.log");
    let mut capture = spawn_node(
        "capture",
        "trainer",
        domain,
        &[
            &["capture", "--out", third.to_str().unwrap(), "--uavs", "3", "--episodes", &episodes.to_string()],
            &in_ns[..],
        ]
        .concat(),
        &capture_log,
    )
    .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let mut player = spawn_node(
        "player",
        "player",
        domain,
        &[&[first.to_str().unwrap(), "--delay-s", "2"][..], &in_ns].concat(),
        &dir.path().join("player.log"),
    )
    .unwrap();
    let played = player.wait_for(Duration::from_secs(120)).unwrap();
    assert!(played.success(), "{}", std::fs::read_to_string(dir.path().join("player.log")).unwrap_or_default());
    std::thread::sleep(Duration::from_millis(500));
    recorder.interrupt_and_wait(Duration::from_secs(20)).unwrap();
    assert!(
        capture.wait_for(Duration::from_secs(60)).unwrap().success(),
        "{}",
        std::fs::read_to_string(&capture_log).unwrap_or_default()
    );
    let replayed: BTreeMap<String, Vec<Vec<u8>>> = messages_by_topic(&second)
        .into_iter()
        .map(|(t, m)| (t.strip_prefix("/replayed").unwrap().to_string(), m))
        .collect();
    // The dataset built live equals the one read from the recorded file.
    let from_file = load_dataset(&Bag::open(&first).unwrap(), ReadMode::Strict, false).unwrap();
    assert_eq!(from_file.episodes.len(), episodes);
    let said = std::fs::read_to_string(&capture_log).unwrap();
    assert!(said.contains(&format!("dataset digest: {}", from_file.digest())), "capture: {said}");
    let captured = load_dataset(&Bag::open(&third).unwrap(), ReadMode::Strict, false).unwrap();
    assert_eq!(captured.episodes, from_file.episodes);
    assert_eq!(replayed.keys().collect::<Vec<_>>(), recorded.keys().collect::<Vec<_>>());
    for (topic, messages) in &recorded {
        assert_eq!(replayed[topic].len(), messages.len(), "{topic}: message count");
        assert!(replayed[topic] == *messages, "{topic}: payload bytes or order differ");
    }

    // 3. An independent reader decodes the markers with ROS 2 Jazzy's own types.
    let py = venv_python();
    let out = Command::new(py)
        .arg(workspace_root().join("tests/python/rosbags_peer.py"))
        .args(["markers", first.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let theirs: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let per_message: Vec<usize> = serde_json::from_value(theirs["per_message"].clone()).unwrap();
    assert_eq!(per_message.len(), episodes * horizon);
    assert!(per_message.iter().all(|&n| n == markers_per_slot), "{per_message:?}");
    let per_ns: BTreeMap<String, usize> = serde_json::from_value(theirs["per_namespace_type"].clone()).unwrap();
    let slots = episodes * horizon;
    // SPHERE 2, CYLINDER 3, CUBE 1, LINE_LIST 5, ARROW 0.
    let expected: BTreeMap<String, usize> = [
        ("uavs:2", 3 * slots),
        ("users:3", 6 * slots),
        ("targets:1", 3 * slots),
        ("association:5", slots),
        ("beams:0", 6 * slots),
        ("safety:2", 3 * slots),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    assert_eq!(per_ns, expected);
    let meta = Bag::open(&first).unwrap().metadata.unwrap();
    let stored = meta
        .rosbag2_bagfile_information
        .topics_with_message_count
        .iter()
        .find(|t| t.topic_metadata.name == "/world/markers")
        .unwrap();
    assert_eq!(
        theirs["jazzy_hash"].as_str().unwrap(),
        stored.topic_metadata.type_description_hash,
        "the bag's type hash is Jazzy's"
    );
}

/// The sample bag, recorded before `/world/state` had its last two fields, plays: its states go out in
/// today's layout, and a recorder's bag of the replay gives the sample bag's dataset.
#[test]
fn a_bag_of_an_older_state_layout_plays_in_todays() {
    let _lock = fleet_lock();
    let dir = TempDir::new("replay_old").unwrap();
    let sample = workspace_root().join("bags/sample_heuristic_m3");
    let replayed = play_into_recorder(&sample, dir.path());
    let original = load_dataset(&Bag::open(&sample).unwrap(), ReadMode::Strict, false).unwrap();
    let again = load_dataset(&Bag::open(&replayed).unwrap(), ReadMode::Strict, false).unwrap();
    assert_eq!(again.episodes, original.episodes);
    assert_eq!(again.digest(), original.digest());
}
