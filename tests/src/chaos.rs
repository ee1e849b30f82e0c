//! A seeded chaos schedule: one long run of a recorded M-UAV fleet across emulated hosts (host 0 the
//! world's, host u + 1 actor u's, host M + 1 the recorder's, on the userspace
//! [`LinkEmulator`](crate::linkemu::LinkEmulator)), with faults drawn from one seeded stream and
//! injected at their times, several at once: actor SIGKILL and restart, actor and recorder
//! SIGSTOP/SIGCONT, world SIGKILL with a standby started with `--resume`, burst loss, delay and blackouts
//! on one host's link, and an impostor sending crafted bad actions for a UAV. At the end it accounts for
//! every episode and every recorded slot, and checks that no process is left.
//! The same seed draws the same schedule (printed, and written beside the table), so a failure replays.

use crate::accounting::{by_hex, Accounting, Ledgers};
use crate::linkemu::{Burst, Impairment};
use crate::netns::HostFleet;
use crate::{binary, read_reports, rogue, ChildGuard};
use aeris_bag::dataset::load_dataset_with_report;
use aeris_bag::{Bag, ReadMode};
use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Debug, Clone)]
pub struct ChaosConfig {
    pub uavs: usize,
    pub episodes: u64,
    pub horizon: usize,
    /// Draws the schedule and seeds the link emulator; the world's episodes use it too.
    pub seed: u64,
    /// The world's pace (its real-time factor), so the faults land across the whole run.
    pub slots_per_s: f64,
    /// Mean of the exponential gaps between fault arrivals.
    pub mean_gap_s: f64,
    /// The action deadline: a UAV whose action misses it falls back for that slot.
    pub timeout_ms: u64,
    /// Where the bag, the logs, the schedule and the table go (the fleet's scratch folder if `None`).
    pub out: Option<PathBuf>,
}

/// One fault, with what it needs to be injected and ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    KillActor {
        uav: usize,
    },
    StopActor {
        uav: usize,
    },
    StopRecorder,
    /// The world is SIGKILLed; when the fault ends a standby world starts with `--resume`.
    KillWorld,
    LossBurst {
        host: usize,
    },
    Delay {
        host: usize,
        delay_ms: u64,
    },
    Blackout {
        host: usize,
    },
    Impostor {
        uav: usize,
    },
}

/// What a fault acts on: two faults on one target never overlap (a stopped actor is not also killed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Target {
    Actor(usize),
    Recorder,
    World,
    Link(usize),
    Impostor(usize),
}

impl Fault {
    pub const KINDS: [&'static str; 8] = [
        "actor SIGKILL, restarted",
        "actor SIGSTOP / SIGCONT",
        "recorder SIGSTOP / SIGCONT",
        "world SIGKILL, standby --resume",
        "burst loss on a link",
        "delay + jitter on a link",
        "link blackout",
        "impostor's bad actions",
    ];

    pub fn kind(&self) -> usize {
        match self {
            Fault::KillActor { .. } => 0,
            Fault::StopActor { .. } => 1,
            Fault::StopRecorder => 2,
            Fault::KillWorld => 3,
            Fault::LossBurst { .. } => 4,
            Fault::Delay { .. } => 5,
            Fault::Blackout { .. } => 6,
            Fault::Impostor { .. } => 7,
        }
    }

    pub fn target(&self) -> Target {
        match *self {
            Fault::KillActor { uav } | Fault::StopActor { uav } => Target::Actor(uav),
            Fault::StopRecorder => Target::Recorder,
            Fault::KillWorld => Target::World,
            Fault::LossBurst { host } | Fault::Delay { host, .. } | Fault::Blackout { host } => Target::Link(host),
            Fault::Impostor { uav } => Target::Impostor(uav),
        }
    }
}

/// A fault of the schedule: from `at` for `lasting`, counted from the fleet's first slot.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    pub at: Duration,
    pub lasting: Duration,
    pub fault: Fault,
}

