//! Node failover: the world killed mid-episode and restarted with `--resume` continues from its last
//! completed episode, the actors start the interrupted episode over with it, and the bag's dataset holds
//! every episode exactly once, equal to the in-process run.

use aeris_bag::dataset::load_dataset;
use aeris_bag::reader::{Bag, ReadMode};
use aeris_sitl::*;
use isac::{HeuristicPolicy, Policy, WorldConfig};
use std::path::Path;
use std::time::{Duration, Instant};

/// A recorded 3-UAV world's arguments: a generous deadline (no fallbacks, so a run is comparable bit for
/// bit) and 60 slots/s, so an episode lasts about a second and a fault lands inside one.
fn world_args(episodes: u64, seed: u64, horizon: usize, metrics: &Path, resume: bool) -> Vec<String> {
    let mut a: Vec<String> = ["--uavs", "3", "--episodes", &episodes.to_string(), "--seed", &seed.to_string()]
        .into_iter()
        .chain(["--horizon", &horizon.to_string(), "--timeout-ms", "10000", "--real-time-factor", "60"])
        .chain(["--metrics", metrics.to_str().unwrap()])
        .map(String::from)
        .collect();
    if resume {
        a.push("--resume".into());
    }
    a.extend(["--ros-args", "-p", "wait_for_recorder:=true"].map(String::from));
    a
}

/// Episodes the metrics file records as done.
fn metrics_lines(metrics: &Path) -> usize {
    std::fs::read_to_string(metrics).unwrap_or_default().lines().count()
}

/// Waits (at most 90 s) until the metrics file records `n` episodes.
fn wait_for_metrics_lines(metrics: &Path, n: usize) {
    let started = Instant::now();
    while metrics_lines(metrics) < n && started.elapsed() < Duration::from_secs(90) {
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_killed_world_resumes_from_its_last_completed_episode_without_losing_or_duplicating_one() {
    let _lock = fleet_lock();
    let dir = TempDir::new("failover").unwrap();
    let domain = unique_domain();
    let (episodes, horizon, seed) = (4u64, 60usize, 31u64);
    let bag = dir.path().join("bag");
    let mut recorder = spawn_recorder(domain, &bag, &["--uavs", "3"], &dir.path().join("recorder.log")).unwrap();
    let _actors = spawn_actors(domain, 0..3, ACTOR_RECORDED, dir.path());
    let metrics = dir.path().join("metrics.jsonl");
    let args = |resume: bool| world_args(episodes, seed, horizon, &metrics, resume);
    let mut world = spawn_world(domain, &args(false), &dir.path().join("world1.log")).unwrap();
    let lines = || metrics_lines(&metrics);
    wait_for_metrics_lines(&metrics, 2);
    assert_eq!(
        lines(),
        2,
        "two episodes before the crash: {}",
        std::fs::read_to_string(dir.path().join("world1.log")).unwrap_or_default()
    );
    std::thread::sleep(Duration::from_millis(400)); // into episode 2
    world.kill();
    let killed_at = Instant::now();
    let done_before = lines();

    let mut world = spawn_world(domain, &args(true), &dir.path().join("world2.log")).unwrap();
    let status = world.wait_for(Duration::from_secs(120)).unwrap();
    let log = std::fs::read_to_string(dir.path().join("world2.log")).unwrap_or_default();
    assert!(status.success(), "restarted world failed: {log}");
    let restart_seconds = killed_at.elapsed().as_secs_f64();
    assert!(log.contains(&format!("resuming at episode {done_before}")), "{log}");
    std::thread::sleep(Duration::from_millis(500));
    recorder.interrupt_and_wait(Duration::from_secs(20)).unwrap();

    let cfg = WorldConfig { num_uavs: 3, horizon, ..Default::default() };
    let reference = in_process(&cfg, seed, episodes, &|_| Box::new(HeuristicPolicy::new(&cfg)) as Box<dyn Policy>);
    let reports = read_reports(&metrics).unwrap();
    assert_eq!(reports, reference, "the metrics file: every episode once, as in-process\n{log}");

    let dataset = load_dataset(&Bag::open(&bag).unwrap(), ReadMode::Salvage, false).unwrap();
    let ids: Vec<u32> = dataset.episodes.iter().map(|e| e.episode).collect();
    println!(
        "killed in episode {done_before} after {done_before} completed; restarted world finished the remaining {} \
            episodes {restart_seconds:.1} s later; bag: episodes {ids:?}, {} replayed by the restarted world (cut-off copy dropped), {} incomplete, slots {}",
        episodes - done_before as u64,
        dataset.report.restarted_episodes,
        dataset.report.incomplete.len(),
        dataset.episodes.iter().map(|e| e.len()).sum::<usize>()
    );
    assert_eq!(ids, (0..episodes as u32).collect::<Vec<_>>(), "each episode once in the bag's dataset");
    assert_eq!(dataset.report.restarted_episodes, 1, "the interrupted episode was replayed");
    assert!(dataset.episodes.iter().all(|e| e.complete && e.len() == horizon));
    for (e, r) in dataset.episodes.iter().zip(&reference) {
        assert!(
            (e.episode_return() - r.episode_return).abs() < 1e-9,
            "episode {}: {} vs {}",
            e.episode,
            e.episode_return(),
            r.episode_return
        );
    }
}

#[test]
fn a_world_writes_an_episode_as_done_only_once_the_recorder_holds_it() {
    // A standby world skips what the metrics file calls done, so a line written before the recorder had
    // the episode's samples would lose them if the world died right after it.
    let _lock = fleet_lock();
    let dir = TempDir::new("commit").unwrap();
    let domain = unique_domain();
    let bag = dir.path().join("bag");
    let mut recorder = spawn_recorder(domain, &bag, &["--uavs", "3"], &dir.path().join("recorder.log")).unwrap();
    let _actors = spawn_actors(domain, 0..3, ACTOR_RECORDED, dir.path());
    let metrics = dir.path().join("metrics.jsonl");
    let mut world =
        spawn_world(domain, &world_args(3, 32, 60, &metrics, false), &dir.path().join("world.log")).unwrap();
    let lines = || metrics_lines(&metrics);
    wait_for_metrics_lines(&metrics, 1);
    assert_eq!(lines(), 1, "the first episode is done");
    recorder.signal(libc::SIGSTOP);
    // Two episodes' worth of flying (a second each): the world finishes the one under way and waits.
    std::thread::sleep(Duration::from_millis(2500));
    let while_stopped = lines();
    recorder.signal(libc::SIGCONT);
    let status = world.wait_for(Duration::from_secs(120)).unwrap();
    let log = std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default();
    assert!(status.success(), "world failed: {log}");
    assert_eq!(while_stopped, 1, "no episode was written as done while the recorder could not take it\n{log}");
    assert_eq!(lines(), 3);
    recorder.interrupt_and_wait(Duration::from_secs(20)).unwrap();
    let dataset = load_dataset(&Bag::open(&bag).unwrap(), ReadMode::Strict, false).unwrap();
    let ids: Vec<u32> = dataset.episodes.iter().map(|e| e.episode).collect();
    assert_eq!(ids, vec![0, 1, 2], "every episode in the bag");
}
