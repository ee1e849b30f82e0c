//! The world node: owns the ISAC world model, publishes each UAV's observation, waits for each UAV's action
//! for the same (episode, slot) up to a deadline, steps, and publishes the outcome (docs/ros2.md "The ROS 2 graph").
//!
//! Lockstep protocol: the observation of a slot is re-published every `retry_ms` to the UAVs that have not
//! answered yet (an actor answers a repeated observation with the action it already chose), so a message
//! lost in discovery or on a lossy link costs latency, not a fallback. At the deadline a UAV without a
//! valid action gets the fallback, and the episode summary counts it.

use aeris_msgs::contract::Topic;
use aeris_msgs::{
    Clock, EpisodeCommit, EpisodeSummary, MarkerArray, RecorderStatus, UavAction, UavObservation, WorldState,
};
use aeris_ros::ros2_client::MessageInfo;
use aeris_ros::ros2_client::{Publisher, Subscription};
use aeris_ros::{qos, tap, Decoded, RateLimitedLog, RosArgs, RosNode, Shutdown};
use anyhow::{Context as _, Result};
use futures::{FutureExt, StreamExt};
use isac::{EpisodeReport, EpisodeRun, Mobility, World, WorldConfig};
use ledger::{Ledger, LedgerEntry};
use messages::{commit_message, observation_message, road_markers, scene_markers, stamp, state_message};
use serde::{Deserialize, Serialize};
use slot::{ClosedSlot, PublisherRegistry, SlotCollector, Verdict};
use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

pub mod admission;
pub mod ledger;
pub mod messages;
pub mod slot;

/// Every setting of the world node; each is a ROS parameter (`-p episodes:=5`, `-p world.num_uavs:=6`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldNodeParams {
    /// The world model's constants.
    pub world: WorldConfig,
    pub episodes: u64,
    /// Index of the first episode (episode e uses `isac::episode_seed(seed, e)`).
    pub first_episode: u64,
    pub seed: u64,
    /// How long a slot waits for the actions before falling back.
    pub action_timeout_ms: u64,
    /// How often a slot's observation is re-sent to UAVs that have not answered.
    pub retry_ms: u64,
    /// The longest start-up may take, from the node's creation to the first slot: creating the world's DDS
    /// endpoints, then waiting for every actor to be discovered (and each discovered one to answer once).
    pub startup_timeout_s: f64,
    /// How long the participant stays after the last episode, so a reliable reader that lost one of the
    /// last samples (a lossy link) gets it resent: RustDDS repeats its heartbeat every 100 ms while a
    /// reader is behind, and a writer that is gone resends nothing.
    pub linger_s: f64,
    /// 0: as fast as the actors answer; 1: one slot per `slot_seconds` of wall time.
    pub real_time_factor: f64,
    /// JSON lines, one per episode.
    pub metrics_out: Option<String>,
    /// Also wait for a recorder (a second reader of every observation and a reader of the state) before
    /// the first slot, so the bag starts with slot 0; at every episode's end, before the episode's line
    /// in `metrics_out`, until the recorder's `/recorder/status` counts every sample this world published,
    /// so an episode a resumed world skips as done is in the bag; and after the last episode, so the bag
    /// ends with the last sample.
    pub wait_for_recorder: bool,
    /// The longest the world waits for the recorder to count every sample (then it warns and goes on; at
    /// an episode's end it stops waiting until the recorder has caught up).
    pub recorder_timeout_s: f64,
    /// Control-slot latency of every slot in microseconds (observations out → all actions in → state
    /// out), one per line, for the latency benchmark and the soak; streamed, flushed at every episode's end.
    pub latency_out: Option<String>,
    /// Append to this file, as it happens, one JSON line per action message taken off the wire (UAV,
    /// publisher, sequence number, slot, verdict) and per state published ([`ledger`]): what a SIGKILLed
    /// world judged survives it, so every message can be accounted for.
    pub ledger_out: Option<String>,
    /// Publish the scene as `visualization_msgs/MarkerArray` on `/world/markers` every slot (RViz2, Foxglove).
    pub publish_markers: bool,
    /// A UAV's action is only taken from the publisher registered for it (the first whose valid action
    /// was taken); another publisher is an impostor, rejected and counted, unless the registered one has
    /// been silent for this many slots in a row, when the newcomer (a restarted actor) takes its place.
    pub rebind_after_slots: u32,
    /// Failover: continue after the last episode `metrics_out` records as completed (a half-written last
    /// line, from a crash mid-write, is dropped), appending to it, instead of starting at `first_episode`.
    pub resume: bool,
    /// Refuse, before creating any DDS entity, a fleet larger than this machine holds ([`admission`]).
    pub admission: bool,
    /// The actors run on this machine too, so admission counts their memory and cores (false when they
    /// fly on their own computers).
    pub actors_on_this_machine: bool,
}