/// Draws the schedule of `config`'s run: exponential gaps, a uniformly drawn kind and target, a duration
/// per kind; a fault whose target is still under an earlier one is dropped (the draw goes on).
pub fn schedule(config: &ChaosConfig) -> Vec<Planned> {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0xC4A0_5000);
    let run_s = config.episodes as f64 * config.horizon as f64 / config.slots_per_s;
    let gap = rand_distr::Exp::new(1.0 / config.mean_gap_s.max(1e-3)).expect("a positive rate");
    let hosts = config.uavs + 2;
    let mut busy_until: BTreeMap<Target, f64> = BTreeMap::new();
    let mut planned = Vec::new();
    let mut t: f64 = rng.sample(gap);
    while t < run_s {
        let uav = rng.random_range(0..config.uavs);
        let host = rng.random_range(0..hosts);
        let (fault, seconds) = match rng.random_range(0..Fault::KINDS.len()) {
            0 => (Fault::KillActor { uav }, rng.random_range(0.5..3.0)),
            1 => (Fault::StopActor { uav }, rng.random_range(0.5..3.0)),
            2 => (Fault::StopRecorder, rng.random_range(1.0..4.0)),
            3 => (Fault::KillWorld, rng.random_range(0.5..2.0)),
            4 => (Fault::LossBurst { host }, rng.random_range(2.0..6.0)),
            5 => (Fault::Delay { host, delay_ms: rng.random_range(10..40) }, rng.random_range(2.0..6.0)),
            6 => (Fault::Blackout { host }, rng.random_range(0.5..2.0)),
            _ => (Fault::Impostor { uav }, rng.random_range(2.0..6.0)),
        };
        let free = busy_until.get(&fault.target()).is_none_or(|&until| until <= t);
        if free {
            busy_until.insert(fault.target(), t + seconds);
            planned.push(Planned { at: Duration::from_secs_f64(t), lasting: Duration::from_secs_f64(seconds), fault });
        }
        t += rng.sample(gap);
    }
    planned
}

/// The most faults of `planned` active at one moment.
pub fn max_concurrent(planned: &[Planned]) -> usize {
    let mut edges: Vec<(Duration, i32)> = planned.iter().flat_map(|p| [(p.at, 1), (p.at + p.lasting, -1)]).collect();
    edges.sort();
    edges
        .iter()
        .scan(0, |n, (_, d)| {
            *n += d;
            Some(*n)
        })
        .max()
        .unwrap_or(0) as usize
}

/// What a finished chaos run accounts for.
pub struct ChaosReport {
    pub config: ChaosConfig,
    pub planned: Vec<Planned>,
    /// Faults injected, per kind (those planned after the world finished are not).
    pub injected: [usize; 8],
    pub max_at_once: usize,
    pub world_starts: usize,
    /// Episode ids the world's metrics file lists, in order.
    pub metrics_episodes: Vec<u64>,
    /// Episode ids of the bag's complete episodes, in order.
    pub bag_episodes: Vec<u32>,
    pub world_slots: usize,
    pub bag_slots: usize,
    pub fallbacks: u64,
    /// Actions rejected in the episodes the world committed (its metrics).
    pub rejected: u64,
    /// Every sample the impostors wrote, every action sample of the actors a world judged or the link
    /// carried towards it, every state a world published: each with its fate ([`crate::accounting`]).
    pub impostor_messages: Accounting,
    pub action_messages: Accounting,
    pub state_messages: Accounting,
    /// (episode, slot) states of completed episodes missing from the bag, plus missing episode summaries.
    pub messages_lost: usize,
    /// Completed episodes whose per-slot rewards in the bag do not sum to the world's return.
    pub return_mismatches: usize,
    pub restarted_episodes: usize,
    pub incomplete_dropped: usize,
    pub undecodable: usize,
    pub duplicate_states: usize,
    pub files_salvaged: usize,
    pub processes_left: usize,
    pub link_frames_dropped: u64,
    pub wall_s: f64,
}

/// The fleet's processes the schedule acts on.
struct Fleet {
    hosts: HostFleet,
    world: Option<ChildGuard>,
    recorder: ChildGuard,
    domain: u16,
    out: PathBuf,
    config: ChaosConfig,
    world_starts: usize,
    /// When each world process ran: from its start to its kill or exit.
    worlds_up: Vec<(Instant, Option<Instant>)>,
    restarts: usize,
    /// Per planned index: the impostor's stop flag and thread.
    impostors: Vec<(usize, Arc<AtomicBool>, std::thread::JoinHandle<Result<rogue::Sent>>)>,
}

