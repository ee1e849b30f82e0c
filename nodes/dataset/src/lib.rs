//! The offline dataset: episodes rebuilt from a fleet's `/world/state` messages (global state, joint action
//! as applied, reward, done), with each UAV's local observation sequence from `/uavN/observation` matched
//! by (episode, slot). The messages come from a bag file (`aeris_bag::dataset::load_dataset`) or from live
//! topics (`trainer capture`); this crate knows neither, so the learner uses datasets without the bag
//! stack. Incomplete episodes (a cut log) are reported and dropped unless asked for.

use aeris_msgs::contract::Topic;
use aeris_msgs::{from_cdr, EpisodeSummary, UavObservation, WorldState};
use std::collections::BTreeMap;

/// One episode of the log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Episode {
    pub episode: u32,
    pub num_uavs: usize,
    /// s_t for every slot.
    pub global_states: Vec<Vec<f32>>,
    /// a_t (M × 6, as applied) for every slot.
    pub joint_actions: Vec<Vec<f32>>,
    pub rewards: Vec<f64>,
    pub local_rewards: Vec<Vec<f64>>,
    /// `observations[uav][slot]`: the local observation the actor acted on.
    pub observations: Vec<Vec<Vec<f32>>>,
    /// Per slot and UAV, `WorldState.action_status` (0 = accepted, else a fallback code).
    pub action_status: Vec<Vec<u8>>,
    /// The last slot carries `done`.
    pub complete: bool,
}

impl Episode {
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    pub fn episode_return(&self) -> f64 {
        self.rewards.iter().sum()
    }

    /// s_{t+1}; the last slot's next state is its own (a terminal transition, masked by `done`).
    pub fn next_state(&self, t: usize) -> &[f32] {
        &self.global_states[(t + 1).min(self.len() - 1)]
    }

    pub fn done(&self, t: usize) -> bool {
        t + 1 == self.len() && self.complete
    }
}

/// A log the dataset cannot be built from.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DatasetError {
    #[error("inconsistent log: {0}")]
    Inconsistent(String),
}

/// What was found while rebuilding.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DatasetReport {
    /// Messages per topic.
    pub topic_counts: BTreeMap<String, usize>,
    /// (episode, slots present, why incomplete)
    pub incomplete: Vec<(u32, usize, String)>,
    /// Repeated /world/state (episode, slot) pairs, dropped.
    pub duplicate_states: usize,
    /// Episodes a restarted world replayed from slot 0 (the cut-off first copy was dropped).
    pub restarted_episodes: usize,
    /// Observations missing from their topic, taken from the global state instead.
    pub observations_from_state: usize,
    /// Messages that did not decode as their topic's type.
    pub undecodable: usize,
    /// Episode summaries the world published.
    pub summaries: Vec<EpisodeSummary>,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct Dataset {
    pub episodes: Vec<Episode>,
    pub num_uavs: usize,
    pub observation_len: usize,
    pub state_len: usize,
    pub report: DatasetReport,
}

impl Dataset {
    pub fn transitions(&self) -> usize {
        self.episodes.iter().map(Episode::len).sum()
    }