impl Default for WorldNodeParams {
    fn default() -> Self {
        WorldNodeParams {
            world: WorldConfig::default(),
            episodes: 3,
            first_episode: 0,
            seed: 1,
            action_timeout_ms: 1000,
            retry_ms: 50,
            startup_timeout_s: 30.0,
            linger_s: 1.0,
            real_time_factor: 0.0,
            metrics_out: None,
            latency_out: None,
            ledger_out: None,
            wait_for_recorder: false,
            recorder_timeout_s: 30.0,
            publish_markers: true,
            rebind_after_slots: 3,
            resume: false,
            admission: true,
            actors_on_this_machine: true,
        }
    }
}

impl WorldNodeParams {
    pub fn validate(&self) -> Result<()> {
        self.world.validate()?;
        anyhow::ensure!(self.action_timeout_ms > 0, "parameter `action_timeout_ms` must be positive");
        anyhow::ensure!(self.retry_ms > 0, "parameter `retry_ms` must be positive");
        anyhow::ensure!(
            self.real_time_factor.is_finite() && self.real_time_factor >= 0.0,
            "parameter `real_time_factor` must be 0 (as fast as possible) or positive"
        );
        anyhow::ensure!(
            self.startup_timeout_s.is_finite() && self.startup_timeout_s > 0.0,
            "parameter `startup_timeout_s` must be positive: it bounds the creation of the world's endpoints \
             and the wait for the actors"
        );
        anyhow::ensure!(self.linger_s.is_finite() && self.linger_s >= 0.0, "parameter `linger_s` must be >= 0");
        anyhow::ensure!(
            self.recorder_timeout_s.is_finite() && self.recorder_timeout_s >= 0.0,
            "parameter `recorder_timeout_s` must be >= 0"
        );
        anyhow::ensure!(
            !self.resume || self.metrics_out.is_some(),
            "parameter `resume` needs `metrics_out`: the episodes file it resumes from"
        );
        Ok(())
    }
}

struct Io {
    observations: Vec<Out<UavObservation>>,
    /// Lenient: an undecodable message still comes with its publisher and sequence number (the ledger).
    actions: Vec<Subscription<Decoded<UavAction>>>,
    /// The fully qualified name of each UAV's action topic, for log lines.
    action_topics: Vec<String>,
    state: Out<WorldState>,
    episode: Out<EpisodeSummary>,
    commit: Out<EpisodeCommit>,
    clock: Out<Clock>,
    markers: Option<Out<MarkerArray>>,
    /// The street graph, once, on road scenes with markers on.
    roads: Option<Out<MarkerArray>>,
    /// Read only with `wait_for_recorder`.
    recorder_status: Option<Subscription<RecorderStatus>>,
}

/// A publisher and the fully qualified name of its topic (the contract's names are namespace-relative).
struct Out<M: serde::Serialize> {
    publisher: Publisher<M>,
    topic: String,
}

impl<M: aeris_msgs::RosMessage> Out<M> {
    fn new(node: &mut RosNode, topic: Topic) -> Result<Self, aeris_ros::RosError> {
        let name = node.topic_name(topic);
        Ok(Out { publisher: node.publisher(&name, qos::profile(topic.qos()))?, topic: name })
    }

    fn get_subscription_count(&self, node: &RosNode) -> usize {
        self.publisher.get_subscription_count(&node.node)
    }
}

/// What this world published, per (topic, publisher GID in hex), to compare with a recorder's status.
#[derive(Default)]
struct Sent(BTreeMap<(String, String), u64>);

impl Sent {
    /// Publishes `msg`; returns how many samples this writer has now sent (its sequence number), `None`
    /// when it failed.
    fn publish<M: aeris_msgs::RosMessage>(&mut self, out: &Out<M>, msg: M) -> Option<u64> {
        match out.publisher.publish(msg) {
            Ok(()) => {
                let sent = self.0.entry((out.topic.clone(), tap::gid_hex(out.publisher.gid()))).or_default();
                *sent += 1;
                Some(*sent)
            }
            Err(e) => {
                tracing::warn!("publishing on {} failed: {e:?}", out.topic);
                None
            }
        }
    }

    /// Whether `status` counts every sample we sent on each topic it records (topics it does not record at
    /// all are not its business).
    fn all_recorded_by(&self, status: &RecorderStatus) -> bool {
        let mut received: BTreeMap<(&str, &str), u64> = BTreeMap::new();
        for ((t, p), n) in status.topics.iter().zip(&status.publishers).zip(&status.received) {
            received.insert((t.as_str(), p.as_str()), *n);
        }
        self.0
            .iter()
            .filter(|((topic, _), _)| status.topics.contains(topic))
            .all(|((topic, gid), sent)| received.get(&(topic.as_str(), gid.as_str())).is_some_and(|got| got >= sent))
    }
}