impl Fleet {
    fn recorder_host(&self) -> usize {
        self.config.uavs + 1
    }

    fn start_world(&mut self) -> Result<()> {
        let c = &self.config;
        let n = self.world_starts;
        let log = std::fs::File::create(self.out.join(format!("world{n}.log")))?;
        let mut cmd = self.hosts.command(0, &binary("world"));
        cmd.args(["--uavs", &c.uavs.to_string(), "--episodes", &c.episodes.to_string()])
            .args(["--horizon", &c.horizon.to_string(), "--seed", &c.seed.to_string()])
            .args(["--timeout-ms", &c.timeout_ms.to_string(), "--real-time-factor", &c.slots_per_s.to_string()])
            .args(["--metrics", &self.out.join("metrics.jsonl").display().to_string()])
            .args(["--ledger", &self.out.join(format!("ledger{n}.jsonl")).display().to_string()]);
        if n > 0 {
            cmd.arg("--resume");
        }
        cmd.args(["--ros-args", "-p", "wait_for_recorder:=true"])
            .env("ROS_DOMAIN_ID", self.domain.to_string())
            .stdout(log.try_clone()?)
            .stderr(log);
        self.world = Some(ChildGuard::spawn("world", &mut cmd)?);
        self.worlds_up.push((Instant::now(), None));
        self.world_starts += 1;
        Ok(())
    }

    /// Notes that the running world process is gone (killed, or exited).
    fn world_ended(&mut self) {
        if let Some((_, end @ None)) = self.worlds_up.last_mut() {
            *end = Some(Instant::now());
        }
    }

    fn begin(&mut self, index: usize, fault: &Fault, lasting: Duration) -> Result<()> {
        let emulator = self.hosts.emulator();
        match *fault {
            Fault::KillActor { uav } => self.hosts.actors[uav].kill(),
            Fault::StopActor { uav } => self.hosts.actors[uav].signal(libc::SIGSTOP),
            Fault::StopRecorder => self.recorder.signal(libc::SIGSTOP),
            Fault::KillWorld => {
                if let Some(mut world) = self.world.take() {
                    world.kill();
                    self.world_ended();
                }
            }
            Fault::LossBurst { host } => {
                let burst = Burst { p_good_to_bad: 0.05, p_bad_to_good: 0.3, loss_good: 0.01, loss_bad: 0.5 };
                let imp = Impairment { burst: Some(burst), ..Default::default() };
                emulator.set(host, Some(imp.clone()), Some(imp));
            }
            Fault::Delay { host, delay_ms } => {
                let imp = Impairment {
                    delay: Duration::from_millis(delay_ms),
                    jitter: Duration::from_millis(delay_ms / 4),
                    ..Default::default()
                };
                emulator.set(host, Some(imp.clone()), Some(imp));
            }
            Fault::Blackout { host } => {
                let imp = Impairment { blackouts: vec![(Duration::ZERO, lasting)], ..Default::default() };
                emulator.set(host, Some(imp.clone()), Some(imp));
            }
            Fault::Impostor { uav } => {
                let stop = Arc::new(AtomicBool::new(false));
                let (domain, ns) = (self.domain, self.hosts.links.namespace(self.recorder_host()).to_string());
                let flag = stop.clone();
                let thread = std::thread::spawn(move || {
                    crate::linkemu::in_netns(&ns, move || rogue::run_as(domain, uav as u32, flag, rogue::Mode::Garbage))
                });
                self.impostors.push((index, stop, thread));
            }
        }
        Ok(())
    }

    fn end(&mut self, index: usize, fault: &Fault) -> Result<()> {
        match *fault {
            Fault::KillActor { uav } => {
                self.restarts += 1;
                self.hosts.actors[uav] = self.hosts.spawn_actor(uav, &format!("actor{uav}-{}.log", self.restarts))?;
            }
            Fault::StopActor { uav } => self.hosts.actors[uav].signal(libc::SIGCONT),
            Fault::StopRecorder => self.recorder.signal(libc::SIGCONT),
            Fault::KillWorld => self.start_world()?,
            Fault::LossBurst { host } | Fault::Delay { host, .. } | Fault::Blackout { host } => {
                self.hosts.emulator().set(host, Some(Impairment::default()), Some(Impairment::default()));
            }
            Fault::Impostor { .. } => {
                for (_, stop, _) in self.impostors.iter().filter(|(i, _, _)| *i == index) {
                    stop.store(true, Ordering::SeqCst);
                }
            }
        }
        Ok(())
    }
}

