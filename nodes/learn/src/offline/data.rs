//! The log as training tensors: normalized global states and local observations, joint actions, scaled
//! rewards, per-UAV returns-to-go, a train / validation split by episode, and the samplers every
//! algorithm draws from — slots for the actors, transitions with a logged next state for the critics, and
//! windows of K slots of each UAV's local history (Transformer actors).
//!
//! The world has no terminal state: an episode ends at the horizon, a time limit that no input of the
//! critics (or of the deployed actors) reveals. So the critics bootstrap every transition (Pardo et al.,
//! "Time Limits in Reinforcement Learning", 2018: partial-episode bootstrapping), an episode's last slot
//! toward the state the episode ends in, which the world publishes with that slot. In a log recorded
//! before it did (until 2026-12-25) the last slot has no next state and is no critic sample.

use crate::checkpoint::Normalization;
use crate::LearnError;
use aeris_dataset::Dataset;
use aeris_msgs::layout::ACTION_SIZE;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use tch::{Device, Kind, Tensor};

const A: usize = ACTION_SIZE;

/// Flat, normalized copy of a dataset. Index `t` runs over every slot of every episode.
pub struct OfflineData {
    pub num_uavs: usize,
    pub observation_len: usize,
    pub state_len: usize,
    /// Longest episode (the Transformer's timestep embedding must know every slot).
    pub horizon: usize,
    states: Vec<f32>,
    next_states: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    /// Σ_{t' ≥ t} local reward of UAV m (training targets of the return-conditioned actors).
    rtg: Vec<f32>,
    /// target_return − Σ_{t' < t} local reward: what a deployed actor conditions on at slot t.
    deployed_rtg: Vec<f32>,
    slot: Vec<usize>,
    episode_start: Vec<usize>,
    /// The raw position prefix of every slot's next state (UAVs, users, targets as the global state lays
    /// them out: `POSITIONS_PER_UAV·M + 2·(K + L)` values), for what-if evaluations at the slot's end.
    end_positions: Vec<f32>,
    end_positions_len: usize,
    /// Slots of the training episodes and of the held-out validation episodes.
    pub train: Vec<usize>,
    pub validation: Vec<usize>,
    /// The transitions whose next state the log holds: every slot, but an episode's last only where the
    /// log has the state it ends in.
    pub train_transitions: Vec<usize>,
    pub validation_transitions: Vec<usize>,
    /// The training transitions whose next slot is logged too, with the behavior's next action: the
    /// samples that fit Q of the log's own policy (SARSA targets), which an episode's last slot has not.
    pub train_behavior_transitions: Vec<usize>,
    /// Per slot: whether the log holds its next state.
    has_next_state: Vec<bool>,
    pub train_episodes: usize,
    pub validation_episodes: usize,
    pub observation_norm: Normalization,
    pub state_norm: Normalization,
    /// Statistics of the logged joint actions (M·6 values) of the training episodes: the critics scale
    /// their action input with them, as the state is scaled (see [`OfflineData::critic_action_scale`]).
    pub action_norm: Normalization,
    /// Rewards are multiplied by this (IQL's rule: horizon / (max return − min return) of the training log).
    pub reward_scale: f64,
    /// Returns-to-go are divided by this before entering a Transformer (max |local episode return|).
    pub return_scale: f64,
    /// R̂ a deployed return-conditioned actor starts from (best local episode return of the training log).
    pub target_return: f64,
    /// The world the log was recorded in: the default world with the log's fleet size unless the caller
    /// sets another (`trainer train --config/--roads`). The slot-reward ranker recomputes the logged
    /// rewards in it and refuses a world that does not reproduce them.
    pub world: isac::WorldConfig,
    /// The dataset's digest (`aeris_dataset::Dataset::digest`): what beam labels are cached under.
    pub digest: String,
    /// Beam labels, once attached ([`OfflineData::set_labels`]).
    labels: Option<AttachedLabels>,
}

/// Beam labels as training data, in the flat slot numbering.
pub(crate) struct AttachedLabels {
    /// Every slot's joint action with the labels' beams and the logged movement (the logged action where
    /// unlabelled), clipped to the box.
    pub actions: Vec<f32>,
    pub labelled: Vec<bool>,
    /// The label's slot reward over the logged beams', scaled like the rewards (≥ 0).
    pub gain: Vec<f32>,
}

