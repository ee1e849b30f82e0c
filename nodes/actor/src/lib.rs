//! The actor node: one per UAV, in namespace `/uavN`. It sees only its own `observation` topic, keeps its
//! policy's history, and answers each (episode, slot) with one action on its own `action` topic.

use aeris_msgs::{Header, UavAction, UavObservation};
use aeris_ros::{qos, RateLimitedLog, RosArgs, RosNode, Shutdown};
use anyhow::{bail, Result};
use futures::StreamExt;
use isac::{Action, WorldConfig};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// Every setting of the actor node; each is a ROS parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorNodeParams {
    /// Which UAV this is; `null` takes it from the namespace (`/uav2` → 2).
    pub uav_id: Option<u32>,
    /// `heuristic`, or the path of a checkpoint (`.safetensors` with its `.json` sidecar), or `local-beams:`
    /// before either (its movement, this UAV's beams optimized from its own observation).
    pub policy: String,
    /// The world constants the policy was made for (the heuristic needs Lx and V_max).
    pub world: WorldConfig,
    /// σ of Gaussian noise added to every action (log collection); 0 = none.
    pub action_noise_std: f64,
    /// Seed of that noise; each UAV draws from `noise_seed + uav_id`.
    pub noise_seed: u64,
    /// A recorder is on the domain: answer nothing until both the world and the recorder match our action
    /// writer (at most `startup_timeout_s`), so the bag holds every action from the first slot.
    pub wait_for_recorder: bool,
    /// How long `wait_for_recorder` waits before acting anyway.
    pub startup_timeout_s: f64,
}

impl Default for ActorNodeParams {
    fn default() -> Self {
        ActorNodeParams {
            uav_id: None,
            policy: "heuristic".into(),
            world: WorldConfig::default(),
            action_noise_std: 0.0,
            noise_seed: 0,
            wait_for_recorder: false,
            startup_timeout_s: 30.0,
        }
    }
}

/// Per-episode memory of what this UAV answered, so a repeated observation gets the same action and the
/// policy steps exactly once per slot.
#[derive(Debug, Default)]
pub struct SlotMemory {
    last: Option<((u32, u32), Action)>,
    episode: Option<u32>,
}

pub enum Decision {
    /// Answer with this cached action (a repeat of the slot already answered).
    Repeat(Action),
    /// Older than what was answered: drop it.
    Stale,
    /// A new slot: ask the policy; `reset` when it starts a new episode.
    Act { reset: bool },
}

impl SlotMemory {
    pub fn decide(&self, episode: u32, slot: u32) -> Decision {
        match self.last {
            Some((key, action)) if key == (episode, slot) => Decision::Repeat(action),
            Some((key, _)) if (episode, slot) < key => Decision::Stale,
            _ => Decision::Act { reset: self.episode != Some(episode) },
        }
    }

    pub fn remember(&mut self, episode: u32, slot: u32, action: Action) {
        self.last = Some(((episode, slot), action));
        self.episode = Some(episode);
    }
}

pub fn run(params: ActorNodeParams, ros: &RosArgs) -> Result<()> {
    let mut node = RosNode::with_parameters("/uav0", "actor", ros, &params)?;
    let uav_id = uav_id_of(&params, &node.namespace)?;
    let actions = node.publisher::<UavAction>("action", qos::ACTION)?;
    let spinner = node.spinner()?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    if params.wait_for_recorder {
        // The world sees us once our observation reader exists, so that reader comes after the match.
        let timeout = Duration::from_secs_f64(params.startup_timeout_s.max(0.0));
        let matched = smol::block_on(executor.run(async {
            let start = std::time::Instant::now();
            while actions.get_subscription_count(&node.node) < 2 {
                if start.elapsed() >= timeout || Shutdown::requested() {
                    return false;
                }
                smol::Timer::after(Duration::from_millis(10)).await;
            }
            true
        }));
        if !matched {
            tracing::warn!("UAV {uav_id}: world and recorder not both matched within {timeout:?}: acting anyway");
        }
    }
    let observations = node.subscription::<UavObservation>("observation", qos::OBSERVATION)?;
    let mut acting = Acting::new(&params, uav_id)?;
    tracing::info!("{} acting for UAV {uav_id} with policy {}", node.fully_qualified_name(), acting.policy.name());
    smol::block_on(executor.run(async {
        let mut stream = std::pin::pin!(observations.async_stream());
        loop {
            let next = smol::future::or(async { stream.next().await }, async {
                Shutdown::wait().await;
                None
            });
            let Some(received) = next.await else { break };
            let (mut obs, mut publisher) = match received {
                Ok((obs, info)) => (obs, info.publisher_gid()),
                Err(e) => {
                    acting.log.warn(|| format!("undecodable observation: {e:?}"));
                    continue;
                }
            };
            // Act on the newest observation only: after a restart or a stall the backlog is stale.
            while let Ok(Some((newer, info))) = observations.take() {
                obs = newer;
                publisher = info.publisher_gid();
            }
            let Some(msg) = acting.answer(&obs, publisher) else { continue };
            if let Err(e) = actions.publish(msg) {
                acting.log.warn(|| format!("publishing action failed: {e:?}"));
            }
        }
    }));
    drop(actions);
    drop(observations);
    drop(node);
    Ok(())
}