/// Runs the world node until its episodes are done or a shutdown signal arrives, handing each finished
/// episode's report to `on_episode` as it ends (none is kept: a world that flies for hours stays flat).
pub fn run(params: WorldNodeParams, ros: &RosArgs, mut on_episode: impl FnMut(&EpisodeReport)) -> Result<()> {
    params.validate()?;
    admit(&params)?;
    // The start-up clock runs from here: creating the endpoints is part of start-up, and under a heavy
    // discovery load it is the part that takes longest.
    let startup_deadline = Instant::now() + startup_timeout(&params);
    let (mut node, io) = open_endpoints_before(startup_deadline, &params, ros)?;
    let spinner = node.spinner()?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    let done = smol::block_on(executor.run(lockstep(&node, &io, &params, startup_deadline, &mut on_episode)));
    // Dropping the node and its context here tells the peers the participant left.
    drop(io);
    drop(node);
    done
}

/// Refuses a fleet this machine cannot hold ([`admission::admit`]), unless `admission` is off.
pub fn admit(params: &WorldNodeParams) -> Result<()> {
    if !params.admission {
        return Ok(());
    }
    let machine = admission::Machine::this().map_err(|e| anyhow::anyhow!("admission: {e}"))?;
    let fleet = admission::Fleet {
        uavs: params.world.num_uavs,
        actors_here: params.actors_on_this_machine,
        model_bytes: u64::try_from(params.world.estimated_bytes().0).unwrap_or(u64::MAX),
    };
    admission::admit(&fleet, &machine).map_err(|refusal| anyhow::anyhow!("{refusal}"))
}

/// The node and its endpoints, created on a thread of their own so that the start-up deadline holds even
/// while DDS is too busy to create them (100 participants on 2 cores took minutes): past the deadline the
/// world gives up with one line, and its process exit ends the stuck thread.
fn open_endpoints_before(deadline: Instant, params: &WorldNodeParams, ros: &RosArgs) -> Result<(RosNode, Io)> {
    let (sent, received) = std::sync::mpsc::channel();
    let (own_params, own_ros) = (params.clone(), ros.clone());
    std::thread::Builder::new()
        .name("endpoints".into())
        // A late result has no receiver any more (start-up already gave up): it is dropped.
        .spawn(move || drop(sent.send(open_endpoints(&own_params, &own_ros))))
        .context("starting the thread that creates the endpoints")?;
    match received.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
        Ok(opened) => opened,
        Err(_) => anyhow::bail!(
            "start-up timeout: the world's DDS endpoints for {m} UAVs were not all created within {} s (DDS is \
             too busy, e.g. discovering too many participants on too few cores); never heard any of UAV 0..{}",
            params.startup_timeout_s,
            params.world.num_uavs.saturating_sub(1),
            m = params.world.num_uavs,
        ),
    }
}

fn open_endpoints(params: &WorldNodeParams, ros: &RosArgs) -> Result<(RosNode, Io)> {
    let m = params.world.num_uavs;
    let mut node = RosNode::with_parameters("/", "world", ros, params)?;
    let action_topics: Vec<String> = (0..m).map(|u| node.topic_name(Topic::Action(u))).collect();
    let (mut observations, mut actions) = (Vec::with_capacity(m), Vec::with_capacity(m));
    let mut said = Instant::now();
    for (uav, topic) in action_topics.iter().enumerate() {
        observations.push(Out::new(&mut node, Topic::Observation(uav))?);
        actions.push(node.lenient_subscription::<UavAction>(topic, qos::ACTION)?);
        if said.elapsed() >= Duration::from_secs(1) {
            tracing::info!("endpoints of {} of {m} UAVs created", uav + 1);
            said = Instant::now();
        }
    }
    let io = Io {
        observations,
        actions,
        action_topics,
        state: Out::new(&mut node, Topic::State)?,
        episode: Out::new(&mut node, Topic::Episode)?,
        commit: Out::new(&mut node, Topic::Commit)?,
        clock: Out::new(&mut node, Topic::Clock)?,
        markers: if params.publish_markers { Some(Out::new(&mut node, Topic::Markers)?) } else { None },
        roads: if params.publish_markers && params.world.mobility == Mobility::Road {
            Some(Out::new(&mut node, Topic::Roads)?)
        } else {
            None
        },
        recorder_status: if params.wait_for_recorder {
            Some(node.subscription(&node.topic_name(Topic::RecorderStatus), qos::RECORDER_STATUS)?)
        } else {
            None
        },
    };
    Ok((node, io))
}