    /// SHA-256 over every episode's contents (not the read report): equal digests, equal training data.
    pub fn digest(&self) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        let floats = |h: &mut Sha256, v: &[f32]| {
            h.update((v.len() as u64).to_le_bytes());
            v.iter().for_each(|x| h.update(x.to_le_bytes()));
        };
        for e in &self.episodes {
            h.update(e.episode.to_le_bytes());
            h.update((e.num_uavs as u64).to_le_bytes());
            h.update([e.complete as u8]);
            for t in 0..e.len() {
                floats(&mut h, &e.global_states[t]);
                floats(&mut h, &e.joint_actions[t]);
                h.update(e.rewards[t].to_le_bytes());
                e.local_rewards[t].iter().for_each(|r| h.update(r.to_le_bytes()));
                h.update(&e.action_status[t]);
            }
            for uav in &e.observations {
                uav.iter().for_each(|o| floats(&mut h, o));
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// Whether `episode` already has states but no final one: a new slot 0 for it is a restart.
fn restarts(states: &BTreeMap<(u32, u32), WorldState>, episode: u32) -> bool {
    let mut slots = states.range((episode, 0)..=(episode, u32::MAX)).peekable();
    slots.peek().is_some() && !slots.any(|(_, s)| s.done)
}

/// Builds a dataset from messages as they come, from a bag file or from live topics (`trainer capture`):
/// the same messages in the same order give the same dataset either way.
#[derive(Debug, Default)]
pub struct DatasetBuilder {
    report: DatasetReport,
    states: BTreeMap<(u32, u32), WorldState>,
    observations: BTreeMap<(u32, u32, usize), Vec<f32>>,
}

impl DatasetBuilder {
    /// One message of `topic` (CDR bytes); other topics are counted and ignored.
    pub fn push(&mut self, topic: &str, data: &[u8]) {
        let report = &mut self.report;
        *report.topic_counts.entry(topic.to_string()).or_default() += 1;
        match Topic::parse_namespaced(topic).map(|(_, t)| t) {
            Some(Topic::State) => match from_cdr::<WorldState>(data) {
                Ok(s) if s.slot == 0 && restarts(&self.states, s.episode) => {
                    // A restarted world (failover) replays the episode it was cut off in from slot 0: the
                    // cut-off copy is dropped so the episode is in the dataset once, whole.
                    report.restarted_episodes += 1;
                    self.states.retain(|(e, _), _| *e != s.episode);
                    self.observations.retain(|(e, _, _), _| *e != s.episode);
                    self.states.insert((s.episode, 0), s);
                }
                Ok(s) => match self.states.entry((s.episode, s.slot)) {
                    std::collections::btree_map::Entry::Occupied(_) => report.duplicate_states += 1,
                    std::collections::btree_map::Entry::Vacant(v) => {
                        v.insert(s);
                    }
                },
                Err(_) => report.undecodable += 1,
            },
            Some(Topic::Episode) => match from_cdr::<EpisodeSummary>(data) {
                Ok(s) => report.summaries.push(s),
                Err(_) => report.undecodable += 1,
            },
            Some(Topic::Observation(uav)) => match from_cdr::<UavObservation>(data) {
                // The first observation of a slot is what the actor acted on; repeats are re-sends.
                Ok(o) => {
                    self.observations.entry((o.episode, o.slot, uav)).or_insert(o.features);
                }
                Err(_) => report.undecodable += 1,
            },
            _ => {}
        }
    }

    /// Episodes whose final slot (`done`) has arrived.
    pub fn finished_episodes(&self) -> usize {
        self.states.values().filter(|s| s.done).count()
    }

    /// The dataset of the messages pushed; `keep_incomplete` keeps cut episodes (marked `complete: false`).
    pub fn finish(self, keep_incomplete: bool) -> Result<Dataset, DatasetError> {
        let DatasetBuilder { mut report, states, mut observations } = self;
        let mut by_episode: BTreeMap<u32, Vec<WorldState>> = BTreeMap::new();
        for ((e, _), s) in states {
            by_episode.entry(e).or_default().push(s);
        }
        let mut dataset = Dataset::default();
        for (e, slots) in by_episode {
            let m = slots[0].num_uavs as usize;
            let contiguous = slots.iter().enumerate().all(|(i, s)| s.slot as usize == i && s.num_uavs as usize == m);
            let ends = slots.last().is_some_and(|s| s.done);
            let mut ep = Episode { episode: e, num_uavs: m, complete: contiguous && ends, ..Default::default() };
            if !ep.complete {
                let why = if !contiguous {
                    "slots missing".to_string()
                } else {
                    "no final slot (cut before done)".to_string()
                };
                report.incomplete.push((e, slots.len(), why));
                if !keep_incomplete {
                    continue;
                }
            }
            let state_len = slots[0].global_state.len();
            let obs_len = slots[0].observation_len as usize;
            if m * obs_len > state_len {
                return Err(DatasetError::Inconsistent(format!(
                    "episode {e}: global state of {state_len} values cannot hold {m} observations of {obs_len}"
                )));
            }
            ep.observations = vec![Vec::with_capacity(slots.len()); m];
            for s in &slots {
                let start = state_len - m * obs_len;
                if s.global_state.len() != state_len {
                    return Err(DatasetError::Inconsistent(format!(
                        "episode {e} slot {}: global state changes length",
                        s.slot
                    )));
                }
                for uav in 0..m {
                    let obs = match observations.remove(&(e, s.slot, uav)) {
                        Some(o) => o,
                        None => {
                            report.observations_from_state += 1;
                            s.global_state[start + uav * obs_len..start + (uav + 1) * obs_len].to_vec()
                        }
                    };
                    ep.observations[uav].push(obs);
                }
                ep.global_states.push(s.global_state.clone());
                ep.joint_actions.push(s.joint_action.clone());
                ep.rewards.push(s.reward);
                ep.local_rewards.push(s.local_rewards.clone());
                ep.action_status.push(s.action_status.clone());
            }
            dataset.num_uavs = m;
            dataset.state_len = state_len;
            dataset.observation_len = obs_len;
            dataset.episodes.push(ep);
        }
        dataset.report = report;
        Ok(dataset)
    }
}
