//! The offline dataset: episodes rebuilt from a fleet's `/world/state` messages (global state, joint action
//! as applied, reward, done), with each UAV's local observation sequence from `/uavN/observation` matched
//! by (episode, slot). The messages come from a bag file (`aeris_bag::dataset::load_dataset`) or from live
//! topics (`trainer capture`); this crate knows neither, so the learner uses datasets without the bag
//! stack. Incomplete episodes (a cut log) are reported and dropped unless asked for.

use aeris_msgs::contract::Topic;
use aeris_msgs::{from_cdr, EpisodeCommit, EpisodeSummary, UavObservation, WorldState};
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
    /// The state the episode ends in (`WorldState.next_global_state` of its last slot): the last slot's
    /// true next state. None in logs recorded before the world published it (until 2026-12-25).
    pub final_state: Option<Vec<f32>>,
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

    /// s_{t+1}: at the last slot the state the episode ends in, or, in a log without it, the slot's own
    /// state (see [`Episode::has_next_state`]).
    pub fn next_state(&self, t: usize) -> &[f32] {
        match &self.final_state {
            Some(last) if t + 1 == self.len() => last,
            _ => &self.global_states[(t + 1).min(self.len() - 1)],
        }
    }

    /// Whether the log holds slot `t`'s true next state (every slot but a last one without `final_state`).
    pub fn has_next_state(&self, t: usize) -> bool {
        t + 1 < self.len() || self.final_state.is_some()
    }

    /// UAV `uav`'s local observation after slot `t`, as [`Episode::next_state`] holds it: at the last slot
    /// the final state's (a global state ends with the UAVs' observations), else the next slot's.
    pub fn next_observation(&self, uav: usize, t: usize) -> &[f32] {
        let own = &self.observations[uav];
        match &self.final_state {
            Some(last) if t + 1 == self.len() => {
                let n = own[t].len();
                let start = last.len() - (self.num_uavs - uav) * n;
                &last[start..start + n]
            }
            _ => &own[(t + 1).min(self.len() - 1)],
        }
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
    /// Repeated /world/state (episode, slot) pairs of one attempt, dropped.
    pub duplicate_states: usize,
    /// Episodes flown by more than one attempt (a world resumed after a failure flies an unfinished
    /// episode again); one attempt of each is kept.
    pub restarted_episodes: usize,
    /// The attempts not kept: (episode, `WorldState.attempt`, its slots in the log). The kept one is the
    /// attempt the episode's last `/world/commit` names, or, in a log without commits, its last complete one.
    pub dropped_attempts: Vec<(u32, u64, usize)>,
    /// Episode commits read (`/world/commit`).
    pub commits: usize,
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
            // Only where present, so that the digests of logs without final states stay what they were.
            if let Some(last) = &e.final_state {
                h.update(b"final_state");
                floats(&mut h, last);
            }
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

/// The states of one attempt of one episode, by slot.
#[derive(Debug)]
struct Attempt {
    episode: u32,
    /// `WorldState.attempt` (0 in logs recorded before it existed).
    id: u64,
    states: BTreeMap<u32, WorldState>,
}

impl Attempt {
    fn is_done(&self) -> bool {
        self.states.values().next_back().is_some_and(|s| s.done)
    }
}

/// Builds a dataset from messages as they come, from a bag file or from live topics (`trainer capture`):
/// the same messages in the same order give the same dataset either way.
///
/// An episode can be in a log more than once: a world killed mid-episode (or after its last slot but
/// before its commit) is resumed by a world that flies the episode again, as a new attempt whose states
/// carry another `attempt` id. Of every episode the dataset keeps exactly the attempt its last
/// `/world/commit` names (the one the world's metrics count), and reports the others as dropped; an
/// episode a log with commits never committed is incomplete. Logs without commits (recorded before
/// 2026-12-24) keep each episode's last complete attempt, an attempt starting where a state of slot 0
/// arrives again.
#[derive(Debug, Default)]
pub struct DatasetBuilder {
    report: DatasetReport,
    /// Every attempt, in the order its first state arrived.
    attempts: Vec<Attempt>,
    /// The attempt (index into `attempts`) that each episode's states go to.
    current: BTreeMap<u32, usize>,
    /// The attempt each episode's last commit names.
    committed: BTreeMap<u32, u64>,
    observations: BTreeMap<(u32, u32, usize), Vec<f32>>,
}

impl DatasetBuilder {
    /// One message of `topic` (CDR bytes); other topics are counted and ignored.
    pub fn push(&mut self, topic: &str, data: &[u8]) {
        let report = &mut self.report;
        *report.topic_counts.entry(topic.to_string()).or_default() += 1;
        match Topic::parse_namespaced(topic).map(|(_, t)| t) {
            Some(Topic::State) => match aeris_msgs::world_state_from_cdr(data) {
                Ok(s) => self.push_state(s),
                Err(_) => report.undecodable += 1,
            },
            Some(Topic::Episode) => match from_cdr::<EpisodeSummary>(data) {
                Ok(s) => report.summaries.push(s),
                Err(_) => report.undecodable += 1,
            },
            Some(Topic::Commit) => match from_cdr::<EpisodeCommit>(data) {
                Ok(c) => {
                    report.commits += 1;
                    self.committed.insert(c.episode, c.attempt);
                }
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

    fn push_state(&mut self, s: WorldState) {
        let current = self.current.get(&s.episode).map(|&i| &self.attempts[i]);
        // Another world start, or (in a log without attempt ids) slot 0 again: a new attempt begins.
        let new_attempt = current.is_none_or(|a| a.id != s.attempt || (s.attempt == 0 && s.slot == 0));
        if new_attempt {
            self.current.insert(s.episode, self.attempts.len());
            self.attempts.push(Attempt { episode: s.episode, id: s.attempt, states: BTreeMap::new() });
        }
        let attempt = &mut self.attempts[self.current[&s.episode]];
        match attempt.states.entry(s.slot) {
            std::collections::btree_map::Entry::Occupied(_) => self.report.duplicate_states += 1,
            std::collections::btree_map::Entry::Vacant(v) => {
                v.insert(s);
            }
        }
    }

    /// The attempt to keep of each episode, and the reason an episode has none that counts (it is then
    /// incomplete): the one its last commit names; none if a log with commits never committed it; in a
    /// log without commits its last complete attempt, else its last.
    fn chosen_attempts(&mut self) -> BTreeMap<u32, (Attempt, Option<String>)> {
        let any_commit = !self.committed.is_empty();
        let mut by_episode: BTreeMap<u32, Vec<Attempt>> = BTreeMap::new();
        for a in std::mem::take(&mut self.attempts) {
            by_episode.entry(a.episode).or_default().push(a);
        }
        let mut chosen = BTreeMap::new();
        for (e, mut attempts) in by_episode {
            if attempts.len() > 1 {
                self.report.restarted_episodes += 1;
            }
            let committed = self.committed.get(&e);
            let (index, why) = match committed {
                Some(id) => match attempts.iter().rposition(|a| a.id == *id) {
                    Some(i) => (i, None),
                    None => (attempts.len() - 1, Some(format!("its commit names attempt {id}, not in the log"))),
                },
                None if any_commit => (attempts.len() - 1, Some("never committed".to_string())),
                None => (attempts.iter().rposition(Attempt::is_done).unwrap_or(attempts.len() - 1), None),
            };
            let keep = attempts.remove(index);
            for dropped in attempts {
                self.report.dropped_attempts.push((e, dropped.id, dropped.states.len()));
            }
            chosen.insert(e, (keep, why));
        }
        chosen
    }

    /// Episodes whose final slot (`done`) has arrived.
    pub fn finished_episodes(&self) -> usize {
        self.attempts.iter().filter(|a| a.is_done()).map(|a| a.episode).collect::<std::collections::BTreeSet<_>>().len()
    }

    /// The dataset of the messages pushed; `keep_incomplete` keeps cut episodes (marked `complete: false`).
    pub fn finish(mut self, keep_incomplete: bool) -> Result<Dataset, DatasetError> {
        let chosen = self.chosen_attempts();
        let DatasetBuilder { mut report, mut observations, .. } = self;
        let mut dataset = Dataset::default();
        for (e, (attempt, uncounted)) in chosen {
            // The observation topics carry no attempt: an episode flown more than once takes its
            // observations from the kept attempt's states, which hold them exactly.
            let replayed = report.dropped_attempts.iter().any(|(d, _, _)| *d == e);
            let slots: Vec<WorldState> = attempt.states.into_values().collect();
            let m = slots[0].num_uavs as usize;
            let contiguous = slots.iter().enumerate().all(|(i, s)| s.slot as usize == i && s.num_uavs as usize == m);
            let ends = slots.last().is_some_and(|s| s.done);
            let complete = contiguous && ends && uncounted.is_none();
            let mut ep = Episode { episode: e, num_uavs: m, complete, ..Default::default() };
            if !ep.complete {
                let why = match uncounted {
                    Some(why) => why,
                    None if !contiguous => "slots missing".to_string(),
                    None => "no final slot (cut before done)".to_string(),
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
                    let from_topic = observations.remove(&(e, s.slot, uav)).filter(|_| !replayed);
                    let obs = match from_topic {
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
            ep.final_state = final_state(e, &slots, state_len, complete)?;
            dataset.num_uavs = m;
            dataset.state_len = state_len;
            dataset.observation_len = obs_len;
            dataset.episodes.push(ep);
        }
        dataset.report = report;
        Ok(dataset)
    }
}

/// The state a complete episode ends in, from its last slot's `next_global_state`; None where the log
/// has none (older logs) or the episode is cut.
fn final_state(
    episode: u32,
    slots: &[WorldState],
    state_len: usize,
    complete: bool,
) -> Result<Option<Vec<f32>>, DatasetError> {
    let Some(last) = slots.last().filter(|s| complete && !s.next_global_state.is_empty()) else {
        return Ok(None);
    };
    if last.next_global_state.len() != state_len {
        return Err(DatasetError::Inconsistent(format!(
            "episode {episode}: the final state has {} values, its slots' states {state_len}",
            last.next_global_state.len()
        )));
    }
    Ok(Some(last.next_global_state.clone()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeris_msgs::contract::{COMMIT, STATE};
    use aeris_msgs::{to_cdr, RosMessage};

    /// A one-UAV state of `slots` slots' episode `episode`, flown by `attempt`, with reward `reward`.
    fn state(episode: u32, slot: u32, slots: u32, attempt: u64, reward: f64) -> Vec<u8> {
        let msg = WorldState {
            episode,
            slot,
            num_uavs: 1,
            global_state: vec![slot as f32, reward as f32],
            observation_len: 1,
            joint_action: vec![0.0; 6],
            action_status: vec![0],
            reward,
            local_rewards: vec![reward],
            done: slot + 1 == slots,
            attempt,
            ..Default::default()
        };
        to_cdr(&msg).unwrap()
    }

    fn attempt(builder: &mut DatasetBuilder, episode: u32, upto: u32, slots: u32, id: u64, reward: f64) {
        for slot in 0..upto {
            builder.push(STATE, &state(episode, slot, slots, id, reward));
        }
    }

    fn commit(builder: &mut DatasetBuilder, episode: u32, id: u64) {
        let msg = EpisodeCommit { episode, attempt: id, slots: 4, ..Default::default() };
        builder.push(COMMIT, &to_cdr(&msg).unwrap());
    }

    #[test]
    fn an_episode_flown_twice_whole_keeps_the_attempt_its_commit_names() {
        // A world flew episode 0 to its last slot and died before its commit; the resumed world flew it
        // again with other actions. The bag holds both whole copies; the world's metrics count the second.
        let mut b = DatasetBuilder::default();
        attempt(&mut b, 0, 4, 4, 100, 1.0);
        attempt(&mut b, 0, 4, 4, 200, 2.0);
        commit(&mut b, 0, 200);
        let d = b.finish(false).unwrap();
        assert_eq!(d.episodes.len(), 1);
        assert_eq!(d.episodes[0].rewards, [2.0; 4], "the committed attempt, not the first whole copy");
        assert_eq!(d.report.dropped_attempts, [(0, 100, 4)]);
        assert_eq!((d.report.restarted_episodes, d.report.duplicate_states, d.report.commits), (1, 0, 1));
        // Its observations come from the kept attempt's own states.
        assert_eq!(d.episodes[0].observations[0][1], vec![2.0]);
    }

    #[test]
    fn a_commit_of_the_first_attempt_keeps_it_and_an_uncommitted_episode_is_incomplete() {
        let mut b = DatasetBuilder::default();
        attempt(&mut b, 0, 4, 4, 100, 1.0);
        commit(&mut b, 0, 100);
        attempt(&mut b, 1, 4, 4, 100, 3.0);
        // World 100 died before committing episode 1; world 200 flew part of it and died too.
        attempt(&mut b, 1, 2, 4, 200, 5.0);
        let d = b.finish(false).unwrap();
        assert_eq!(d.episodes.iter().map(|e| e.episode).collect::<Vec<_>>(), [0]);
        assert_eq!(d.report.incomplete, [(1, 2, "never committed".to_string())]);
        assert_eq!(d.report.dropped_attempts, [(1, 100, 4)]);
    }

    #[test]
    fn a_log_without_attempts_or_commits_keeps_each_episodes_last_complete_copy() {
        // Logs recorded before attempt ids: a new slot 0 starts another attempt.
        let mut b = DatasetBuilder::default();
        attempt(&mut b, 0, 2, 4, 0, 1.0);
        attempt(&mut b, 0, 4, 4, 0, 2.0);
        attempt(&mut b, 1, 4, 4, 0, 3.0);
        attempt(&mut b, 1, 4, 4, 0, 4.0);
        attempt(&mut b, 1, 1, 4, 0, 9.0);
        b.push(STATE, &state(1, 0, 4, 0, 9.0));
        let d = b.finish(false).unwrap();
        let rewards: Vec<f64> = d.episodes.iter().map(|e| e.rewards[0]).collect();
        assert_eq!(rewards, [2.0, 4.0]);
        assert_eq!(d.report.dropped_attempts, [(0, 0, 2), (1, 0, 4), (1, 0, 1), (1, 0, 1)]);
    }

    #[test]
    fn a_state_repeated_within_one_attempt_is_a_duplicate() {
        let mut b = DatasetBuilder::default();
        attempt(&mut b, 0, 4, 4, 7, 1.0);
        b.push(STATE, &state(0, 2, 4, 7, 8.0));
        commit(&mut b, 0, 7);
        let d = b.finish(false).unwrap();
        assert_eq!((d.report.duplicate_states, d.episodes[0].rewards[2]), (1, 1.0));
    }

    #[test]
    fn the_last_slot_of_an_episode_has_the_state_it_ends_in_as_its_next_state() {
        let mut b = DatasetBuilder::default();
        attempt(&mut b, 0, 3, 4, 7, 1.0);
        let mut last: WorldState = from_cdr(&state(0, 3, 4, 7, 1.0)).unwrap();
        last.next_global_state = vec![4.0, 5.0];
        b.push(STATE, &to_cdr(&last).unwrap());
        // A log without final states (before 2026-12-25): the last slot has no next state.
        attempt(&mut b, 1, 4, 4, 7, 1.0);
        let d = b.finish(false).unwrap();
        let (with, without) = (&d.episodes[0], &d.episodes[1]);
        assert_eq!(with.final_state.as_deref(), Some(&[4.0, 5.0][..]));
        assert_eq!((with.next_state(3), with.next_state(2)), (&[4.0, 5.0][..], &[3.0, 1.0][..]));
        // The observation is the state's last value (one UAV, observations of one value).
        assert_eq!((with.next_observation(0, 3), with.next_observation(0, 2)), (&[5.0][..], &[1.0][..]));
        assert!(with.has_next_state(3) && !without.has_next_state(3) && without.has_next_state(2));
        assert_eq!(without.next_state(3), without.global_states[3].as_slice());
        last.next_global_state = vec![4.0];
        let mut b = DatasetBuilder::default();
        attempt(&mut b, 0, 3, 4, 7, 1.0);
        b.push(STATE, &to_cdr(&last).unwrap());
        assert!(matches!(b.finish(false), Err(DatasetError::Inconsistent(_))), "a final state of another length");
    }

    #[test]
    fn states_of_the_older_layouts_read_with_their_missing_fields_unset() {
        // Today's payload ends with `attempt` and an empty `next_global_state` (a 4-byte length).
        let bytes = state(3, 1, 2, 0, 1.5);
        let before_next_state = bytes[..bytes.len() - 4].to_vec();
        // Without `attempt` too (and the padding before it) is the layout of 2026-12-23.
        let mut before_attempts = bytes[..bytes.len() - 12].to_vec();
        while before_attempts.last() == Some(&0) {
            before_attempts.pop();
        }
        for old in [before_next_state, before_attempts] {
            assert!(from_cdr::<WorldState>(&old).is_err(), "not today's layout");
            let read = aeris_msgs::world_state_from_cdr(&old).unwrap();
            assert_eq!((read.episode, read.slot, read.attempt, read.done, read.reward), (3, 1, 0, true, 1.5));
            assert!(read.next_global_state.is_empty());
            // Encoded again in today's layout, as the player plays it.
            let today = aeris_msgs::in_todays_layout(&WorldState::type_name(), &old).unwrap();
            assert_eq!(from_cdr::<WorldState>(&today).unwrap(), read);
        }
        assert!(matches!(
            aeris_msgs::in_todays_layout(&WorldState::type_name(), &bytes),
            Ok(std::borrow::Cow::Borrowed(_))
        ));
    }
}
