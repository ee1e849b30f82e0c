//! A fleet across test hosts (network namespaces joined by veth links to a bridge, or by the userspace link
//! emulator): the world on one host, each actor on its own, DDS discovery by multicast over the links. Then
//! the links misbehave: loss, delay with jitter, reordering, duplication and burst loss (the emulator), a
//! partition of one actor (a veth link down); the world keeps its lockstep and counts every fallback.

use aeris_sitl::linkemu::{Burst, Impairment};
use aeris_sitl::netns::HostFleet;
use aeris_sitl::*;
use std::time::Duration;

fn start_actors(label: &str, uavs: usize, domain: u16) -> HostFleet {
    HostFleet::start(label, uavs, domain)
}

fn run_world(f: &HostFleet, domain: u16, args: &[String]) -> (Vec<isac::EpisodeReport>, f64, String) {
    let (reports, seconds, text) = f.run_world(domain, args);
    (reports.expect("world metrics"), seconds, text)
}

fn args(uavs: usize, episodes: u64, horizon: usize, timeout_ms: u64) -> Vec<String> {
    [
        "--uavs",
        &uavs.to_string(),
        "--episodes",
        &episodes.to_string(),
        "--seed",
        "21",
        "--horizon",
        &horizon.to_string(),
        "--timeout-ms",
        &timeout_ms.to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

#[test]
fn a_fleet_across_hosts_flies_exactly_as_in_process() {
    let _lock = fleet_lock();
    let domain = unique_domain();
    let f = start_actors("e", 3, domain);
    let (reports, seconds, _) = run_world(&f, domain, &args(3, 2, 100, 5000));
    let cfg = isac::WorldConfig { horizon: 100, ..Default::default() };
    let reference = in_process(&cfg, 21, 2, &|_| Box::new(isac::HeuristicPolicy::new(&cfg)));
    println!(
        "3 actors on 3 hosts, world on a fourth: 200 slots in {seconds:.1} s, fallbacks {}",
        timeout_fallbacks(&reports)
    );
    assert_eq!(reports, reference);
}

// Loss and delay run on the userspace link emulator (aeris_sitl::linkemu): this kernel has no sch_netem.
/// Sets `impairment` on both directions of each link of `hosts`.
fn impair(f: &HostFleet, hosts: std::ops::Range<usize>, impairment: &Impairment) {
    for h in hosts {
        f.emulator().set(h, Some(impairment.clone()), Some(impairment.clone()));
    }
}

fn timeout_fallbacks(reports: &[isac::EpisodeReport]) -> u64 {
    reports.iter().map(|r| r.fallback_timeout).sum()
}

/// Frames dropped, delayed and duplicated over all hosts' links, both directions.
fn link_totals(f: &HostFleet, hosts: usize) -> (u64, u64, u64) {
    (0..hosts).fold((0, 0, 0), |(d, l, u), h| {
        let (egress, ingress) = f.emulator().counters(h);
        (
            d + egress.dropped + ingress.dropped,
            l + egress.delayed + ingress.delayed,
            u + egress.duplicated + ingress.duplicated,
        )
    })
}

/// The reports with the stale-action counts cleared: a re-sent observation's second answer arrives after
/// the slot closed and is counted as stale, which is the lockstep doing its job, not a change of flight.
fn flight(reports: &[isac::EpisodeReport]) -> Vec<isac::EpisodeReport> {
    reports.iter().map(|r| isac::EpisodeReport { stale_actions: 0, ..r.clone() }).collect()
}

/// Action deadline for the tests that lose frames. Under 10% loss on every link a slot's latency has a long
/// tail, because a reliable reader releases samples in order: a lost observation or action holds back the
/// re-sent ones until the heartbeat/ACKNACK round repairs it. Measured over 1,000 slots (M = 3, the
/// `loss_tail` example), idle and beside two busy loops: P(slot > 100/200/300/400/500 ms) = 0.45 / 0.16 / 0.05
/// / 0.018 / 0.005, longest 666 ms and 860 ms; the tail shrinks about 3× per 100 ms. A 1 s deadline was hit
/// once in a 100-slot CI run (stop 23), and 3 s once (stop 48) on the noisy CI machine. 22 runs here after
/// that: each run's longest slot 280–1,109 ms, over 1 s once, at slot 0 (an actor that had not yet matched
/// the world's writers under loss; the world now waits for each actor's first answer up to its start-up
/// deadline), the longest mid-run 983 ms. 10 s is still a deadline: an action lost for good would hit it.
const LOSSY_DEADLINE_MS: u64 = 10_000;

fn heuristic_reference(horizon: usize, episodes: u64) -> Vec<isac::EpisodeReport> {
    let cfg = isac::WorldConfig { horizon, ..Default::default() };
    in_process(&cfg, 21, episodes, &|_| Box::new(isac::HeuristicPolicy::new(&cfg)))
}

#[test]
fn ten_percent_loss_on_every_link_keeps_the_lockstep() {
    let _lock = fleet_lock();
    let domain = unique_domain();
    let f = HostFleet::start_emulated("l", 3, domain, 11, false);
    let loss = Impairment { loss: 0.10, ..Default::default() };
    impair(&f, 0..4, &loss);
    let latency = f.dir.path().join("latency.txt");
    let mut world_args = args(3, 2, 50, LOSSY_DEADLINE_MS);
    world_args.extend(["--ros-args".into(), "-p".into(), format!("latency_out:={}", latency.display())]);
    let (reports, seconds, _) = run_world(&f, domain, &world_args);
    let slots: usize = reports.iter().map(|r| r.slots).sum();
    let fallbacks = timeout_fallbacks(&reports);
    let (dropped, _, _) = link_totals(&f, 4);
    let latencies = read_latencies_us(&latency).expect("latency file");
    let (longest_slot, longest_us) = latencies.iter().copied().enumerate().max_by_key(|&(_, us)| us).unwrap_or((0, 0));
    println!(
        "10% loss on all 4 links (both directions): {slots} slots in {seconds:.1} s ({:.1} slots/s), longest \
        slot {:.0} ms (slot {longest_slot} of the run), {dropped} frames dropped, {fallbacks} timeout fallbacks",
        slots as f64 / seconds,
        longest_us as f64 / 1000.0
    );
    assert_eq!(slots, 100, "every slot completed");
    assert!(dropped > 100, "the links did lose frames: {dropped}");
    // Reliable QoS retransmits and the world re-sends observations within the deadline: losses cost time,
    // not actions, and the flight is the in-process one.
    assert_eq!(fallbacks, 0);
    assert_eq!(flight(&reports), heuristic_reference(50, 2), "loss changes timing, not the flight");
}

#[test]
fn fifty_ms_delay_with_jitter_slows_the_slot_and_loses_nothing() {
    let _lock = fleet_lock();
    let domain = unique_domain();
    let f = HostFleet::start_emulated("d", 3, domain, 12, false);
    let delay =
        Impairment { delay: Duration::from_millis(50), jitter: Duration::from_millis(10), ..Default::default() };
    impair(&f, 1..4, &delay);
    let (reports, seconds, _) = run_world(&f, domain, &args(3, 1, 40, 2000));
    let fallbacks = timeout_fallbacks(&reports);
    let (_, delayed, _) = link_totals(&f, 4);
    println!(
        "50 ms ± 10 ms each way on the actor links: 40 slots in {seconds:.1} s ({:.0} ms/slot), {delayed} frames \
        delayed, {fallbacks} fallbacks",
        1000.0 * seconds / 40.0
    );
    assert_eq!(reports[0].slots, 40);
    assert_eq!(fallbacks, 0);
    // Observation out and action back cross the delayed link twice: at least 100 ms a slot.
    assert!(seconds >= 40.0 * 0.1, "{seconds} s for 40 slots");
    assert_eq!(flight(&reports), heuristic_reference(40, 1), "delay changes timing, not the flight");
}

#[test]
fn reordering_duplication_and_a_burst_on_one_actor_keep_the_flight() {
    let _lock = fleet_lock();
    let domain = unique_domain();
    let f = HostFleet::start_emulated("r", 3, domain, 13, false);
    // Every link: 5 ± 3 ms with reordering and 1% duplication; UAV 0's link: bursts of loss (mean burst 5
    // frames, 30% of frames lost in the long run) for 3 s from the first slot.
    let shaky = Impairment {
        delay: Duration::from_millis(5),
        jitter: Duration::from_millis(3),
        reorder: true,
        duplicate: 0.01,
        ..Default::default()
    };
    impair(&f, 0..4, &shaky);
    let burst = Burst { p_good_to_bad: 0.086, p_bad_to_good: 0.2, loss_good: 0.0, loss_bad: 1.0 };
    let bursty = Impairment { burst: Some(burst), ..shaky.clone() };
    let (reports, seconds, _) = std::thread::scope(|s| {
        let emulator = f.emulator();
        s.spawn(move || {
            std::thread::sleep(Duration::from_secs(2));
            emulator.set(1, Some(bursty.clone()), Some(bursty));
            std::thread::sleep(Duration::from_secs(3));
            emulator.set(1, Some(shaky.clone()), Some(shaky));
        });
        run_world(&f, domain, &args(3, 2, 60, LOSSY_DEADLINE_MS))
    });
    let fallbacks = timeout_fallbacks(&reports);
    let stale: u64 = reports.iter().map(|r| r.stale_actions).sum();
    let (dropped, delayed, duplicated) = link_totals(&f, 4);
    println!(
        "reordering + 1% duplication everywhere, 30% burst loss on UAV 0 for 3 s: 120 slots in {seconds:.1} s, \
        {dropped} dropped, {delayed} delayed, {duplicated} duplicated frames; {stale} stale actions, {fallbacks} \
        fallbacks"
    );
    assert!(duplicated > 0 && delayed > 0, "the links did duplicate and delay");
    assert_eq!(fallbacks, 0);
    assert_eq!(flight(&reports), heuristic_reference(60, 2), "reordered, doubled and lost frames change nothing");
}

#[test]
fn a_blackout_of_the_worlds_link_and_a_lossy_recorder_lose_no_episode_and_no_message() {
    let _lock = fleet_lock();
    let domain = unique_domain();
    let f = HostFleet::start_emulated("b", 3, domain, 14, true);
    let recorder_host = 4;
    let lossy = Impairment { loss: 0.10, ..Default::default() };
    impair(&f, recorder_host..recorder_host + 1, &lossy);
    let bag = f.dir.path().join("bag");
    let log = std::fs::File::create(f.dir.path().join("recorder.log")).unwrap();
    let mut rec = f.command(recorder_host, &binary("recorder"));
    rec.args(["--out", bag.to_str().unwrap(), "--uavs", "3"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(log.try_clone().unwrap())
        .stderr(log);
    let mut recorder = ChildGuard::spawn("recorder", &mut rec).unwrap();
    // 20 slots a second for 6 s; the world's link goes dark for 2 s in the middle. A 10 s action deadline:
    // the actors' answers wait out the blackout instead of timing out.
    let (episodes, horizon) = (2, 60);
    let mut world_args = args(3, episodes, horizon, 10_000);
    world_args.extend(["--real-time-factor", "20"].map(String::from));
    world_args.extend(["--ros-args", "-p", "wait_for_recorder:=true"].map(String::from));
    let blackout =
        Impairment { blackouts: vec![(Duration::from_secs(4), Duration::from_secs(6))], ..Default::default() };
    impair(&f, 0..1, &blackout);
    let (reports, seconds, _) = run_world(&f, domain, &world_args);
    std::thread::sleep(Duration::from_millis(500));
    recorder.interrupt_and_wait(Duration::from_secs(20)).unwrap();
    let (world_out, world_in) = f.emulator().counters(0);
    let (recorder_out, recorder_in) = f.emulator().counters(recorder_host);
    let opened = aeris_bag::Bag::open(&bag).unwrap();
    let (msgs, _) = opened.read_all(aeris_bag::ReadMode::Strict).unwrap();
    let ds = aeris_bag::load_dataset(&opened, aeris_bag::ReadMode::Strict, false).unwrap();
    let states = msgs.iter().filter(|m| m.topic == "/world/state").count();
    println!(
        "2 s blackout of the world's link, 10% loss on the recorder's: {} slots in {seconds:.1} s, {} + {} world \
        frames and {} + {} recorder frames dropped; the bag: {} messages, {states} states, {} episodes",
        reports.iter().map(|r| r.slots).sum::<usize>(),
        world_out.dropped,
        world_in.dropped,
        recorder_out.dropped,
        recorder_in.dropped,
        msgs.len(),
        ds.episodes.len()
    );
    assert!(world_out.dropped + world_in.dropped > 0, "the blackout did drop frames");
    assert!(recorder_out.dropped + recorder_in.dropped > 0, "the recorder's link did lose frames");
    assert_eq!(flight(&reports), heuristic_reference(horizon, episodes), "no episode lost, doubled or changed");
    // The bag against the in-process run: every slot once, every episode complete, the same rewards.
    let recorded: std::collections::BTreeSet<(u32, u32)> = msgs
        .iter()
        .filter(|m| m.topic == "/world/state")
        .map(|m| aeris_msgs::from_cdr::<aeris_msgs::WorldState>(&m.data).map(|s| (s.episode, s.slot)).unwrap())
        .collect();
    let missing: Vec<(u64, usize)> = (0..episodes)
        .flat_map(|e| (0..horizon).map(move |t| (e, t)))
        .filter(|&(e, t)| !recorded.contains(&(e as u32, t as u32)))
        .collect();
    assert_eq!(states, episodes as usize * horizon, "(episode, slot) missing from the bag: {missing:?}");
    assert_eq!(ds.episodes.len(), episodes as usize, "{:?}", ds.report.incomplete);
    let cfg = isac::WorldConfig { horizon, ..Default::default() };
    let mut world = isac::World::new(cfg.clone()).unwrap();
    let mut policies: Vec<Box<dyn isac::Policy>> =
        (0..3).map(|_| Box::new(isac::HeuristicPolicy::new(&cfg)) as Box<dyn isac::Policy>).collect();
    let dir = TempDir::new("reference-bag").unwrap();
    let mut writer = aeris_bag::BagWriter::create(&dir.path().join("bag"), Default::default()).unwrap();
    aeris_sitl::record_in_process(&mut writer, &mut world, &mut policies, 21, 0..episodes).unwrap();
    writer.finish().unwrap();
    let reference = aeris_bag::Bag::open(&dir.path().join("bag")).unwrap();
    let reference = aeris_bag::load_dataset(&reference, aeris_bag::ReadMode::Strict, false).unwrap();
    for (got, want) in ds.episodes.iter().zip(&reference.episodes) {
        assert_eq!(got.rewards, want.rewards, "episode {}", want.episode);
        assert_eq!(got.joint_actions, want.joint_actions, "episode {}", want.episode);
    }
}

#[test]
fn a_partitioned_actor_falls_back_then_rejoins() {
    let _lock = fleet_lock();
    let domain = unique_domain();
    let f = start_actors("p", 3, domain);
    let bag = f.dir.path().join("bag");
    let log = std::fs::File::create(f.dir.path().join("recorder.log")).unwrap();
    let mut rec = f.command(0, &binary("recorder"));
    rec.args(["--out", bag.to_str().unwrap(), "--uavs", "3"])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(log.try_clone().unwrap())
        .stderr(log);
    let mut recorder = ChildGuard::spawn("recorder", &mut rec).unwrap();
    // 10 slots per second for 15 s; UAV 1's host is cut off from 4 s to 9 s.
    let mut world_args = args(3, 1, 150, 300);
    world_args.extend(["--real-time-factor", "10"].map(String::from));
    world_args.extend(["--ros-args", "-p", "wait_for_recorder:=true"].map(String::from));
    let net = f.net();
    let (partition_start, partition_end) = std::thread::scope(|s| {
        let cut = s.spawn(|| {
            std::thread::sleep(Duration::from_secs(5));
            net.set_link(2, false).unwrap();
            let start = std::time::SystemTime::now();
            std::thread::sleep(Duration::from_secs(5));
            net.set_link(2, true).unwrap();
            (start, std::time::SystemTime::now())
        });
        let out = run_world(&f, domain, &world_args);
        let times = cut.join().unwrap();
        (out, times)
    })
    .1;
    std::thread::sleep(Duration::from_millis(500));
    recorder.interrupt_and_wait(Duration::from_secs(20)).unwrap();
    let ds = aeris_bag::load_dataset(&aeris_bag::Bag::open(&bag).unwrap(), aeris_bag::ReadMode::Strict, false).unwrap();
    assert_eq!(
        ds.episodes.len(),
        1,
        "the episode completed and no slot is missing from the bag: {:?}",
        ds.report.incomplete
    );
    let (msgs, _) = aeris_bag::Bag::open(&bag).unwrap().read_all(aeris_bag::ReadMode::Strict).unwrap();
    let ns = |t: std::time::SystemTime| t.duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64;
    let states: Vec<(u64, aeris_msgs::WorldState)> = msgs
        .iter()
        .filter(|m| m.topic == "/world/state")
        .map(|m| (m.log_time, aeris_msgs::from_cdr(&m.data).unwrap()))
        .collect();
    let fell_back = |s: &aeris_msgs::WorldState| s.action_status[1] != 0;
    let during: usize = states.iter().filter(|(_, s)| fell_back(s)).count();
    let others: usize = states.iter().filter(|(_, s)| s.action_status[0] != 0 || s.action_status[2] != 0).count();
    let rejoined = states
        .iter()
        .find(|(t, s)| *t > ns(partition_end) && !fell_back(s))
        .map(|(t, _)| (*t - ns(partition_end)) as f64 / 1e9);
    let last_fallback = states.iter().filter(|(_, s)| fell_back(s)).map(|(t, _)| *t).max().unwrap_or(0);
    println!(
        "partition of UAV 1 for 5 s: {} slots, {during} fallbacks for UAV 1, {others} for the others; UAV 1 acting again {:.2} s after the link came back; \
         last fallback {:.2} s after the partition began",
        states.len(),
        rejoined.unwrap_or(f64::NAN),
        (last_fallback.saturating_sub(ns(partition_start))) as f64 / 1e9
    );
    assert_eq!(states.len(), 150, "the bag holds every slot");
    assert!(during >= 10, "a 5 s cut at 10 slots/s should cost UAV 1 many slots: {during}");
    assert_eq!(others, 0, "the other UAVs never fell back");
    assert!(rejoined.is_some_and(|s| s < 3.0), "UAV 1 rejoined: {rejoined:?}");
    assert_eq!(ds.report.summaries[0].fallback_timeout as usize, during, "the episode summary counts every fallback");
}