/// Centralized transitions: s `[B,S]`, a `[B,M·6]`, r `[B]`, s' `[B,S]`, o `[B,M,n]`, o' `[B,M,n]`, and the
/// logged next joint action a' `[B,M·6]` (the behavior's own, for fitting Q of the log's policy).
pub struct TransitionBatch {
    pub state: Tensor,
    pub action: Tensor,
    pub reward: Tensor,
    pub next_state: Tensor,
    pub obs: Tensor,
    pub next_obs: Tensor,
    pub next_action: Tensor,
}

/// Windows of K slots ending at B sampled slots, one per UAV (row b·M + i is UAV i of slot b):
/// `rtg [B·M,K,1]`, `obs [B·M,K,n]`, `act [B·M,K,6]`, `timesteps [B·M,K]`, `valid [B·M,K]`; per window
/// position the centralized view `pos_state [B,K,S]`, `pos_action [B,K,M·6]`, `pos_valid [B,K]`; and the
/// last slot's `state [B,S]` and logged joint action `action [B,M,6]`. With beam labels attached, per
/// window position too: `label_act [B·M,K,6]` (the logged movement with the label's beams),
/// `labelled [B·M,K]` and the label's scaled gain `label_gain [B·M,K]`.
pub struct WindowBatch {
    pub rtg: Tensor,
    pub obs: Tensor,
    pub act: Tensor,
    pub timesteps: Tensor,
    pub valid: Tensor,
    pub pos_state: Tensor,
    pub pos_action: Tensor,
    pub pos_valid: Tensor,
    pub state: Tensor,
    pub action: Tensor,
    pub labels: Option<WindowLabels>,
}

/// The beam labels of a window batch's positions (see [`WindowBatch`]).
pub struct WindowLabels {
    pub act: Tensor,
    pub labelled: Tensor,
    pub gain: Tensor,
}