/// The UAV this node acts for: parameter `uav_id`, else the one its namespace (`/uavN`) names.
fn uav_id_of(params: &ActorNodeParams, namespace: &str) -> Result<u32> {
    match params.uav_id {
        Some(id) => Ok(id),
        None => match aeris_ros::topics::uav_of_namespace(namespace) {
            Some(id) => Ok(id as u32),
            None => bail!("namespace `{namespace}` does not name a UAV (`/uavN`): set parameter `uav_id`"),
        },
    }
}

/// One UAV's policy and what it remembers between observations: its last answer (a repeated slot is
/// answered again, not recomputed) and the world publisher it hears.
struct Acting {
    uav_id: u32,
    policy: Box<dyn isac::Policy>,
    memory: SlotMemory,
    world_publisher: Option<aeris_ros::ros2_client::Gid>,
    log: RateLimitedLog,
}

impl Acting {
    fn new(params: &ActorNodeParams, uav_id: u32) -> Result<Self> {
        // One libtorch thread: every actor node of a fleet shares the machine's cores.
        aeris_policy::set_threads(1);
        let mut policy = aeris_policy::policy_from_spec(&params.policy, &params.world)?;
        if params.action_noise_std > 0.0 {
            let seed = params.noise_seed.wrapping_add(uav_id as u64);
            policy = Box::new(isac::NoisyPolicy::new(policy, params.action_noise_std, seed));
        }
        let log = RateLimitedLog::new(Duration::from_secs(2));
        Ok(Acting { uav_id, policy, memory: SlotMemory::default(), world_publisher: None, log })
    }

    /// The action message answering `obs` from `publisher`, or none for an observation that is stale,
    /// not this UAV's, of another layout, or one the policy fails on (each warned of, rate-limited).
    fn answer(&mut self, obs: &UavObservation, publisher: aeris_ros::ros2_client::Gid) -> Option<UavAction> {
        let uav_id = self.uav_id;
        // A new world publisher is a restarted world (failover): it replays its interrupted episode from
        // slot 0, which must not read as stale.
        if self.world_publisher.replace(publisher).is_some_and(|previous| previous != publisher) {
            tracing::info!("UAV {uav_id}: observations from a new world publisher (restarted world): starting over");
            self.memory = SlotMemory::default();
        }
        if obs.uav_id != uav_id {
            self.log.warn(|| format!("observation for UAV {} on UAV {uav_id}'s topic: ignored", obs.uav_id));
            return None;
        }
        if obs.layout_version != UavObservation::LAYOUT_VERSION {
            let (got, reads) = (obs.layout_version, UavObservation::LAYOUT_VERSION);
            self.log.warn(|| format!("observation layout {got} but this actor reads layout {reads}: ignored"));
            return None;
        }
        let action = match self.memory.decide(obs.episode, obs.slot) {
            Decision::Stale => return None,
            Decision::Repeat(action) => action,
            Decision::Act { reset } => {
                if reset {
                    self.policy.reset();
                }
                match self.policy.act(&obs.features) {
                    Ok(action) => {
                        self.memory.remember(obs.episode, obs.slot, action);
                        action
                    }
                    Err(e) => {
                        let (episode, slot) = (obs.episode, obs.slot);
                        self.log.warn(|| format!("policy failed on episode {episode} slot {slot}: {e}"));
                        return None;
                    }
                }
            }
        };
        let (episode, slot, header) = (obs.episode, obs.slot, Header { ..obs.header.clone() });
        Some(UavAction { header, episode, slot, uav_id, action: action.to_vec() })
    }
}
