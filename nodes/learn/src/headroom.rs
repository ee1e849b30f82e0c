//! How much return a log leaves in its beams, and how much of that a policy's beams take (`trainer
//! headroom`). Beams move nothing, so with a log's movement replayed the slot rewards add up exactly: the
//! open-loop return of "logged movement + the labels' beams" ([`crate::labels`]) against the logged
//! return is the log's beam headroom, and "logged movement + a policy's beams at the log's states" the
//! share of it that policy captures. Everything is computed with the world model's slot reward at the
//! logged end-of-slot geometry; an episode's last slot, whose end the log lacks, counts as logged.

use crate::labels::BeamLabels;
use crate::offline::OfflineData;
use crate::LearnError;
use aeris_dataset::Dataset;
use aeris_msgs::layout::ACTION_SIZE;
use isac::{Action, World};
use serde::{Deserialize, Serialize};

/// One episode's open-loop returns.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeReturns {
    /// Index of the episode among the log's non-empty ones (the dataset's order).
    pub index: usize,
    pub logged: f64,
    /// Every UAV's best response to the others' logged beams, applied together.
    pub best_responses: f64,
    /// The labels (after the joint polish).
    pub labels: f64,
}

/// The open-loop returns of every episode of `data` under its `labels`.
pub fn episode_returns(data: &OfflineData, labels: &BeamLabels) -> Vec<EpisodeReturns> {
    data.episode_ranges()
        .into_iter()
        .enumerate()
        .map(|(index, range)| EpisodeReturns {
            index,
            logged: labels.logged_reward[range.clone()].iter().sum(),
            best_responses: labels.best_response_reward[range.clone()].iter().sum(),
            labels: labels.label_reward[range].iter().sum(),
        })
        .collect()
}

/// The open-loop return of "logged movement + `spec`'s beams" on each episode of `episodes` (indices
/// into the dataset's non-empty episodes): the policy acts on each UAV's logged observations in order,
/// as if it had flown the log, and its beams are scored at the logged end-of-slot geometry. All chosen
/// episodes act in one batched call per slot (they share the horizon; shorter ones are padded with their
/// last observation and not scored past their end).
pub fn policy_returns(
    dataset: &Dataset,
    data: &OfflineData,
    labels: &BeamLabels,
    spec: &str,
    episodes: &[usize],
) -> Result<Vec<f64>, LearnError> {
    let world_cfg = &data.world;
    let m = data.num_uavs;
    let episodes_in_log: Vec<_> = dataset.episodes.iter().filter(|e| !e.is_empty()).collect();
    let ranges = data.episode_ranges();
    let mut policy = crate::batch_policy_from_spec(spec, world_cfg)?;
    let n = data.observation_len;
    let horizon = episodes.iter().map(|&i| episodes_in_log[i].len()).max().unwrap_or(0);
    policy.reset_rows(episodes.len() * m);
    let mut scratch = World::new(world_cfg.clone())?;
    let mut observations = vec![0.0f32; episodes.len() * m * n];
    let mut actions = vec![isac::FALLBACK_ACTION; episodes.len() * m];
    let mut returns = vec![0.0f64; episodes.len()];
    for t in 0..horizon {
        for (row, &i) in episodes.iter().enumerate() {
            let e = episodes_in_log[i];
            for uav in 0..m {
                let o = &e.observations[uav][t.min(e.len() - 1)];
                observations[(row * m + uav) * n..(row * m + uav + 1) * n].copy_from_slice(o);
            }
        }
        policy.act_rows(&observations, &mut actions)?;
        for (row, &i) in episodes.iter().enumerate() {
            let slot = ranges[i].start + t;
            if t >= ranges[i].len() {
                continue;
            }
            let Some(raw) = data.end_positions(slot).filter(|_| labels.labelled[slot]) else {
                returns[row] += labels.logged_reward[slot];
                continue;
            };
            let end = scratch
                .positions_in_state(raw)
                .ok_or_else(|| LearnError::Data(format!("headroom: slot {slot}: state too short for this world")))?;
            let joint: Vec<Action> = data
                .joint_action(slot)
                .chunks(ACTION_SIZE)
                .zip(&actions[row * m..(row + 1) * m])
                .map(|(logged, own)| std::array::from_fn(|d| if d < 3 { logged[d] } else { own[d].clamp(-1.0, 1.0) }))
                .collect();
            scratch.place(&end);
            let reward = scratch.slot_reward(&joint).reward;
            if !reward.is_finite() {
                return Err(LearnError::Data(format!("headroom: `{spec}` gave a non-finite beam at slot {slot}")));
            }
            returns[row] += reward;
        }
    }
    Ok(returns)
}

/// The share of the labels' gain over the logged beams that `returns` (per episode, in `episodes`'
/// order) captures: Σ(policy − logged) / Σ(labels − logged) over those episodes.
pub fn captured_share(log: &[EpisodeReturns], episodes: &[usize], returns: &[f64]) -> f64 {
    let (mut gained, mut headroom) = (0.0, 0.0);
    for (&i, r) in episodes.iter().zip(returns) {
        gained += r - log[i].logged;
        headroom += log[i].labels - log[i].logged;
    }
    gained / headroom
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_share_is_the_gain_over_the_headroom_summed_over_episodes() {
        let log = vec![
            EpisodeReturns { index: 0, logged: 10.0, best_responses: 15.0, labels: 20.0 },
            EpisodeReturns { index: 1, logged: 5.0, best_responses: 6.0, labels: 15.0 },
        ];
        assert_eq!(captured_share(&log, &[0, 1], &[15.0, 10.0]), 0.5);
        assert_eq!(captured_share(&log, &[1], &[5.0]), 0.0);
        assert_eq!(captured_share(&log, &[0], &[20.0]), 1.0);
    }
}