impl WindowBatch {
    pub fn len(&self) -> usize {
        self.state.size()[0] as usize
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Which return-to-go a window carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReturnToGo {
    /// The return that actually followed (training).
    Logged,
    /// target_return minus the rewards already observed (what the deployed actor sees).
    Deployed,
}

impl OfflineData {
    /// Splits `dataset` by episode (a seeded `validation_fraction` of them held out, at least one when
    /// there are two or more) and normalizes it from the training episodes only.
    pub fn new(dataset: &Dataset, validation_fraction: f64, seed: u64) -> Result<OfflineData, LearnError> {
        let episodes: Vec<_> = dataset.episodes.iter().filter(|e| !e.is_empty()).collect();
        check_log(dataset, &episodes)?;
        if !(0.0..1.0).contains(&validation_fraction) {
            return Err(LearnError::InvalidConfig(format!(
                "validation_fraction must be in [0, 1), got {validation_fraction}"
            )));
        }
        let validation_ids = held_out_episodes(episodes.len(), validation_fraction, seed);
        // Statistics come from the training episodes (all of them when nothing is held out).
        let is_train = |i: usize| validation_ids.is_empty() || !validation_ids.contains(&i);
        let mut d = OfflineData::empty(dataset, &episodes, validation_ids.len());
        let train_eps: Vec<_> = episodes.iter().enumerate().filter(|(i, _)| is_train(*i)).map(|(_, e)| *e).collect();
        d.fit_scales(&train_eps);
        for (i, e) in episodes.iter().enumerate() {
            d.push_episode(e, is_train(i));
        }
        if d.train_behavior_transitions.is_empty() {
            return Err(LearnError::Data(
                "the log's training episodes hold no transition with a next slot (episodes of one slot)".into(),
            ));
        }
        if d.validation.is_empty() {
            // One episode only: validate on what was trained on (said in the run's summary).
            d.validation = d.train.clone();
            d.validation_transitions = d.train_transitions.clone();
        }
        Ok(d)
    }

    /// The dataset's sizes with room for its slots, no slot yet, and identity statistics.
    fn empty(dataset: &Dataset, episodes: &[&aeris_dataset::Episode], held_out: usize) -> OfflineData {
        let (m, n, s) = (dataset.num_uavs, dataset.observation_len, dataset.state_len);
        let total: usize = episodes.iter().map(|e| e.len()).sum();
        // Every position of a global state precedes its association and observations; the count follows
        // from the state's length, the fleet and the observation length (isac::World::global_state_len).
        let ground = s.saturating_sub(m * n + 3 * m) / (m + 2);
        let end_positions_len = (3 * m + 2 * ground).min(s);
        OfflineData {
            num_uavs: m,
            observation_len: n,
            state_len: s,
            horizon: episodes.iter().map(|e| e.len()).max().unwrap_or(1),
            states: Vec::with_capacity(total * s),
            next_states: Vec::with_capacity(total * s),
            actions: Vec::with_capacity(total * m * A),
            rewards: Vec::with_capacity(total),
            obs: Vec::with_capacity(total * m * n),
            next_obs: Vec::with_capacity(total * m * n),
            rtg: Vec::with_capacity(total * m),
            deployed_rtg: Vec::with_capacity(total * m),
            slot: Vec::with_capacity(total),
            episode_start: Vec::with_capacity(total),
            end_positions: Vec::with_capacity(total * end_positions_len),
            end_positions_len,
            train: Vec::new(),
            validation: Vec::new(),
            train_transitions: Vec::new(),
            validation_transitions: Vec::new(),
            train_behavior_transitions: Vec::new(),
            has_next_state: Vec::with_capacity(total),
            train_episodes: episodes.len() - held_out,
            validation_episodes: held_out,
            observation_norm: Normalization::identity(n),
            state_norm: Normalization::identity(s),
            action_norm: Normalization::identity(m * A),
            reward_scale: 1.0,
            return_scale: 1.0,
            target_return: 0.0,
            world: isac::WorldConfig { num_uavs: m, ..Default::default() },
            digest: dataset.digest(),
            labels: None,
        }
    }

    /// The normalizations, the reward scale (IQL's horizon / return range), the return-to-go scale and the
    /// deployed actor's starting return, all from the training episodes.
    fn fit_scales(&mut self, train_eps: &[&aeris_dataset::Episode]) {
        let (m, n, s) = (self.num_uavs, self.observation_len, self.state_len);
        self.observation_norm =
            Normalization::fit(train_eps.iter().flat_map(|e| e.observations.iter().flatten().map(Vec::as_slice)), n);
        self.state_norm =
            Normalization::fit(train_eps.iter().flat_map(|e| e.global_states.iter().map(Vec::as_slice)), s);
        let clipped: Vec<Vec<f32>> = train_eps
            .iter()
            .flat_map(|e| e.joint_actions.iter().map(|a| a.iter().map(|v| v.clamp(-1.0, 1.0)).collect()))
            .collect();
        self.action_norm = Normalization::fit(clipped.iter().map(Vec::as_slice), m * A);
        let returns: Vec<f64> = train_eps.iter().map(|e| e.episode_return()).collect();
        let (lo, hi) = returns.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), r| (a.min(*r), b.max(*r)));
        let horizon = train_eps.iter().map(|e| e.len()).max().unwrap_or(1) as f64;
        self.reward_scale = if hi - lo > 1e-6 { horizon / (hi - lo) } else { 1.0 };
        let local_returns: Vec<f64> = train_eps
            .iter()
            .flat_map(|e| {
                (0..m).map(move |u| e.local_rewards.iter().map(|r| r.get(u).copied().unwrap_or(0.0)).sum::<f64>())
            })
            .collect();
        self.return_scale = local_returns.iter().fold(1.0f64, |a, r| a.max(r.abs()));
        self.target_return = local_returns.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    }

