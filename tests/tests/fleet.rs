//! Software-in-the-loop tests: the world node and one actor node per UAV as separate processes over real
//! DDS, each test on its own ROS_DOMAIN_ID, children killed when a test ends.

use aeris_sitl::*;
use isac::{HeuristicPolicy, Policy, WorldConfig};
use std::time::{Duration, Instant};

fn heuristic(cfg: &WorldConfig) -> impl Fn(usize) -> Box<dyn Policy> + '_ {
    move |_| Box::new(HeuristicPolicy::new(cfg))
}

fn world_args(
    uavs: usize,
    episodes: u64,
    seed: u64,
    horizon: usize,
    timeout_ms: u64,
    metrics: &std::path::Path,
) -> Vec<String> {
    [
        "--uavs",
        &uavs.to_string(),
        "--episodes",
        &episodes.to_string(),
        "--seed",
        &seed.to_string(),
        "--horizon",
        &horizon.to_string(),
        "--timeout-ms",
        &timeout_ms.to_string(),
        "--metrics",
        metrics.to_str().unwrap(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// Runs a whole fleet of heuristic actors and checks it against the in-process run, bit for bit.
fn fleet_matches_in_process(uavs: usize, episodes: u64, seed: u64, horizon: usize) {
    fleet_matches_in_process_on(uavs, episodes, seed, horizon, None);
}

/// The same, with users and targets on the roads of `road_scene` when given.
fn fleet_matches_in_process_on(uavs: usize, episodes: u64, seed: u64, horizon: usize, road_scene: Option<&str>) {
    let _lock = fleet_lock();
    let dir = TempDir::new(&format!("fleet{uavs}")).unwrap();
    let domain = unique_domain();
    let _actors = spawn_actors(domain, 0..uavs, &[], dir.path());
    let metrics = dir.path().join("metrics.jsonl");
    let mut args = world_args(uavs, episodes, seed, horizon, 10_000, &metrics);
    let mut cfg = WorldConfig { num_uavs: uavs, horizon, ..Default::default() };
    if let Some(scene) = road_scene {
        cfg.mobility = isac::Mobility::Road;
        cfg.road_scene = Some(workspace_root().join("launch_scripts/scenes").join(scene));
        let file = dir.path().join("world.yaml");
        std::fs::write(&file, serde_yaml::to_string(&cfg).unwrap()).unwrap();
        args.extend(["--config".to_string(), file.display().to_string()]);
    }
    // A generous deadline: on a loaded 2-core machine a fallback would break the bit-for-bit comparison.
    let mut world = spawn_world(domain, &args, &dir.path().join("world.log")).unwrap();
    let status = world.wait_for(Duration::from_secs(180)).unwrap();
    let log = std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default();
    assert!(status.success(), "world failed: {log}");
    let over_dds = read_reports(&metrics).unwrap();
    let reference = in_process(&cfg, seed, episodes, &heuristic(&cfg));
    println!("{}", isac::format_table(&over_dds));
    assert_eq!(over_dds, reference, "fleet over DDS differs from the in-process run\n{log}");
}

#[test]
fn three_uavs_over_dds_equal_the_in_process_run() {
    fleet_matches_in_process(3, 2, 11, 200);
}

#[test]
fn a_fleet_on_an_osm_road_scene_over_dds_equals_the_in_process_run() {
    fleet_matches_in_process_on(3, 1, 13, 120, Some("kotka_corridor.yaml"));
}

#[test]
fn the_local_beam_optimizer_over_dds_equals_the_in_process_run() {
    // The deployable reference controller: each actor node optimizes its own beams from its own
    // observation, exactly as `isac::LocalBeams` does in-process.
    let _lock = fleet_lock();
    let dir = TempDir::new("local-beams").unwrap();
    let domain = unique_domain();
    let _actors = spawn_actors(domain, 0..3, &["--policy", "local-beams:heuristic"], dir.path());
    let metrics = dir.path().join("metrics.jsonl");
    let (seed, horizon) = (21, 60);
    let mut world =
        spawn_world(domain, &world_args(3, 1, seed, horizon, 10_000, &metrics), &dir.path().join("world.log")).unwrap();
    let status = world.wait_for(Duration::from_secs(180)).unwrap();
    let log = std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default();
    assert!(status.success(), "world failed: {log}");
    let cfg = WorldConfig { horizon, ..Default::default() };
    let local = |_| -> Box<dyn Policy> {
        Box::new(
            isac::LocalBeams::new(Box::new(HeuristicPolicy::new(&cfg)), &cfg, isac::BeamSearch::default()).unwrap(),
        )
    };
    let over_dds = read_reports(&metrics).unwrap();
    assert_eq!(over_dds, in_process(&cfg, seed, 1, &local), "local beams over DDS differ from in-process\n{log}");
    let plain = in_process(&cfg, seed, 1, &heuristic(&cfg));
    println!("heuristic {:.2}, with local beams {:.2}", plain[0].episode_return, over_dds[0].episode_return);
}

#[test]
fn six_uavs_over_dds_equal_the_in_process_run() {
    fleet_matches_in_process(6, 1, 12, 120);
}

/// A 3-UAV fleet flying `episodes` episodes of 100 slots at 100 slots per second (so a fault lands
/// mid-episode), returned once its first slot is under way: on a loaded machine start-up and discovery
/// take seconds, and a fault before the run starts would cost no slot.
struct FaultFleet {
    dir: TempDir,
    domain: u16,
    actors: Vec<ChildGuard>,
    world: ChildGuard,
}

impl FaultFleet {
    fn start(name: &str, seed: u64) -> Self {
        let dir = TempDir::new(name).unwrap();
        let domain = unique_domain();
        let actors = spawn_actors(domain, 0..3, &[], dir.path());
        let mut args = world_args(3, 4, seed, 100, 150, &dir.path().join("metrics.jsonl"));
        args.extend(["--real-time-factor".to_string(), "100".to_string()]);
        let world = spawn_world(domain, &args, &dir.path().join("world.log")).unwrap();
        wait_for_line(&dir.path().join("world.log"), "running episodes", Duration::from_secs(60)).unwrap();
        std::thread::sleep(Duration::from_millis(300));
        FaultFleet { dir, domain, actors, world }
    }

    /// Waits for the world; returns its episode reports (every one of the four completed) and its log.
    fn finish(mut self) -> (Vec<isac::EpisodeReport>, String, TempDir) {
        let status = self.world.wait_for(Duration::from_secs(120)).unwrap();
        let log = std::fs::read_to_string(self.dir.path().join("world.log")).unwrap_or_default();
        assert!(status.success(), "world failed: {log}");
        let reports = read_reports(&self.dir.path().join("metrics.jsonl")).unwrap();
        println!("{}", isac::format_table(&reports));
        assert_eq!(reports.len(), 4, "every episode completes");
        (reports, log, self.dir)
    }
}

#[test]
fn a_killed_actor_falls_back_and_rejoins_when_restarted() {
    let _lock = fleet_lock();
    let mut fleet = FaultFleet::start("kill", 5);
    fleet.actors[1].kill();
    std::thread::sleep(Duration::from_millis(900));
    let restarted = fleet.dir.path().join("actor1-restarted.log");
    fleet.actors[1] = spawn_actor(fleet.domain, 1, &[], &restarted).unwrap();
    let (reports, log, _dir) = fleet.finish();
    let timeouts: u64 = reports.iter().map(|r| r.fallback_timeout).sum();
    assert!(timeouts >= 3, "the dead actor's slots are counted as fallbacks ({timeouts})\n{log}");
    assert!(reports.iter().all(|r| r.slots == 100));
    let last = reports.last().unwrap();
    assert_eq!(last.fallback_timeout, 0, "the restarted actor acts again in the last episode\n{log}");
    println!("fallbacks while the actor was down: {timeouts}");
}

#[test]
fn a_stopped_and_continued_actor_acts_again() {
    // SIGSTOP then SIGCONT (an operator's Ctrl-Z and fg): Linux fails the DDS event loops' epoll_wait
    // with EINTR on resume; unpatched RustDDS ended both loops there and the actor never spoke again.
    let _lock = fleet_lock();
    let fleet = FaultFleet::start("stop", 6);
    fleet.actors[1].signal(libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(800));
    fleet.actors[1].signal(libc::SIGCONT);
    let (reports, log, dir) = fleet.finish();
    let timeouts: u64 = reports.iter().map(|r| r.fallback_timeout).sum();
    assert!(timeouts >= 3, "the stopped actor's slots are counted as fallbacks ({timeouts})\n{log}");
    let actor_log = std::fs::read_to_string(dir.path().join("actor1.log")).unwrap_or_default();
    assert_eq!(reports.last().unwrap().fallback_timeout, 0, "the continued actor acts again\n{log}\n{actor_log}");
    assert!(!actor_log.contains("poll failed"), "its DDS event loop survived the stop\n{actor_log}");
    println!("fallbacks while the actor was stopped: {timeouts}");
}

/// A reliable reader that stops acknowledging holds its writers' send window (8,192 samples): in one soak
/// a reader of actor 0's actions acknowledged nothing, and after 8,192 slots every write of that actor
/// failed for an hour. RustDDS (patched) sets such a reader aside once it holds three quarters of the
/// window and has acknowledged nothing while its writer wrote 1,024 more samples: counted in samples, so
/// the rule holds at any slot rate (a rule of 2 s of silence let a fleet faster than 4,096 slots a second
/// fill the window first, and writes waited). A recorder stopped with SIGSTOP is such a reader: here it
/// stays stopped for 40,000 slots, five times the window, with the world paced at `slots_per_s` (`None`:
/// as fast as the machine goes).
fn a_stopped_recorder_is_set_aside_without_a_wait(slots_per_s: Option<u32>) {
    let _lock = fleet_lock();
    let dir = TempDir::new("stuck-reader").unwrap();
    let domain = unique_domain();
    let bag = dir.path().join("bag");
    let recorder_log = dir.path().join("recorder.log");
    let mut recorder = spawn_recorder(domain, &bag, &["--uavs", "1"], &recorder_log).unwrap();
    let _actors = spawn_actors(domain, 0..1, &[], dir.path());
    let metrics = dir.path().join("metrics.jsonl");
    let world_log = dir.path().join("world.log");
    let mut args = world_args(1, 200, 5, 200, 1_000, &metrics);
    if let Some(rate) = slots_per_s {
        args.extend(["--real-time-factor".to_string(), rate.to_string()]);
    }
    let mut world = spawn_world(domain, &args, &world_log).unwrap();
    let started = Instant::now();
    while read_reports(&metrics).map_or(0, |r| r.len()) < 1 && started.elapsed() < Duration::from_secs(60) {
        std::thread::sleep(Duration::from_millis(20));
    }
    // The recorder has matched every writer by the end of the first episode; one more second to be sure.
    std::thread::sleep(Duration::from_secs(1));
    recorder.signal(libc::SIGSTOP);
    let stopped_at = Instant::now();
    let status = world.wait_for(Duration::from_secs(240));
    let flew_s = stopped_at.elapsed().as_secs_f64();
    recorder.signal(libc::SIGCONT);
    let log = std::fs::read_to_string(&world_log).unwrap_or_default();
    let actor_log = std::fs::read_to_string(dir.path().join("actor0.log")).unwrap_or_default();
    let status = status.unwrap_or_else(|e| panic!("the fleet stalled behind the stopped recorder: {e}\n{log}"));
    assert!(status.success(), "world failed ({status})\n{log}");
    let reports = read_reports(&metrics).unwrap();
    assert_eq!(reports.len(), 200, "every episode flown\n{log}");
    let fallbacks: u64 = reports.iter().map(|r| r.fallback_timeout + r.fallback_malformed).sum();
    let timed_out = |text: &str| text.matches("Write timed out").count();
    println!(
        "paced at {slots_per_s:?} slots/s: 39,800 slots in {flew_s:.1} s ({:.0} a second) with the recorder \
         stopped; {fallbacks} fallbacks; writes timed out: world {}, actor {}",
        39_800.0 / flew_s,
        timed_out(&log),
        timed_out(&actor_log)
    );
    let set_aside = |text: &str| text.matches(READER_SET_ASIDE).count();
    assert!(set_aside(&log) >= 1, "the world's writers set the stopped recorder aside\n{log}");
    assert!(set_aside(&actor_log) >= 1, "so does the actor's action writer\n{actor_log}");
    // Set aside with a quarter of the window still free, whatever the rate: no write waits. Unpatched,
    // this run had 461 timed-out writes and 36 fallbacks over 59 s, until the stopped participant's
    // discovery lease ran out (which a live but silent reader never reaches).
    assert_eq!(timed_out(&log) + timed_out(&actor_log), 0, "no write waited on the stopped recorder\n{log}");
    assert_eq!(fallbacks, 0, "no slot fell back\n{log}");
    // Continued, the recorder still finishes a bag that reads.
    recorder.interrupt_and_wait(Duration::from_secs(60)).unwrap();
    println!("the bag holds {} of 40,000 slots", bag_slots(&bag).unwrap());
}

#[test]
fn a_recorder_stopped_for_good_does_not_stop_a_fleet_paced_at_2000_slots_a_second() {
    a_stopped_recorder_is_set_aside_without_a_wait(Some(2_000));
}

#[test]
fn a_recorder_stopped_for_good_does_not_stop_a_fleet_paced_at_5000_slots_a_second() {
    a_stopped_recorder_is_set_aside_without_a_wait(Some(5_000));
}

#[test]
fn a_recorder_stopped_for_good_does_not_stop_an_unpaced_fleet() {
    a_stopped_recorder_is_set_aside_without_a_wait(None);
}

#[test]
fn the_world_streams_its_slot_latencies_instead_of_keeping_them() {
    // A world that flies for hours must not keep a number per slot: its latency file holds every finished
    // episode's slots while it still runs (the soak found a world that kept them all until the end).
    let _lock = fleet_lock();
    let dir = TempDir::new("latency").unwrap();
    let domain = unique_domain();
    let _actors = spawn_actors(domain, 0..3, &[], dir.path());
    let metrics = dir.path().join("metrics.jsonl");
    let latency = dir.path().join("latency_us.txt");
    let mut args = world_args(3, 3, 8, 100, 10_000, &metrics);
    // 50 slots a second: after the first episode two more take 4 s.
    args.extend(["--real-time-factor", "50", "--ros-args", "-p"].map(String::from));
    args.push(format!("latency_out:={}", latency.display()));
    let mut world = spawn_world(domain, &args, &dir.path().join("world.log")).unwrap();
    let started = Instant::now();
    while read_reports(&metrics).map_or(0, |r| r.len()) < 1 && started.elapsed() < Duration::from_secs(90) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let during = read_latencies_us(&latency).map_or(0, |l| l.len());
    let running = world.try_wait().unwrap().is_none();
    let status = world.wait_for(Duration::from_secs(120)).unwrap();
    let log = std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default();
    assert!(status.success(), "world failed: {log}");
    assert!(running, "the world was still flying when its file was read\n{log}");
    assert!(during >= 100, "after the first episode the file holds its 100 slots, not {during}\n{log}");
    assert_eq!(read_latencies_us(&latency).unwrap().len(), 300, "every slot once at the end");
}

fn run_with_rogue(real_actor0: bool, mode: rogue::Mode) -> (Vec<isac::EpisodeReport>, usize, String) {
    let _lock = fleet_lock();
    let dir = TempDir::new("rogue").unwrap();
    let domain = unique_domain();
    let first = if real_actor0 { 0 } else { 1 };
    let _actors = spawn_actors(domain, first..3, &[], dir.path());
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let rogue = {
        let stop = stop.clone();
        std::thread::spawn(move || rogue::run(domain, stop, mode))
    };
    let metrics = dir.path().join("metrics.jsonl");
    let timeout = if real_actor0 { 10_000 } else { 100 };
    let mut world =
        spawn_world(domain, &world_args(3, 1, 21, 80, timeout, &metrics), &dir.path().join("world.log")).unwrap();
    let status = world.wait_for(Duration::from_secs(120)).unwrap();
    stop.store(true, std::sync::atomic::Ordering::SeqCst);
    let sent = rogue.join().unwrap();
    let log = std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default();
    assert!(status.success(), "world failed: {log}");
    (read_reports(&metrics).unwrap(), sent, log)
}

#[test]
fn garbage_and_nan_actions_from_a_rogue_are_rejected_and_counted() {
    // The rogue is UAV 0's only voice: every slot falls back, each for the reason of what it sent.
    let (reports, sent, log) = run_with_rogue(false, rogue::Mode::Garbage);
    let r = &reports[0];
    println!("{}", isac::format_table(&reports));
    println!(
        "rogue sent {sent}; fallbacks: non-finite {}, malformed {}, timeout {}; rejected: non-finite {}, malformed {}",
        r.fallback_non_finite, r.fallback_malformed, r.fallback_timeout, r.rejected_non_finite, r.rejected_malformed
    );
    assert_eq!(r.slots, 80);
    assert_eq!(
        r.fallback_non_finite + r.fallback_malformed + r.fallback_timeout,
        80,
        "UAV 0 fell back every slot\n{log}"
    );
    assert!(r.fallback_non_finite >= 10 && r.fallback_malformed >= 20, "{r:?}\n{log}");
    assert!(r.rejected_non_finite >= 10 && r.rejected_malformed >= 20, "{r:?}");
    assert!(log.contains("rejected action") || log.contains("undecodable"), "the world logs what it rejected\n{log}");
}

#[test]
fn a_rogue_beside_the_real_actor_changes_nothing() {
    // With UAV 0's real actor present, the rogue's bad messages are rejected and its valid action is used:
    // the episode is exactly the in-process one.
    let (reports, sent, log) = run_with_rogue(true, rogue::Mode::Garbage);
    let cfg = WorldConfig { num_uavs: 3, horizon: 80, ..Default::default() };
    let reference = in_process(&cfg, 21, 1, &heuristic(&cfg));
    let r = &reports[0];
    println!(
        "rogue sent {sent}; rejected non-finite {}, malformed {}, impostor {}",
        r.rejected_non_finite, r.rejected_malformed, r.rejected_impostor
    );
    assert!(sent >= 40, "the rogue took part ({sent} messages)");
    assert!(r.rejected_non_finite + r.rejected_malformed + r.rejected_impostor > 0, "{r:?}");
    assert_eq!(strip_rejections(r.clone()), strip_rejections(reference[0].clone()), "{log}");
}

fn strip_rejections(mut r: isac::EpisodeReport) -> isac::EpisodeReport {
    r.rejected_malformed = 0;
    r.rejected_non_finite = 0;
    r.rejected_impostor = 0;
    r.stale_actions = 0;
    r
}

#[test]
fn an_impostor_cannot_steer_a_uav_and_is_counted() {
    // Security off: a second process publishes well-formed actions for UAV 0 for slots 5 to 74 of 80,
    // beside the real actor. The world takes UAV 0's actions only from the publisher registered for it,
    // so the episode is exactly the in-process one, and every impostor message is counted and logged.
    let (reports, sent, log) = run_with_rogue(true, rogue::Mode::ValidBetween { first: 5, last: 74 });
    let cfg = WorldConfig { num_uavs: 3, horizon: 80, ..Default::default() };
    let reference = in_process(&cfg, 21, 1, &heuristic(&cfg));
    let r = &reports[0];
    println!(
        "impostor sent {sent} valid actions for UAV 0; accepted 0 by the world (episode equals the in-process \
        run), rejected as impostor {}",
        r.rejected_impostor
    );
    assert!(sent >= 40, "the impostor took part ({sent} messages)");
    // Every message is counted, whatever slot it names: the impostor stops five slots before the world
    // does, so none can still be in flight when it exits (CI once saw 3 of the final slots' answers land
    // after the world had finished when the impostor answered up to the last slot).
    assert_eq!(r.rejected_impostor, sent as u64, "every impostor message is rejected and counted");
    assert_eq!(r.fallback_timeout + r.fallback_malformed + r.fallback_non_finite, 0);
    assert!(log.contains("impostor on /uav0/action"), "the world reports the impostor\n{log}");
    assert_eq!(strip_rejections(r.clone()), strip_rejections(reference[0].clone()), "{log}");
}

#[test]
fn cyclone_dds_peer_reads_observations_acts_for_a_uav_and_sees_the_nodes() {
    let python = venv_python();
    assert!(python.exists(), "run launch_scripts/setup.sh first: {} is missing", python.display());
    let _lock = fleet_lock();
    let dir = TempDir::new("cyclone").unwrap();
    let domain = unique_domain();
    let horizon = 60;
    let _actors = spawn_actors(domain, 1..3, &[], dir.path());
    let peer_out = dir.path().join("peer.json");
    let mut peer = ChildGuard::spawn(
        "cyclone_peer",
        std::process::Command::new(&python)
            .arg(workspace_root().join("tests/python/cyclone_peer.py"))
            .args(["--domain", &domain.to_string(), "--uav", "0", "--slots", &horizon.to_string(), "--timeout", "90"])
            .stdout(std::fs::File::create(&peer_out).unwrap())
            .stderr(std::fs::File::create(dir.path().join("peer.log")).unwrap()),
    )
    .unwrap();
    let metrics = dir.path().join("metrics.jsonl");
    let mut world =
        spawn_world(domain, &world_args(3, 1, 31, horizon, 10_000, &metrics), &dir.path().join("world.log")).unwrap();
    let status = world.wait_for(Duration::from_secs(120)).unwrap();
    let log = std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default();
    assert!(status.success(), "world failed: {log}");
    let peer_status = peer.wait_for(Duration::from_secs(60)).unwrap();
    let peer_text = std::fs::read_to_string(&peer_out).unwrap();
    let peer_log = std::fs::read_to_string(dir.path().join("peer.log")).unwrap_or_default();
    assert!(peer_status.success(), "cyclone peer failed: {peer_text}\n{peer_log}");
    let peer: serde_json::Value = serde_json::from_str(peer_text.trim()).unwrap();
    println!("cyclone peer: {peer}");
    assert_eq!(peer["answered"], horizon);
    assert_eq!(peer["features"], 35);
    assert_eq!(peer["first"]["uav_id"], 0);
    let nodes: Vec<String> = serde_json::from_value(peer["nodes"].clone()).unwrap();
    for expected in ["/world", "/uav1/actor", "/uav2/actor"] {
        assert!(nodes.iter().any(|n| n == expected), "{expected} not in ros_discovery_info: {nodes:?}");
    }
    // The Cyclone peer's hover actions were accepted in place of an actor: no fallback for UAV 0, and the
    // episode equals the in-process run with a hovering UAV 0.
    let reports = read_reports(&metrics).unwrap();
    assert_eq!(
        reports[0].fallback_timeout + reports[0].fallback_malformed + reports[0].fallback_non_finite,
        0,
        "{log}"
    );
    struct Hover;
    impl Policy for Hover {
        fn name(&self) -> &str {
            "hover"
        }
        fn reset(&mut self) {}
        fn act(&mut self, _: &[f32]) -> Result<isac::Action, isac::PolicyError> {
            Ok([0.0; 6])
        }
    }
    let cfg = WorldConfig { num_uavs: 3, horizon, ..Default::default() };
    let reference =
        in_process(&cfg, 31, 1, &|u| if u == 0 { Box::new(Hover) } else { Box::new(HeuristicPolicy::new(&cfg)) });
    assert_eq!(reports, reference);
}

#[test]
fn sigint_stops_every_node_cleanly() {
    let _lock = fleet_lock();
    let dir = TempDir::new("sigint").unwrap();
    let domain = unique_domain();
    let mut actors = spawn_actors(domain, 0..2, &[], dir.path());
    let metrics = dir.path().join("metrics.jsonl");
    let mut args = world_args(2, 50, 1, 100, 1000, &metrics);
    args.extend(["--real-time-factor".to_string(), "100".to_string()]);
    let mut world = spawn_world(domain, &args, &dir.path().join("world.log")).unwrap();
    std::thread::sleep(Duration::from_millis(2500));
    for child in std::iter::once(&world).chain(actors.iter()) {
        let ok = std::process::Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
        assert!(ok.success());
    }
    let status = world.wait_for(Duration::from_secs(5)).unwrap();
    assert!(status.success(), "world exits 0 on SIGINT: {status}");
    for a in actors.iter_mut() {
        assert!(a.wait_for(Duration::from_secs(5)).unwrap().success(), "{} exits 0 on SIGINT", a.name);
    }
    let log = std::fs::read_to_string(dir.path().join("world.log")).unwrap();
    assert!(log.contains("shutdown requested"), "{log}");
    // The finished episodes were written; the one cut short was not.
    let reports = read_reports(&metrics).unwrap();
    assert!(!reports.is_empty() && reports.len() < 50, "{} episodes", reports.len());
}

/// A fleet missing an actor says how many actors it heard as they come, starts when its start-up timeout
/// fires, and names the UAV it never heard, which then falls back in every slot.
#[test]
fn the_start_up_timeout_names_the_actors_it_never_heard() {
    let _lock = fleet_lock();
    let dir = TempDir::new("startup").unwrap();
    let domain = unique_domain();
    let _actors = spawn_actors(domain, 0..2, &[], dir.path());
    let metrics = dir.path().join("metrics.jsonl");
    let mut args = world_args(3, 1, 5, 3, 200, &metrics);
    args.extend(["--startup-timeout-s".to_string(), "10".to_string()]);
    let log = dir.path().join("world.log");
    let mut world = spawn_world(domain, &args, &log).unwrap();
    let status = world.wait_for(Duration::from_secs(120)).unwrap();
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    assert!(status.success(), "{text}");
    assert!(text.contains("2 of 3 actors discovered"), "{text}");
    assert!(text.contains("1 of 3 actors never discovered within 10 s: UAV 2 "), "{text}");
    let reports = read_reports(&metrics).unwrap();
    assert!(reports[0].fallback_timeout >= 3, "UAV 2 falls back in each of the 3 slots: {:?}", reports[0]);
}