/// Waits until every actor's observation reader and action writer matched ours (and, with a recorder,
/// the recorder's readers), or the start-up deadline; says "k of M actors discovered" as that count grows
/// (at most once a second), so a large fleet's start-up is not silent. Returns the UAVs never heard.
async fn wait_for_actors(node: &RosNode, io: &Io, deadline: Instant, recorder: bool) -> Vec<usize> {
    let readers = if recorder { 2 } else { 1 };
    let m = io.observations.len();
    let (mut said, mut said_at) = (0, Instant::now());
    loop {
        let missing: Vec<usize> = (0..m)
            .filter(|&u| {
                io.observations[u].get_subscription_count(node) < readers
                    || io.actions[u].get_publisher_count(&node.node) == 0
            })
            .collect();
        let recorder_matched = !recorder
            || (io.state.get_subscription_count(node) > 0
                && io.episode.get_subscription_count(node) > 0
                && io.clock.get_subscription_count(node) > 0);
        if missing.is_empty() && recorder_matched {
            return missing;
        }
        if Instant::now() >= deadline || Shutdown::requested() {
            if !recorder_matched {
                tracing::warn!("no recorder matched /world/state, /world/episode and /clock by the start-up deadline");
            }
            return missing;
        }
        let heard = m - missing.len();
        if heard > said && said_at.elapsed() >= Duration::from_secs(1) {
            tracing::info!("{heard} of {m} actors discovered");
            (said, said_at) = (heard, Instant::now());
        }
        smol::Timer::after(Duration::from_millis(10)).await;
    }
}

/// Incoming action messages of every UAV, tagged with the UAV whose topic they came on.
type Incoming<'a> = futures::stream::SelectAll<
    futures::stream::BoxStream<'a, (usize, aeris_ros::ros2_client::ReadResult<(Decoded<UavAction>, MessageInfo)>)>,
>;

async fn lockstep(
    node: &RosNode,
    io: &Io,
    params: &WorldNodeParams,
    startup_deadline: Instant,
    on_episode: &mut dyn FnMut(&EpisodeReport),
) -> Result<()> {
    let mut world = World::new(params.world.clone())?;
    let (first_episode, mut metrics_file) = open_metrics(params)?;
    let last_episode = params.first_episode + params.episodes;
    // This start of the world: every state it publishes and every commit names it, so a reader keeps the
    // attempt that counts when a resumed world flies an unfinished episode again. The ledger says so first,
    // before the wait for the actors (a world can be killed while it waits).
    let attempt = attempt_id();
    tracing::info!("attempt {attempt}");
    let mut ledger = Ledger::open(params.ledger_out.as_deref())
        .with_context(|| format!("opening the ledger {}", params.ledger_out.as_deref().unwrap_or_default()))?;
    ledger.write(&LedgerEntry::Start { attempt, state_writer: tap::gid_hex(io.state.publisher.gid()) })?;
    let never_heard = wait_for_actors(node, io, startup_deadline, params.wait_for_recorder).await;
    warn_never_heard(params, &never_heard);
    tracing::info!("running episodes {first_episode}..{last_episode}");
    let joining = Joining::new(params.world.num_uavs, &never_heard, startup_deadline);
    let mut step = Lockstep::new(io, params, attempt, ledger, joining)?;
    if let (Some(out), Some(roads)) = (&io.roads, world.roads()) {
        step.sent.publish(out, road_markers(&params.world, roads));
    }
    for episode in first_episode..last_episode {
        let mut run = EpisodeRun::start(&mut world, params.seed, episode);
        while !run.is_done() {
            if Shutdown::requested() {
                tracing::info!("shutdown requested: stopping in episode {episode} at slot {}", run.world().slot());
                return Ok(());
            }
            step.fly_slot(&mut run, episode).await?;
        }
        let report = run.finish();
        step.end_episode(&report, episode, metrics_file.as_mut()).await?;
        on_episode(&report);
    }
    step.finish().await
}

fn startup_timeout(params: &WorldNodeParams) -> Duration {
    Duration::from_secs_f64(params.startup_timeout_s)
}

/// The episodes file and the first episode to fly: `first_episode`, or with `resume` the one after those
/// the file records as completed (appending to it).
fn open_metrics(params: &WorldNodeParams) -> Result<(u64, Option<std::fs::File>)> {
    match &params.metrics_out {
        Some(path) if params.resume => {
            let done = completed_episodes(Path::new(path), params.first_episode)?;
            let first = params.first_episode + done;
            tracing::info!("resuming at episode {first}: {done} episodes already completed in {path}");
            let file = std::fs::OpenOptions::new().append(true).create(true).open(path);
            Ok((first, Some(file.with_context(|| format!("opening {path}"))?)))
        }
        Some(path) => {
            let file = std::fs::File::create(path).with_context(|| format!("creating {path}"))?;
            Ok((params.first_episode, Some(file)))
        }
        None => Ok((params.first_episode, None)),
    }
}