    /// Appends every slot of episode `e`, normalized, with its returns-to-go, to the training or the
    /// validation part.
    fn push_episode(&mut self, e: &aeris_dataset::Episode, train: bool) {
        let (m, start, len) = (self.num_uavs, self.rewards.len(), e.len());
        let normalize = |x: &[f32], norm: &Normalization, out: &mut Vec<f32>| {
            out.extend(x.iter().zip(norm.mean.iter().zip(&norm.std)).map(|(v, (mu, sd))| (v - mu) / (sd + 1e-3)))
        };
        let local = |t: usize, u: usize| e.local_rewards.get(t).and_then(|r| r.get(u)).copied().unwrap_or(0.0);
        // future[t][u] = Σ_{t' ≥ t} local reward of UAV u.
        let mut future = vec![vec![0.0f64; m]; len + 1];
        for t in (0..len).rev() {
            future[t] = (0..m).map(|u| future[t + 1][u] + local(t, u)).collect();
        }
        let mut spent = vec![0.0f64; m];
        for (t, rtg) in future.iter().take(len).enumerate() {
            normalize(&e.global_states[t], &self.state_norm, &mut self.states);
            normalize(e.next_state(t), &self.state_norm, &mut self.next_states);
            self.end_positions.extend_from_slice(&e.next_state(t)[..self.end_positions_len]);
            self.actions.extend(e.joint_actions[t].iter().map(|v| v.clamp(-1.0, 1.0)));
            self.rewards.push((e.rewards[t] * self.reward_scale) as f32);
            for u in 0..m {
                normalize(&e.observations[u][t], &self.observation_norm, &mut self.obs);
                normalize(e.next_observation(u, t), &self.observation_norm, &mut self.next_obs);
                self.rtg.push(rtg[u] as f32);
                self.deployed_rtg.push((self.target_return - spent[u]) as f32);
                spent[u] += local(t, u);
            }
            self.slot.push(t);
            self.episode_start.push(start);
            let (slots, transitions) = if train {
                (&mut self.train, &mut self.train_transitions)
            } else {
                (&mut self.validation, &mut self.validation_transitions)
            };
            slots.push(start + t);
            self.has_next_state.push(e.has_next_state(t));
            if e.has_next_state(t) {
                transitions.push(start + t);
            }
            if train && t + 1 < len {
                self.train_behavior_transitions.push(start + t);
            }
        }
    }

    /// Slots of the log (train and validation), the range of every flat slot index.
    pub fn slot_count(&self) -> usize {
        self.slot.len()
    }

    /// The flat slots of each episode, in the dataset's order of its non-empty episodes.
    pub fn episode_ranges(&self) -> Vec<std::ops::Range<usize>> {
        let mut ranges: Vec<std::ops::Range<usize>> = Vec::new();
        for (t, &start) in self.episode_start.iter().enumerate() {
            match ranges.last_mut() {
                Some(r) if r.start == start => r.end = t + 1,
                _ => ranges.push(start..t + 1),
            }
        }
        ranges
    }

    /// Indices (into [`Self::episode_ranges`]) of the episodes held out of training for validation.
    pub fn held_out_episodes(&self) -> Vec<usize> {
        let held_out: std::collections::BTreeSet<usize> =
            self.validation.iter().map(|&t| self.episode_start[t]).collect();
        self.episode_ranges().iter().enumerate().filter(|(_, r)| held_out.contains(&r.start)).map(|(i, _)| i).collect()
    }

    /// Makes beam labels training data: windows and [`Self::label_actions`] carry them from now on
    /// (`aeris_learn::labels::BeamLabels::attach_to` builds them for this log).
    pub(crate) fn set_labels(&mut self, labels: AttachedLabels) {
        self.labels = Some(labels);
    }

    pub fn has_labels(&self) -> bool {
        self.labels.is_some()
    }

    /// The labelled joint actions `[B,M,6]` of `slots` and whether each is labelled `[B]`: `None` without
    /// labels attached.
    pub fn label_actions(&self, slots: &[usize], device: Device) -> Option<(Tensor, Tensor)> {
        let labels = self.labels.as_ref()?;
        let width = self.num_uavs * A;
        let rows: Vec<f32> =
            slots.iter().flat_map(|&t| labels.actions[t * width..(t + 1) * width].iter().copied()).collect();
        let labelled: Vec<bool> = slots.iter().map(|&t| labels.labelled[t]).collect();
        let shape = [slots.len() as i64, self.num_uavs as i64, A as i64];
        Some((Tensor::from_slice(&rows).view(shape).to_device(device), Tensor::from_slice(&labelled).to_device(device)))
    }

    pub fn joint_action_len(&self) -> usize {
        self.num_uavs * A
    }

    /// Position of slot `t` in its episode (0 for the first slot).
    pub fn slot_of(&self, t: usize) -> usize {
        self.slot[t]
    }

    /// Logged joint action of slot `t` (clipped to the box).
    pub fn joint_action(&self, t: usize) -> &[f32] {
        &self.actions[t * self.num_uavs * A..(t + 1) * self.num_uavs * A]
    }

    /// Normalized global state of slot `t`.
    pub fn state(&self, t: usize) -> &[f32] {
        &self.states[t * self.state_len..(t + 1) * self.state_len]
    }

    /// The raw positions (the global state's position prefix) at the end of slot `t`, or None where the
    /// log lacks its next state (an episode's last slot in a log without final states).
    pub fn end_positions(&self, t: usize) -> Option<&[f32]> {
        let w = self.end_positions_len;
        self.has_next_state[t].then(|| &self.end_positions[t * w..(t + 1) * w])
    }