/// Runs the schedule to the end of the world's episodes.
pub fn run(config: ChaosConfig) -> Result<ChaosReport> {
    let planned = schedule(&config);
    let domain = crate::unique_domain();
    let hosts = HostFleet::start_emulated("c", config.uavs, domain, config.seed, true);
    hosts.emulator().track_samples();
    let out = config.out.clone().unwrap_or_else(|| hosts.dir.path().to_path_buf());
    std::fs::create_dir_all(&out)?;
    let bag = out.join("bag");
    if bag.exists() {
        bail!("{} exists: a chaos run writes a new bag", bag.display());
    }
    std::fs::write(out.join("schedule.txt"), planned.iter().map(|p| format!("{p:?}\n")).collect::<String>())?;
    let recorder_host = config.uavs + 1;
    let log = std::fs::File::create(out.join("recorder.log"))?;
    let mut cmd = hosts.command(recorder_host, &binary("recorder"));
    cmd.args(["--out", &bag.display().to_string(), "--uavs", &config.uavs.to_string()])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .stdout(log.try_clone()?)
        .stderr(log);
    let recorder = ChildGuard::spawn("recorder", &mut cmd)?;
    let mut fleet = Fleet {
        hosts,
        world: None,
        recorder,
        domain,
        out: out.clone(),
        config: config.clone(),
        world_starts: 0,
        worlds_up: Vec::new(),
        restarts: 0,
        impostors: Vec::new(),
    };
    let started = Instant::now();
    fleet.start_world()?;
    // Faults count from the first slot: start-up and discovery are not under test here.
    crate::wait_for_line(&out.join("world0.log"), "running episodes", Duration::from_secs(120))
        .context("the fleet did not start")?;
    let zero = Instant::now();
    let mut events: Vec<(Duration, bool, usize)> =
        planned.iter().enumerate().flat_map(|(i, p)| [(p.at, true, i), (p.at + p.lasting, false, i)]).collect();
    events.sort_by_key(|&(t, begin, i)| (t, begin, i));
    let mut injected = [0usize; 8];
    let mut injected_faults = Vec::new();
    let mut active: BTreeSet<usize> = BTreeSet::new();
    let mut next = 0;
    let deadline =
        Duration::from_secs_f64(600.0 + 4.0 * config.episodes as f64 * config.horizon as f64 / config.slots_per_s);
    loop {
        if let Some(world) = fleet.world.as_mut() {
            if let Some(status) = world.try_wait()? {
                let n = fleet.world_starts - 1;
                if !status.success() {
                    bail!("the world failed ({status}): see {}", out.join(format!("world{n}.log")).display());
                }
                fleet.world = None;
                fleet.world_ended();
                if !active.iter().any(|&i| planned[i].fault == Fault::KillWorld) {
                    break;
                }
            }
        }
        if zero.elapsed() > deadline {
            bail!("the run did not end within {deadline:?}");
        }
        while next < events.len() && events[next].0 <= zero.elapsed() {
            let (_, begin, i) = events[next];
            next += 1;
            let p = &planned[i];
            if begin {
                fleet.begin(i, &p.fault, p.lasting)?;
                injected[p.fault.kind()] += 1;
                injected_faults.push(p.clone());
                active.insert(i);
            } else if active.remove(&i) {
                fleet.end(i, &p.fault)?;
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // The world is done: whatever is still under a fault is released (a killed actor need not return).
    for i in std::mem::take(&mut active) {
        match planned[i].fault {
            Fault::KillActor { .. } => {}
            ref fault => fleet.end(i, fault)?,
        }
    }
    let mut impostor_log = Vec::new();
    for (_, stop, thread) in std::mem::take(&mut fleet.impostors) {
        stop.store(true, Ordering::SeqCst);
        impostor_log.push(thread.join().map_err(|_| anyhow::anyhow!("an impostor thread panicked"))??);
    }
    fleet.recorder.interrupt_and_wait(Duration::from_secs(60)).context("finishing the bag")?;
    let link_frames_dropped = (0..config.uavs + 2)
        .map(|h| {
            let (egress, ingress) = fleet.hosts.emulator().counters(h);
            egress.dropped + ingress.dropped
        })
        .sum();
    for actor in &mut fleet.hosts.actors {
        actor.kill();
    }
    let processes_left = (0..config.uavs + 2)
        .map(|h| {
            let listed = std::process::Command::new("ip")
                .args(["netns", "pids", fleet.hosts.links.namespace(h)])
                .output()
                .map(|o| String::from_utf8_lossy(&o.stdout).split_whitespace().count());
            listed.unwrap_or(usize::MAX)
        })
        .sum();
    let wall_s = started.elapsed().as_secs_f64();

    let reports = read_reports(&out.join("metrics.jsonl"))?;
    let (dataset, read) = load_dataset_with_report(&Bag::open(&bag)?, ReadMode::Salvage, false)?;
    let completed: BTreeMap<u64, &isac::EpisodeReport> = reports.iter().map(|r| (r.episode, r)).collect();
    let (raw, _) = Bag::open(&bag)?.read_all(ReadMode::Salvage)?;
    let mut states: BTreeSet<(u32, u32)> = BTreeSet::new();
    let mut recorded: BTreeSet<(u64, u64, u64)> = BTreeSet::new();
    for m in raw.iter().filter(|m| m.topic == "/world/state") {
        if let Ok(s) = aeris_msgs::from_cdr::<aeris_msgs::WorldState>(&m.data) {
            states.insert((s.episode, s.slot));
            recorded.insert((s.attempt, s.episode.into(), s.slot.into()));
        }
    }
    // A world killed before it opened its ledger judged and published nothing.
    let ledgers = (0..fleet.world_starts)
        .map(|n| out.join(format!("ledger{n}.jsonl")))
        .map(|path| if path.exists() { aeris_world::ledger::read(&path) } else { Ok(Vec::new()) })
        .collect::<Result<Vec<_>>>()?;
    let ledgers = Ledgers::new(&ledgers);
    let emulator = fleet.hosts.emulator();
    let (to_world, to_recorder) = (by_hex(&emulator.sample_fates(0)), by_hex(&emulator.sample_fates(recorder_host)));
    let impostor_writers: BTreeSet<String> =
        impostor_log.iter().flat_map(|s| s.writers.iter().map(|(w, _)| w.clone())).collect();
    // The world's reader and the recorder's: fewer means no world was matched when the impostor wrote.
    let to_world = (&to_world, fleet.worlds_up.as_slice());
    let impostor_messages = crate::accounting::impostor(&impostor_log, &ledgers, to_world, 2);
    let summaries: BTreeSet<u32> = dataset.report.summaries.iter().map(|s| s.episode).collect();
    let missing_states = completed
        .values()
        .flat_map(|r| (0..r.slots as u32).map(move |t| (r.episode as u32, t)))
        .filter(|k| !states.contains(k))
        .count();
    let missing_summaries = completed.keys().filter(|&&e| !summaries.contains(&(e as u32))).count();
    let return_mismatches = dataset
        .episodes
        .iter()
        .filter(|e| {
            completed.get(&(e.episode as u64)).is_none_or(|r| (e.episode_return() - r.episode_return).abs() > 1e-6)
        })
        .count();
    let rejected = reports.iter().map(|r| r.rejected_malformed + r.rejected_non_finite + r.rejected_impostor).sum();
    Ok(ChaosReport {
        max_at_once: max_concurrent(&injected_faults),
        planned,
        injected,
        world_starts: fleet.world_starts,
        metrics_episodes: reports.iter().map(|r| r.episode).collect(),
        bag_episodes: dataset.episodes.iter().map(|e| e.episode).collect(),
        world_slots: reports.iter().map(|r| r.slots).sum(),
        bag_slots: dataset.episodes.iter().map(|e| e.len()).sum(),
        fallbacks: reports.iter().map(|r| r.fallback_timeout + r.fallback_malformed + r.fallback_non_finite).sum(),
        rejected,
        action_messages: crate::accounting::actions(&impostor_writers, &ledgers, to_world),
        state_messages: crate::accounting::states(&ledgers, &recorded, &to_recorder),
        impostor_messages,
        messages_lost: missing_states + missing_summaries,
        return_mismatches,
        restarted_episodes: dataset.report.restarted_episodes,
        incomplete_dropped: dataset.report.incomplete.len(),
        undecodable: dataset.report.undecodable,
        duplicate_states: dataset.report.duplicate_states,
        files_salvaged: read.files.iter().filter(|f| f.stopped.is_some()).count(),
        processes_left,
        link_frames_dropped,
        wall_s,
        config,
    })
}

impl ChaosReport {
    /// The checks that failed, each in words; empty when all held.
    pub fn failures(&self) -> Vec<String> {
        let mut failed = Vec::new();
        let all: Vec<u64> = (0..self.config.episodes).collect();
        if self.metrics_episodes != all {
            failed.push(format!(
                "the world's metrics list episodes {:?}, not each of 0..{} once",
                self.metrics_episodes,
                all.len()
            ));
        }
        let all32: Vec<u32> = all.iter().map(|&e| e as u32).collect();
        if self.bag_episodes != all32 {
            failed.push(format!(
                "the bag's complete episodes are {:?}, not each of 0..{} once",
                self.bag_episodes,
                all.len()
            ));
        }
        if self.bag_slots != self.world_slots {
            failed.push(format!(
                "the bag holds {} slots of complete episodes, the world completed {}",
                self.bag_slots, self.world_slots
            ));
        }
        if self.messages_lost != 0 {
            failed.push(format!(
                "{} states or episode summaries of completed episodes are not in the bag",
                self.messages_lost
            ));
        }
        if self.return_mismatches != 0 {
            failed.push(format!(
                "{} episodes' rewards in the bag differ from the world's returns",
                self.return_mismatches
            ));
        }
        for (what, acc) in self.accountings() {
            if !acc.closes() {
                failed.push(format!(
                    "{what} do not close: {} of {} with no fate on the evidence, {} with contradicting evidence",
                    acc.unaccounted, acc.total, acc.contradictions
                ));
            }
        }
        if self.processes_left != 0 {
            failed.push(format!("{} processes left in the fleet's hosts", self.processes_left));
        }
        failed
    }

    /// The messages accounted for one by one, each kind with its name.
    pub fn accountings(&self) -> [(&'static str, &Accounting); 3] {
        [
            ("the impostor's messages", &self.impostor_messages),
            ("the actors' action messages", &self.action_messages),
            ("the worlds' states", &self.state_messages),
        ]
    }

    /// The header of a seed sweep's table ([`ChaosReport::sweep_row`]).
    pub const SWEEP_HEADER: &'static str = "| seed | faults (most at once) | world starts | episodes (world / bag) | \
        UAV-slots on fallback | impostor / action / state messages (unaccounted) | messages lost | bag returns unequal | episodes \
        flown again | processes left | wall s | checks |\n|---|---|---|---|---|---|---|---|---|---|---|---|";

    /// A seed sweep's table: the header, one [`ChaosReport::sweep_row`] per run, and the totals.
    pub fn sweep_table(rows: &[ChaosReport]) -> String {
        let mut sweep = format!("{}\n", Self::SWEEP_HEADER);
        for r in rows {
            sweep.push_str(&r.sweep_row());
            sweep.push('\n');
        }
        let held = rows.iter().filter(|r| r.failures().is_empty()).count();
        let faults: usize = rows.iter().map(|r| r.injected.iter().sum::<usize>()).sum();
        let starts: usize = rows.iter().map(|r| r.world_starts).sum();
        let lost: usize = rows.iter().map(|r| r.messages_lost).sum();
        let unequal: usize = rows.iter().map(|r| r.return_mismatches).sum();
        let wall: f64 = rows.iter().map(|r| r.wall_s).sum();
        sweep.push_str(&format!(
            "| all {} seeds | {faults} | {starts} | | | | {lost} | {unequal} | | | {wall:.0} | {held} of {} held |\n",
            rows.len(),
            rows.len()
        ));
        sweep
    }

    /// One row of a seed sweep: this run's faults and outcome, and whether every check held.
    pub fn sweep_row(&self) -> String {
        let failures = self.failures();
        format!(
            "| {} | {} ({}) | {} | {} / {} | {} | {} | {} | {} | {} | {} | {:.0} | {} |",
            self.config.seed,
            self.injected.iter().sum::<usize>(),
            self.max_at_once,
            self.world_starts,
            self.metrics_episodes.len(),
            self.bag_episodes.len(),
            self.fallbacks,
            self.accountings().map(|(_, a)| format!("{} ({})", a.total, a.unaccounted + a.contradictions)).join(" / "),
            self.messages_lost,
            self.return_mismatches,
            self.restarted_episodes,
            self.processes_left,
            self.wall_s,
            if failures.is_empty() { "all held".to_string() } else { format!("FAILED: {}", failures.join("; ")) }
        )
    }

    /// The table: faults per kind, then what was held, survived and lost.
    pub fn table(&self) -> String {
        let c = &self.config;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "Chaos: seed {}, M = {}, {} episodes of {} slots at {} slots/s, a fault every {} s on average; \
             {:.0} s wall\n",
            c.seed, c.uavs, c.episodes, c.horizon, c.slots_per_s, c.mean_gap_s, self.wall_s
        );
        let _ = writeln!(s, "| fault | planned | injected |\n|---|---|---|");
        for (k, name) in Fault::KINDS.iter().enumerate() {
            let planned = self.planned.iter().filter(|p| p.fault.kind() == k).count();
            let _ = writeln!(s, "| {name} | {planned} | {} |", self.injected[k]);
        }
        let total: usize = self.injected.iter().sum();
        let _ = writeln!(s, "| all | {} | {total} (at most {} at once) |\n", self.planned.len(), self.max_at_once);
        let slots = c.uavs * self.world_slots;
        let rows = [
            ("episodes completed (world metrics)", format!("{} of {}", self.metrics_episodes.len(), c.episodes)),
            ("episodes in the bag, complete", format!("{}", self.bag_episodes.len())),
            ("world starts (1 + standbys)", format!("{}", self.world_starts)),
            ("UAV-slots decided by fallback", format!("{} of {slots}", self.fallbacks)),
            ("actions rejected in committed episodes (world metrics)", format!("{}", self.rejected)),
            ("impostor messages sent", format!("{}", self.impostor_messages.total)),
            ("link frames dropped (all hosts)", format!("{}", self.link_frames_dropped)),
            ("bag slots / world slots (complete episodes)", format!("{} / {}", self.bag_slots, self.world_slots)),
            ("messages lost (states, summaries)", format!("{}", self.messages_lost)),
            ("bag returns unequal to the world's", format!("{}", self.return_mismatches)),
            ("salvaged: episodes flown again, the committed attempt kept", format!("{}", self.restarted_episodes)),
            ("salvaged: incomplete episodes dropped", format!("{}", self.incomplete_dropped)),
            ("salvaged: duplicate states dropped", format!("{}", self.duplicate_states)),
            ("undecodable messages / storage files cut", format!("{} / {}", self.undecodable, self.files_salvaged)),
            ("processes left", format!("{}", self.processes_left)),
        ];
        let _ = writeln!(s, "| outcome | |\n|---|---|");
        for (name, value) in rows {
            let _ = writeln!(s, "| {name} | {value} |");
        }
        for (what, acc) in self.accountings() {
            let _ = writeln!(s, "\n| {what}: fate | messages |\n|---|---|");
            for (fate, n) in &acc.fates {
                let _ = writeln!(s, "| {fate} | {n} |");
            }
            let _ = writeln!(s, "| no fate on the evidence | {} |", acc.unaccounted);
            let _ = writeln!(s, "| contradicting evidence | {} |", acc.contradictions);
            let _ = writeln!(s, "| all | {} |", acc.total);
        }
        let failed = self.failures();
        if failed.is_empty() {
            let _ = writeln!(s, "\nEvery check held (replay: --seed {}).", c.seed);
        } else {
            let _ = writeln!(s, "\nFAILED (replay: --seed {}): {}", c.seed, failed.join("; "));
        }
        s
    }
}
