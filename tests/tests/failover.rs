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

#[test]
fn an_episode_flown_again_after_a_kill_during_its_commit_is_read_as_the_attempt_the_world_counts() {
    // The world flies episode 1 to its last slot while the recorder is stopped, so it waits to commit it;
    // it is killed there. The standby flies episode 1 again, and its noisy actors (the noise stream goes
    // on) take other actions, so the bag may hold two whole copies that differ. The dataset must equal
    // what the worlds' metrics count, episode by episode and slot by slot.
    let _lock = fleet_lock();
    let dir = TempDir::new("commit-kill").unwrap();
    let domain = unique_domain();
    let (episodes, horizon, seed) = (3u64, 60usize, 33u64);
    let bag = dir.path().join("bag");
    let mut recorder = spawn_recorder(domain, &bag, &["--uavs", "3"], &dir.path().join("recorder.log")).unwrap();
    let noisy = ["--ros-args", "-p", "wait_for_recorder:=true", "-p", "action_noise_std:=0.2", "--"];
    let _actors = spawn_actors(domain, 0..3, &noisy, dir.path());
    let metrics = dir.path().join("metrics.jsonl");
    let args = |resume: bool| world_args(episodes, seed, horizon, &metrics, resume);
    let mut world = spawn_world(domain, &args(false), &dir.path().join("world1.log")).unwrap();
    wait_for_metrics_lines(&metrics, 1);
    recorder.signal(libc::SIGSTOP);
    // Episode 1 takes a second at 60 slots a second; then the world waits for the stopped recorder.
    std::thread::sleep(Duration::from_millis(2500));
    assert_eq!(metrics_lines(&metrics), 1, "episode 1 is not committed while the recorder is stopped");
    world.kill();
    recorder.signal(libc::SIGCONT);
    std::thread::sleep(Duration::from_millis(500));
    let mut standby = spawn_world(domain, &args(true), &dir.path().join("world2.log")).unwrap();
    let status = standby.wait_for(Duration::from_secs(120)).unwrap();
    let log = std::fs::read_to_string(dir.path().join("world2.log")).unwrap_or_default();
    assert!(status.success() && log.contains("resuming at episode 1"), "standby: {log}");
    std::thread::sleep(Duration::from_millis(500));
    recorder.interrupt_and_wait(Duration::from_secs(20)).unwrap();

    let reports = read_reports(&metrics).unwrap();
    let dataset = load_dataset(&Bag::open(&bag).unwrap(), ReadMode::Salvage, false).unwrap();
    let r = &dataset.report;
    println!(
        "bag: {} episodes, {} flown more than once, {} attempts dropped {:?}, {} commits, {} duplicate states",
        dataset.episodes.len(),
        r.restarted_episodes,
        r.dropped_attempts.len(),
        r.dropped_attempts,
        r.commits,
        r.duplicate_states
    );
    assert_eq!(dataset.episodes.iter().map(|e| e.episode as u64).collect::<Vec<_>>(), [0, 1, 2]);
    assert_eq!(r.restarted_episodes, 1, "episode 1 was flown by both worlds");
    for (e, report) in dataset.episodes.iter().zip(&reports) {
        assert_eq!((e.len(), e.episode_return()), (report.slots, report.episode_return), "episode {}", e.episode);
    }
}