    /// The logged reward of slot `t`, unscaled.
    pub fn logged_reward(&self, t: usize) -> f64 {
        self.rewards[t] as f64 / self.reward_scale
    }

    /// Normalized global state after slot `t` (its own where the log lacks it, see [`Self::end_positions`]).
    pub fn next_state(&self, t: usize) -> &[f32] {
        &self.next_states[t * self.state_len..(t + 1) * self.state_len]
    }

    /// Training slots, uniformly with replacement (the actors' samples: every slot has a logged action).
    pub fn sample_slots<R: Rng>(&self, rng: &mut R, batch: usize) -> Vec<usize> {
        (0..batch).map(|_| self.train[rng.random_range(0..self.train.len())]).collect()
    }

    /// Training transitions with a logged next state, uniformly with replacement (the critics' samples).
    pub fn sample_transition_slots<R: Rng>(&self, rng: &mut R, batch: usize) -> Vec<usize> {
        (0..batch).map(|_| self.train_transitions[rng.random_range(0..self.train_transitions.len())]).collect()
    }

    /// Training transitions with the behavior's logged next action as well, uniformly with replacement
    /// (the samples of a critic fitted to the log's own policy, whose `TransitionBatch::next_action` counts).
    pub fn sample_behavior_transition_slots<R: Rng>(&self, rng: &mut R, batch: usize) -> Vec<usize> {
        let from = &self.train_behavior_transitions;
        (0..batch).map(|_| from[rng.random_range(0..from.len())]).collect()
    }

    /// (mean, scale) `[M·6]` that a joint-action critic input is standardized with: the training log's
    /// mean and std, the std floored at `floor` so that a dimension the log barely varies does not magnify
    /// the off-log actions a critic is asked about (candidates, the actor's own, CQL's uniform samples).
    pub fn critic_action_scale(&self, floor: f32) -> (Vec<f32>, Vec<f32>) {
        (self.action_norm.mean.clone(), self.action_norm.std.iter().map(|s| s.max(floor)).collect())
    }

    /// The same statistics pooled over the UAVs, for critics of one UAV's action `[6]` (OMIGA, OMAR).
    pub fn local_critic_action_scale(&self, floor: f32) -> (Vec<f32>, Vec<f32>) {
        let (m, norm) = (self.num_uavs as f32, &self.action_norm);
        let mut mean = vec![0.0f32; A];
        let mut second = vec![0.0f32; A];
        for (i, (mu, sd)) in norm.mean.iter().zip(&norm.std).enumerate() {
            mean[i % A] += mu / m;
            second[i % A] += (sd * sd + mu * mu) / m;
        }
        let scale = mean.iter().zip(&second).map(|(mu, q)| (q - mu * mu).max(0.0).sqrt().max(floor)).collect();
        (mean, scale)
    }

    /// Mean |Σ_k γ^k r_{t+k}| over the training slots, in scaled reward units: the size a converged critic's
    /// Q takes on this log (each episode's remaining rewards, so slots near the horizon count short).
    pub fn mean_abs_discounted_return(&self, gamma: f64) -> f64 {
        let mut total = 0.0;
        let mut ret = 0.0f64;
        let mut train: Vec<usize> = self.train.clone();
        train.sort_unstable();
        // Backwards over each episode: the slots of one episode are consecutive and end where the next
        // episode starts (or at the end of the log).
        for (i, &t) in train.iter().enumerate().rev() {
            let last_of_episode = i + 1 == train.len() || self.episode_start[train[i + 1]] != self.episode_start[t];
            ret = self.rewards[t] as f64 + if last_of_episode { 0.0 } else { gamma * ret };
            total += ret.abs();
        }
        total / train.len().max(1) as f64
    }