fn warn_never_heard(params: &WorldNodeParams, never_heard: &[usize]) {
    if never_heard.is_empty() {
        return;
    }
    let uavs: Vec<String> = never_heard.iter().map(usize::to_string).collect();
    tracing::warn!(
        "{} of {} actors never discovered within {} s: UAV {} (no observation reader or action writer of \
         theirs matched); starting anyway, they get the fallback",
        never_heard.len(),
        params.world.num_uavs,
        params.startup_timeout_s,
        uavs.join(", ")
    );
}

/// The actors discovered at start-up that have not sent an action yet. Discovery is seen from the world's
/// side only: the world has matched an actor's reader and writer, but under loss the actor may not have
/// matched the world's writer and reader yet (its participant announcement can be lost, and SPDP repeats
/// every 10 s), so its first answer can come seconds late. Until an actor's first message, a slot waits for
/// it up to the start-up deadline instead of falling back after `action_timeout_ms`.
struct Joining {
    pending: Vec<bool>,
    deadline: Instant,
}

impl Joining {
    fn new(uavs: usize, never_heard: &[usize], deadline: Instant) -> Self {
        Joining { pending: (0..uavs).map(|uav| !never_heard.contains(&uav)).collect(), deadline }
    }

    /// The slot's deadline: the action deadline, or the start-up deadline while a UAV still missing in
    /// this slot has not been heard from.
    fn deadline(&self, action_deadline: Instant, mut missing: impl Iterator<Item = usize>) -> Instant {
        if missing.any(|uav| self.pending[uav]) {
            action_deadline.max(self.deadline)
        } else {
            action_deadline
        }
    }

    fn heard(&mut self, uav: usize) {
        self.pending[uav] = false;
    }
}

/// What the lockstep carries from slot to slot of one world start.
struct Lockstep<'a> {
    io: &'a Io,
    params: &'a WorldNodeParams,
    attempt: u64,
    ledger: Ledger,
    incoming: Incoming<'a>,
    bad_input_log: RateLimitedLog,
    registry: PublisherRegistry<aeris_ros::ros2_client::Gid>,
    sent: Sent,
    recorders: Option<RecorderWatch<'a>>,
    joining: Joining,
    /// Streamed, not kept: a world that flies for hours must not grow by a number per slot.
    latency_file: Option<std::io::BufWriter<std::fs::File>>,
    started: Instant,
    slots_done: u64,
}

impl<'a> Lockstep<'a> {
    fn new(io: &'a Io, params: &'a WorldNodeParams, attempt: u64, ledger: Ledger, joining: Joining) -> Result<Self> {
        let latency_file = match &params.latency_out {
            Some(path) => {
                Some(std::io::BufWriter::new(std::fs::File::create(path).with_context(|| format!("creating {path}"))?))
            }
            None => None,
        };
        Ok(Lockstep {
            io,
            params,
            attempt,
            ledger,
            incoming: futures::stream::select_all(
                io.actions.iter().enumerate().map(|(uav, s)| s.async_stream().map(move |r| (uav, r)).boxed()),
            ),
            bad_input_log: RateLimitedLog::new(Duration::from_secs(2)),
            registry: PublisherRegistry::new(params.world.num_uavs, params.rebind_after_slots),
            sent: Sent::default(),
            recorders: io.recorder_status.as_ref().map(RecorderWatch::new),
            joining,
            latency_file,
            started: Instant::now(),
            slots_done: 0,
        })
    }

    /// One slot: observations out, the actions in (or the deadline), the step, the state out; then waits
    /// for the slot's due time when paced.
    async fn fly_slot(&mut self, run: &mut EpisodeRun<'_>, episode: u64) -> Result<()> {
        let (cfg, slot) = (&self.params.world, run.world().slot());
        let slot_started = Instant::now();
        let messages: Vec<UavObservation> =
            (0..cfg.num_uavs).map(|uav| observation_message(run.world(), uav, episode)).collect();
        for (uav, msg) in messages.iter().enumerate() {
            self.sent.publish(&self.io.observations[uav], msg.clone());
        }
        let ClosedSlot { joint, status } = self.collect_actions(run, episode, &messages).await?;
        for (uav, s) in status.iter().enumerate().filter(|(_, s)| s.is_fallback()) {
            self.bad_input_log.warn(|| format!("UAV {uav} falls back in episode {episode} slot {slot}: {s:?}"));
        }
        let global_state = run.world().global_state();
        let (world, outcome) = run.step(&joint, Some(&status))?;
        let state = state_message(world, (episode, self.attempt), global_state, outcome, &status);
        if let Some(sequence) = self.sent.publish(&self.io.state, state) {
            self.ledger.write(&LedgerEntry::State { episode, slot: slot as u64, sequence })?;
        }
        self.sent.publish(&self.io.clock, Clock { clock: stamp(cfg, episode, slot + 1).stamp });
        if let Some(markers) = &self.io.markers {
            self.sent.publish(markers, scene_markers(world, episode));
        }
        if let Some(file) = self.latency_file.as_mut() {
            writeln!(file, "{}", slot_started.elapsed().as_micros())?;
        }
        self.slots_done += 1;
        if self.params.real_time_factor > 0.0 {
            let pace = cfg.slot_seconds / self.params.real_time_factor;
            smol::Timer::at(self.started + Duration::from_secs_f64(self.slots_done as f64 * pace)).await;
        }
        Ok(())
    }

