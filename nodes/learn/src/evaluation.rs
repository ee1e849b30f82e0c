//! Evaluation of any policy (a checkpoint, the heuristic) on held-out episodes, and the joint-action support
//! diagnostic of paper Fig. 1b / Fig. 5: the fraction of the joint actions a policy takes that lie outside
//! the log's support by a k-nearest-neighbour test.

use crate::LearnError;
use isac::{EpisodeReport, WorldConfig};
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

/// The log's joint actions and the k-NN distance below which a joint action counts as supported: the
/// `percentile` of the log's own k-NN distances (each logged action to its k nearest *other* logged ones).
pub struct JointActionSupport {
    actions: Tensor,
    pub k: usize,
    pub percentile: f64,
    pub threshold: f64,
}

/// What a support test found, for the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SupportSummary {
    pub k: usize,
    pub percentile: f64,
    pub threshold: f64,
    pub logged_actions: usize,
    pub tested_actions: usize,
    /// Fraction of tested joint actions whose k-NN distance to the log exceeds the threshold.
    pub ood_ratio: f64,
}

impl JointActionSupport {
    /// `joint_actions`: every logged joint action (each `dim` values, clipped to the box as applied).
    pub fn new(joint_actions: &[Vec<f32>], k: usize, percentile: f64) -> Result<Self, LearnError> {
        Self::build(joint_actions, k, percentile, None)
    }

    /// [`Self::new`] with the threshold already known (a cached result of `new` on the same log, k and
    /// percentile): the log's own k-NN distances cost O(n²) and do not change between evaluations.
    pub fn with_threshold(
        joint_actions: &[Vec<f32>],
        k: usize,
        percentile: f64,
        threshold: f64,
    ) -> Result<Self, LearnError> {
        Self::build(joint_actions, k, percentile, Some(threshold))
    }

    fn build(
        joint_actions: &[Vec<f32>],
        k: usize,
        percentile: f64,
        threshold: Option<f64>,
    ) -> Result<Self, LearnError> {
        let n = joint_actions.len();
        if k == 0 || n <= k {
            return Err(LearnError::Other(format!(
                "a {k}-NN support test needs more than {k} logged joint actions, the log has {n}"
            )));
        }
        if !(0.0..=100.0).contains(&percentile) {
            return Err(LearnError::Other(format!("support percentile must be in [0, 100], got {percentile}")));
        }
        let dim = joint_actions[0].len();
        if joint_actions.iter().any(|a| a.len() != dim) {
            return Err(LearnError::Other("logged joint actions of different lengths (mixed fleet sizes?)".into()));
        }
        let flat: Vec<f32> = joint_actions.iter().flatten().map(|v| v.clamp(-1.0, 1.0)).collect();
        let actions = Tensor::from_slice(&flat).view([n as i64, dim as i64]);
        let mut support = JointActionSupport { actions, k, percentile, threshold: 0.0 };
        if let Some(threshold) = threshold {
            support.threshold = threshold;
            return Ok(support);
        }
        // Each logged action is its own nearest neighbour at distance 0: ask for the (k+1)-th.
        let own = support.kth_distance(&support.actions.shallow_clone(), k + 1);
        let sorted = own.sort(0, false).0;
        let index = ((percentile / 100.0) * (n - 1) as f64).round() as i64;
        support.threshold = sorted.double_value(&[index]);
        Ok(support)
    }

    pub fn dim(&self) -> usize {
        self.actions.size()[1] as usize
    }

    /// Distance of each query row to its `k`-th nearest logged joint action, in chunks (memory stays small).
    fn kth_distance(&self, queries: &Tensor, k: usize) -> Tensor {
        let q = queries.size()[0];
        let chunks: Vec<Tensor> = (0..q)
            .step_by(1024)
            .map(|start| {
                let rows = queries.narrow(0, start, (q - start).min(1024));
                tch::no_grad(|| Tensor::cdist(&rows, &self.actions, 2.0, None).kthvalue(k as i64, 1, false).0)
            })
            .collect();
        Tensor::cat(&chunks, 0)
    }

    /// The OOD ratio of `joint_actions` (flat, `dim` values each).
    pub fn test(&self, joint_actions: &[f32]) -> Result<SupportSummary, LearnError> {
        let dim = self.dim();
        if joint_actions.is_empty() || !joint_actions.len().is_multiple_of(dim) {
            return Err(LearnError::Other(format!(
                "{} values are not whole joint actions of {dim}",
                joint_actions.len()
            )));
        }
        let q = (joint_actions.len() / dim) as i64;
        let d =
            self.kth_distance(&Tensor::from_slice(joint_actions).view([q, dim as i64]).to_device(Device::Cpu), self.k);
        let outside = d.gt(self.threshold).to_kind(Kind::Float).mean(Kind::Float).double_value(&[]);
        Ok(SupportSummary {
            k: self.k,
            percentile: self.percentile,
            threshold: self.threshold,
            logged_actions: self.actions.size()[0] as usize,
            tested_actions: q as usize,
            ood_ratio: outside,
        })
    }
}

/// One policy on held-out episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// `heuristic` or the checkpoint path.
    pub policy: String,
    pub num_uavs: usize,
    pub run_seed: u64,
    pub episodes: Vec<EpisodeReport>,
    /// Present when a support log of the same fleet size was given.
    pub support: Option<SupportSummary>,
    pub seconds: f64,
}

/// Runs `policy` on episodes `0..episodes` of run seed `run_seed`, all of them in lockstep with the policy
/// acting once per slot on every (episode, UAV) row (`isac::batched_rollouts`); with `support`, also tests
/// every applied joint action against the log.
pub fn evaluate(
    world: &WorldConfig,
    policy: &str,
    episodes: u64,
    run_seed: u64,
    support: Option<&JointActionSupport>,
) -> Result<Evaluation, LearnError> {
    let started = std::time::Instant::now();
    let m = world.num_uavs;
    let mut batch_policy = crate::batch_policy_from_spec(policy, world)?;
    let support = support.filter(|s| s.dim() == m * aeris_msgs::layout::ACTION_SIZE);
    // Per episode, so the support test sees the joint actions in the order one-at-a-time stepping has.
    let mut applied: Vec<Vec<f32>> = vec![Vec::new(); episodes as usize];
    let reports = isac::batched_rollouts(world, batch_policy.as_mut(), run_seed, 0..episodes, &mut |e, _, out| {
        if support.is_some() {
            applied[e].extend(out.applied.iter().flatten());
        }
    })
    .map_err(|e| LearnError::Other(e.to_string()))?;
    let applied: Vec<f32> = applied.concat();
    let support = support.map(|s| s.test(&applied)).transpose()?;
    Ok(Evaluation {
        policy: policy.to_string(),
        num_uavs: m,
        run_seed,
        episodes: reports,
        support,
        seconds: started.elapsed().as_secs_f64(),
    })
}