    pub fn transitions(&self, slots: &[usize], device: Device) -> TransitionBatch {
        let (m, n, s) = (self.num_uavs, self.observation_len, self.state_len);
        let b = slots.len() as i64;
        let gather = |src: &[f32], width: usize| -> Vec<f32> {
            slots.iter().flat_map(|&t| src[t * width..(t + 1) * width].iter().copied()).collect()
        };
        let t = |v: Vec<f32>, shape: &[i64]| Tensor::from_slice(&v).view(shape).to_device(device);
        let next_actions: Vec<f32> = slots
            .iter()
            .flat_map(|&t| {
                let next = if t + 1 < self.slot.len() && self.episode_start[t + 1] == self.episode_start[t] {
                    t + 1
                } else {
                    t
                };
                self.joint_action(next).iter().copied()
            })
            .collect();
        TransitionBatch {
            state: t(gather(&self.states, s), &[b, s as i64]),
            action: t(gather(&self.actions, m * A), &[b, (m * A) as i64]),
            reward: t(gather(&self.rewards, 1), &[b]),
            next_state: t(gather(&self.next_states, s), &[b, s as i64]),
            obs: t(gather(&self.obs, m * n), &[b, m as i64, n as i64]),
            next_obs: t(gather(&self.next_obs, m * n), &[b, m as i64, n as i64]),
            next_action: t(next_actions, &[b, (m * A) as i64]),
        }
    }

    /// Normalized logged next states `[B,S]` of `slots`.
    pub fn next_states(&self, slots: &[usize], device: Device) -> Tensor {
        let rows: Vec<f32> = slots.iter().flat_map(|&t| self.next_state(t).iter().copied()).collect();
        Tensor::from_slice(&rows).view([slots.len() as i64, self.state_len as i64]).to_device(device)
    }

    /// Normalized local observations `[B,M,n]` of `slots`.
    pub fn observations(&self, slots: &[usize], device: Device) -> Tensor {
        let width = self.num_uavs * self.observation_len;
        let rows: Vec<f32> = slots.iter().flat_map(|&t| self.obs[t * width..(t + 1) * width].iter().copied()).collect();
        Tensor::from_slice(&rows)
            .view([slots.len() as i64, self.num_uavs as i64, self.observation_len as i64])
            .to_device(device)
    }

    /// Windows of `context` slots ending at each of `slots`, left-padded at an episode's start.
    pub fn windows(&self, slots: &[usize], context: usize, rtg: ReturnToGo, device: Device) -> WindowBatch {
        let (m, n, s, k) = (self.num_uavs, self.observation_len, self.state_len, context);
        let b = slots.len();
        let mut rtgs = vec![0.0f32; b * m * k];
        let mut obs = vec![0.0f32; b * m * k * n];
        let mut act = vec![0.0f32; b * m * k * A];
        let mut ts = vec![0i64; b * m * k];
        let mut valid = vec![false; b * m * k];
        let mut pos_state = vec![0.0f32; b * k * s];
        let mut pos_action = vec![0.0f32; b * k * m * A];
        let mut pos_valid = vec![false; b * k];
        let source = match rtg {
            ReturnToGo::Logged => &self.rtg,
            ReturnToGo::Deployed => &self.deployed_rtg,
        };
        let labels = self.labels.as_ref();
        let rows_with_labels = if labels.is_some() { b * m * k } else { 0 };
        let mut label_act = vec![0.0f32; rows_with_labels * A];
        let mut labelled = vec![false; rows_with_labels];
        let mut label_gain = vec![0.0f32; rows_with_labels];
        let scale = self.return_scale as f32;
        for (bi, &end) in slots.iter().enumerate() {
            let first = end.saturating_sub(k - 1).max(self.episode_start[end]);
            let pad = k - (end - first + 1);
            for (j, t) in (first..=end).enumerate() {
                let p = pad + j;
                pos_valid[bi * k + p] = true;
                pos_state[(bi * k + p) * s..(bi * k + p + 1) * s].copy_from_slice(self.state(t));
                pos_action[(bi * k + p) * m * A..(bi * k + p + 1) * m * A].copy_from_slice(self.joint_action(t));
                for u in 0..m {
                    let w = bi * m + u;
                    let row = w * k + p;
                    rtgs[row] = source[t * m + u] / scale;
                    obs[row * n..(row + 1) * n].copy_from_slice(&self.obs[(t * m + u) * n..(t * m + u + 1) * n]);
                    act[row * A..(row + 1) * A].copy_from_slice(&self.actions[(t * m + u) * A..(t * m + u + 1) * A]);
                    ts[row] = self.slot[t] as i64;
                    valid[row] = true;
                    if let Some(l) = labels {
                        label_act[row * A..(row + 1) * A]
                            .copy_from_slice(&l.actions[(t * m + u) * A..(t * m + u + 1) * A]);
                        labelled[row] = l.labelled[t];
                        label_gain[row] = l.gain[t];
                    }
                }
            }
        }
        let (b, m, k, n, s) = (b as i64, m as i64, k as i64, n as i64, s as i64);
        let f = |v: &[f32], shape: &[i64]| Tensor::from_slice(v).view(shape).to_device(device);
        let last_state: Vec<f32> = slots.iter().flat_map(|&t| self.state(t).iter().copied()).collect();
        let last_action: Vec<f32> = slots.iter().flat_map(|&t| self.joint_action(t).iter().copied()).collect();
        WindowBatch {
            rtg: f(&rtgs, &[b * m, k, 1]),
            obs: f(&obs, &[b * m, k, n]),
            act: f(&act, &[b * m, k, A as i64]),
            timesteps: Tensor::from_slice(&ts).view([b * m, k]).to_device(device),
            valid: Tensor::from_slice(&valid).view([b * m, k]).to_device(device),
            pos_state: f(&pos_state, &[b, k, s]),
            pos_action: f(&pos_action, &[b, k, m * A as i64]),
            pos_valid: Tensor::from_slice(&pos_valid).view([b, k]).to_device(device),
            state: f(&last_state, &[b, s]),
            action: f(&last_action, &[b, m, A as i64]),
            labels: labels.map(|_| WindowLabels {
                act: f(&label_act, &[b * m, k, A as i64]),
                labelled: Tensor::from_slice(&labelled).view([b * m, k]).to_device(device),
                gain: f(&label_gain, &[b * m, k]),
            }),
        }
    }