    /// Takes the slot's action messages until every UAV has one or the deadline passes, re-sending the
    /// observation to the UAVs still missing every `retry_ms`.
    async fn collect_actions(
        &mut self,
        run: &mut EpisodeRun<'_>,
        episode: u64,
        messages: &[UavObservation],
    ) -> Result<ClosedSlot> {
        let slot = run.world().slot() as u64;
        let mut collector = SlotCollector::new(&mut self.registry, episode, slot);
        let action_deadline = Instant::now() + Duration::from_millis(self.params.action_timeout_ms);
        let retry = Duration::from_millis(self.params.retry_ms);
        let mut next_retry = Instant::now() + retry;
        while !collector.is_complete() {
            let now = Instant::now();
            let deadline = self.joining.deadline(action_deadline, collector.missing());
            if now >= deadline {
                break;
            }
            if now >= next_retry {
                for uav in collector.missing() {
                    self.sent.publish(&self.io.observations[uav], messages[uav].clone());
                }
                next_retry = now + retry;
            }
            let wake = FutureExt::map(smol::Timer::at(deadline.min(next_retry)), |_| None);
            let Some((uav, received)) = smol::future::or(self.incoming.next(), wake).await else { continue };
            self.joining.heard(uav);
            let topic = &self.io.action_topics[uav];
            let (verdict, info) = match received {
                Ok((Decoded::Message(msg), info)) => {
                    let publisher = info.publisher_gid();
                    let verdict = collector.offer(uav, publisher, &msg);
                    log_verdict(&mut self.bad_input_log, &verdict, topic, &msg, publisher, (episode, slot));
                    let name = verdict.name();
                    (verdict, Some((info, name)))
                }
                Ok((Decoded::Undecodable(why), info)) => {
                    self.bad_input_log.warn(|| format!("undecodable action on {topic}: {why}"));
                    (collector.offer_undecodable(uav), Some((info, "undecodable")))
                }
                Err(e) => {
                    self.bad_input_log.warn(|| format!("unreadable action on {topic}: {e:?}"));
                    (collector.offer_undecodable(uav), None)
                }
            };
            verdict.count_into(run.accumulator());
            if let Some((info, name)) = info {
                self.ledger.write(&action_entry(uav, &info, (episode, slot), name))?;
            }
        }
        Ok(collector.close())
    }

    /// The episode's summary out; its commit once the recorders hold it; its metrics line once they hold
    /// the commit too (what a resumed world trusts as done).
    async fn end_episode(
        &mut self,
        report: &EpisodeReport,
        episode: u64,
        metrics_file: Option<&mut std::fs::File>,
    ) -> Result<()> {
        let cfg = &self.params.world;
        if let Some(file) = self.latency_file.as_mut() {
            // Whole episodes on disk: the file can be watched, and a killed world loses at most one.
            file.flush()?;
        }
        let recorder_timeout = Duration::from_secs_f64(self.params.recorder_timeout_s);
        self.sent.publish(&self.io.episode, report.to_msg(stamp(cfg, episode + 1, 0)));
        if let Some(watch) = self.recorders.as_mut() {
            watch.commit(&self.sent, recorder_timeout).await;
        }
        self.sent.publish(&self.io.commit, commit_message(cfg, report, self.attempt));
        if let Some(watch) = self.recorders.as_mut() {
            watch.commit(&self.sent, recorder_timeout).await;
        }
        if let Some(file) = metrics_file {
            writeln!(file, "{}", serde_json::to_string(report)?)?;
            file.flush()?;
        }
        // Between episodes, outside any slot's latency: a world that flies for hours keeps its RSS flat.
        aeris_ros::memory::release_free_memory();
        // With `--log-level aeris_world:=debug`: a long flight's heap, leak or kept pages (docs/benchmarks.md).
        // mallinfo2 walks every arena under its lock, so only when the line is wanted.
        if let Some(heap) = tracing::enabled!(tracing::Level::DEBUG).then(aeris_ros::memory::heap_usage).flatten() {
            tracing::debug!("episode {episode}: heap in use {} KB, held {} KB", heap.in_use >> 10, heap.held >> 10);
        }
        tracing::info!(
            "episode {episode}: return {:.2}, comm {:.3}, pass {:.3}, fallbacks {}",
            report.episode_return,
            report.comm_sum_rate,
            report.sensing_pass_rate,
            report.fallback_timeout + report.fallback_malformed + report.fallback_non_finite
        );
        Ok(())
    }

    /// After the last episode: the latency file flushed, the recorders caught up, then the linger.
    async fn finish(mut self) -> Result<()> {
        if let Some(mut file) = self.latency_file.take() {
            file.flush()?;
        }
        if let Some(watch) = self.recorders.as_mut() {
            if !watch.wait(&self.sent, Duration::from_secs_f64(self.params.recorder_timeout_s)).await {
                tracing::warn!("leaving without knowing the bags are complete");
            }
        }
        let linger = async {
            smol::Timer::after(Duration::from_secs_f64(self.params.linger_s)).await;
        };
        smol::future::or(linger, Shutdown::wait()).await;
        Ok(())
    }
}

/// The ledger's line for an action message judged in slot (`episode`, `slot`).
fn action_entry(uav: usize, info: &MessageInfo, (episode, slot): (u64, u64), verdict: &str) -> LedgerEntry {
    LedgerEntry::Action {
        uav,
        publisher: tap::gid_hex(info.publisher_gid()),
        sequence: info.sequence_number(),
        episode,
        slot,
        verdict: verdict.to_string(),
    }
}

/// An id for this start of the world: its start time in nanoseconds since the Unix epoch, so a later start
/// (a world resumed after a failure) has a larger one.
fn attempt_id() -> u64 {
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    u64::try_from(now.as_nanos()).unwrap_or(u64::MAX).max(1)
}

/// The latest `/recorder/status` of every recorder on the domain, to know whether the bags hold all we
/// sent (a recorder's reader may lag behind a fast world on a loaded machine, and the samples it has not
/// acknowledged leave with our participant).
struct RecorderWatch<'a> {
    status: &'a Subscription<RecorderStatus>,
    latest: BTreeMap<String, RecorderStatus>,
    /// Set when a wait timed out: later episodes are committed without waiting until the recorders catch up.
    gave_up: bool,
}

impl<'a> RecorderWatch<'a> {
    fn new(status: &'a Subscription<RecorderStatus>) -> Self {
        RecorderWatch { status, latest: BTreeMap::new(), gave_up: false }
    }

    /// The bags of the recorders that do not count every sample of ours yet; `None` before any status.
    fn behind(&mut self, sent: &Sent) -> Option<Vec<String>> {
        while let Ok(Some((msg, info))) = self.status.take() {
            self.latest.insert(tap::gid_hex(info.publisher_gid()), msg);
        }
        let behind = self.latest.values().filter(|s| !sent.all_recorded_by(s)).map(|s| s.bag.clone()).collect();
        (!self.latest.is_empty()).then_some(behind)
    }

    /// Waits until every recorder that reported a status counts all we sent, or `timeout` (then warns).
    async fn wait(&mut self, sent: &Sent, timeout: Duration) -> bool {
        let start = Instant::now();
        loop {
            let behind = self.behind(sent);
            if behind.as_ref().is_some_and(Vec::is_empty) {
                return true;
            }
            if start.elapsed() >= timeout || Shutdown::requested() {
                match behind {
                    None => tracing::warn!("no recorder status within {timeout:?}: the bag may lack our samples"),
                    Some(bags) => tracing::warn!("after {timeout:?} these bags still lack samples of ours: {bags:?}"),
                }
                return false;
            }
            smol::Timer::after(Duration::from_millis(5)).await;
        }
    }

    /// Before an episode is written to `metrics_out` (which a resumed world trusts as done), waits until
    /// the recorders hold it, so a world killed right after the line loses no sample of that episode.
    /// After one timeout it stops waiting until a status shows the recorders caught up.
    async fn commit(&mut self, sent: &Sent, timeout: Duration) {
        if self.gave_up {
            if self.behind(sent).is_some_and(|b| b.is_empty()) {
                tracing::info!("the recorders caught up: waiting for them at every episode's end again");
                self.gave_up = false;
            }
        } else if !self.wait(sent, timeout).await {
            tracing::warn!("committing episodes without waiting for the recorders until they catch up");
            self.gave_up = true;
        }
    }
}