    /// A fixed, seeded subset of the validation slots (at most `count`), in slot order.
    pub fn validation_slots(&self, count: usize, seed: u64) -> Vec<usize> {
        let mut v = self.validation.clone();
        v.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x0A11_DA7E));
        v.truncate(count.max(1));
        v.sort_unstable();
        v
    }
}

/// Mean of `x` over the positions where `mask` is true (`mask` broadcasts against `x`).
pub fn masked_mean(x: &Tensor, mask: &Tensor) -> Tensor {
    let m = mask.to_kind(Kind::Float);
    let m = if m.dim() < x.dim() { m.unsqueeze(-1).expand_as(x) } else { m };
    (x * &m).sum(Kind::Float) / m.sum(Kind::Float).clamp_min(1.0)
}

/// Refuses a log with no complete episode, degenerate sizes, or an episode whose fleet, vectors or values
/// do not fit the log's.
fn check_log(dataset: &Dataset, episodes: &[&aeris_dataset::Episode]) -> Result<(), LearnError> {
    if episodes.is_empty() {
        return Err(LearnError::Data("the log holds no complete episode to train on".into()));
    }
    let (m, n, s) = (dataset.num_uavs, dataset.observation_len, dataset.state_len);
    if m == 0 || n == 0 || s == 0 {
        return Err(LearnError::Data(format!(
            "the log's sizes are degenerate: {m} UAVs, {n} observation features, state of {s}"
        )));
    }
    for e in episodes {
        let episode = e.episode;
        if e.num_uavs != m || e.observations.len() != m {
            return Err(LearnError::Data(format!(
                "episode {episode} has {} UAVs, the log {m}: train on logs of one fleet size",
                e.num_uavs
            )));
        }
        let bad_action = e.joint_actions.iter().find(|a| a.len() != m * A || a.iter().any(|v| !v.is_finite()));
        if let Some(a) = bad_action {
            return Err(LearnError::Data(format!(
                "episode {episode}: a joint action of {} values (expected {}) or with non-finite values",
                a.len(),
                m * A
            )));
        }
        if e.global_states.iter().any(|g| g.len() != s) || e.observations.iter().flatten().any(|o| o.len() != n) {
            return Err(LearnError::Data(format!("episode {episode}: a state or observation of the wrong length")));
        }
        if e.rewards.iter().any(|r| !r.is_finite()) {
            return Err(LearnError::Data(format!("episode {episode}: non-finite reward")));
        }
    }
    Ok(())
}

/// The indices of the episodes held out for validation: a seeded `fraction` of `count`, at least one and
/// never all (none of a single episode).
fn held_out_episodes(count: usize, fraction: f64, seed: u64) -> std::collections::BTreeSet<usize> {
    let mut order: Vec<usize> = (0..count).collect();
    order.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_5011));
    let held_out = if count < 2 { 0 } else { ((count as f64 * fraction).ceil() as usize).clamp(1, count - 1) };
    order[..held_out].iter().copied().collect()
}