/// Says what was done with a dropped, rejected or rebinding action message (rejections rate-limited).
fn log_verdict<G: std::fmt::Debug>(
    log: &mut RateLimitedLog,
    verdict: &Verdict<G>,
    topic: &str,
    msg: &UavAction,
    publisher: G,
    (episode, slot): (u64, u64),
) {
    match verdict {
        Verdict::Accepted { replaced: Some(previous) } => {
            tracing::info!("{topic}: publisher {publisher:?} registered, replacing the silent {previous:?}")
        }
        Verdict::Accepted { replaced: None } | Verdict::Repeat | Verdict::Stale => {}
        Verdict::Impostor => {
            log.warn(|| format!("impostor on {topic}: publisher {publisher:?} is not the registered one"))
        }
        Verdict::Future { episode: e, slot: t } => {
            log.warn(|| format!("action from the future on {topic}: episode {e} slot {t} (now {episode}/{slot})"))
        }
        Verdict::WrongUav { claimed } => log.warn(|| format!("action on {topic} claims uav_id {claimed}")),
        Verdict::Rejected(why) => log.warn(|| format!("rejected action on {topic} ({why:?}): {:?}", msg.action)),
    }
}

/// How many episodes from `first_episode` on `path` records as completed, in order; a torn last line is
/// cut off the file so appending continues cleanly. Anything else that does not fit is an error.
fn completed_episodes(path: &Path, first_episode: u64) -> Result<u64> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(e).with_context(|| format!("reading {}", path.display())),
    };
    let mut done = 0;
    let mut good_bytes = 0;
    for line in text.split_inclusive('\n') {
        if !line.ends_with('\n') {
            break; // torn by the crash
        }
        let r: EpisodeReport = serde_json::from_str(line.trim_end())
            .with_context(|| format!("{}: line {} is not an episode report", path.display(), done + 1))?;
        anyhow::ensure!(
            r.episode == first_episode + done,
            "{}: line {} is episode {}, expected {} (not this run's episodes file?)",
            path.display(),
            done + 1,
            r.episode,
            first_episode + done
        );
        done += 1;
        good_bytes += line.len();
    }
    if good_bytes < text.len() {
        tracing::warn!("{}: dropping a half-written last line ({} bytes)", path.display(), text.len() - good_bytes);
        let file = std::fs::OpenOptions::new().write(true).open(path)?;
        file.set_len(good_bytes as u64)?;
    }
    Ok(done)
}

#[cfg(test)]
mod recorder_wait_tests {
    use super::*;

    fn status(entries: &[(&str, &str, u64)]) -> RecorderStatus {
        RecorderStatus {
            topics: entries.iter().map(|e| e.0.to_string()).collect(),
            publishers: entries.iter().map(|e| e.1.to_string()).collect(),
            received: entries.iter().map(|e| e.2).collect(),
            ..Default::default()
        }
    }

    #[test]
    fn the_world_waits_for_each_of_its_own_samples_on_the_topics_a_recorder_records() {
        let sent = Sent(BTreeMap::from([
            (("/world/state".to_string(), "aa".to_string()), 600),
            (("/uav0/observation".to_string(), "bb".to_string()), 612),
        ]));
        // A recorder lists a topic it has heard nothing of yet with an empty publisher: still behind.
        let nothing_yet = status(&[("/world/state", "", 0), ("/uav0/observation", "", 0)]);
        assert!(!sent.all_recorded_by(&nothing_yet));
        let behind = status(&[("/world/state", "aa", 599), ("/uav0/observation", "bb", 612)]);
        assert!(!sent.all_recorded_by(&behind), "one state short");
        let done = status(&[("/world/state", "aa", 600), ("/uav0/observation", "bb", 612)]);
        assert!(sent.all_recorded_by(&done));
        // Samples of another publisher (a world that was killed and restarted) do not count for ours.
        let other = status(&[("/world/state", "old", 900), ("/uav0/observation", "bb", 612)]);
        assert!(!sent.all_recorded_by(&other));
        // A recorder that does not record a topic at all is not waited on for it.
        assert!(sent.all_recorded_by(&status(&[("/world/state", "aa", 600)])));
    }
}

#[cfg(test)]
mod joining_tests {
    use super::*;

    #[test]
    fn a_slot_waits_to_the_start_up_deadline_only_for_actors_not_yet_heard() {
        let now = Instant::now();
        let (action, startup) = (now + Duration::from_millis(200), now + Duration::from_secs(30));
        // UAV 2 was never discovered: it falls back at the action deadline like any silent actor.
        let mut joining = Joining::new(3, &[2], startup);
        assert_eq!(joining.deadline(action, [0, 2].into_iter()), startup, "UAV 0 is discovered but unheard");
        assert_eq!(joining.deadline(action, [2].into_iter()), action);
        joining.heard(0);
        assert_eq!(joining.deadline(action, [0, 2].into_iter()), action, "UAV 0 has answered once");
        assert_eq!(joining.deadline(action, [1].into_iter()), startup);
        // A start-up deadline already past never shortens the action deadline.
        let late = Joining::new(3, &[], now);
        assert_eq!(late.deadline(action, [1].into_iter()), action);
    }
}
