//! Where a history actor's predictions come from: on held-out log slots, the error of a deployed actor's
//! action against the logged one when its window carries the logged past actions (as in training), no past
//! actions, or its own past actions (as when it flies). An actor that has learned to repeat the logged
//! previous action predicts well from logged history and drifts on its own: the gap between the first and
//! the last reading measures that, and the "repeat the previous action" row says how much a log rewards it.

use super::data::{OfflineData, ReturnToGo};
use crate::checkpoint::LearnedPolicy;
use aeris_msgs::layout::ACTION_SIZE;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::Serialize;
use tch::{Device, Kind, Tensor};

/// Mean squared error per action value (averaged over the 6 dimensions) of one way of acting.
#[derive(Debug, Clone, Serialize)]
pub struct ActorProbeRow {
    pub name: String,
    /// Window carries the logged previous actions (teacher forcing, the training input).
    pub logged_history: f64,
    /// Action tokens zeroed: the observations and returns-to-go alone.
    pub no_action_history: f64,
    /// The actor's own earlier predictions as its past actions, on the logged observations.
    pub own_history: f64,
    /// As `own_history`, but conditioned on the return that really followed instead of the deployed
    /// target: how far the deployed return target moves the actions.
    pub own_history_true_return: f64,
}

/// Held-out slots (with at least one earlier slot in their episode) probed by every actor.
pub struct ActorProbe {
    pub slots: Vec<usize>,
}

impl ActorProbe {
    pub fn new(data: &OfflineData, max_slots: usize, seed: u64) -> ActorProbe {
        let mut slots: Vec<usize> = data.validation.iter().copied().filter(|&t| data.slot_of(t) > 0).collect();
        slots.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ 0xAC70_12B0));
        slots.truncate(max_slots);
        slots.sort_unstable();
        ActorProbe { slots }
    }

    fn logged(&self, data: &OfflineData) -> Tensor {
        let rows: Vec<f32> = self.slots.iter().flat_map(|&t| data.joint_action(t).iter().copied()).collect();
        Tensor::from_slice(&rows).view([self.slots.len() as i64, (data.num_uavs * ACTION_SIZE) as i64])
    }

    fn mse(pred: &Tensor, target: &Tensor) -> f64 {
        (pred.reshape(target.size()) - target).square().mean(Kind::Double).double_value(&[])
    }

    /// The trivial predictors: repeat the logged previous action, and the log's mean action.
    pub fn baselines(&self, data: &OfflineData) -> Vec<(String, f64)> {
        let target = self.logged(data);
        let previous: Vec<f32> = self.slots.iter().flat_map(|&t| data.joint_action(t - 1).iter().copied()).collect();
        let previous = Tensor::from_slice(&previous).view(target.size().as_slice());
        let mean = target.mean_dim(0, true, Kind::Float);
        vec![
            ("repeat the previous logged action".into(), Self::mse(&previous, &target)),
            ("the mean logged action".into(), Self::mse(&mean.expand_as(&target), &target)),
        ]
    }

    /// One actor's four readings (an MLP reads no history: all four are its one error).
    pub fn score(&self, name: &str, policy: &LearnedPolicy, data: &OfflineData) -> ActorProbeRow {
        let target = self.logged(data);
        let m = data.num_uavs as i64;
        let b = self.slots.len() as i64;
        let error = tch::no_grad(|| {
            if let Some(net) = policy.transformer() {
                let k = net.config.context as i64;
                let w = data.windows(&self.slots, net.config.context, ReturnToGo::Deployed, Device::Cpu);
                let hindsight = data.windows(&self.slots, net.config.context, ReturnToGo::Logged, Device::Cpu);
                let last = |rtg: &Tensor, act: &Tensor| {
                    net.forward(rtg, &w.obs, act, &w.timesteps, &w.valid, false)
                        .select(1, k - 1)
                        .reshape([b, m * ACTION_SIZE as i64])
                };
                // Each pass fixes one more position's action to the actor's own prediction there: causal
                // attention makes the prediction at j depend on actions before j only.
                let own = |rtg: &Tensor| {
                    let own = w.act.zeros_like();
                    for j in 0..k - 1 {
                        let pred = net.forward(rtg, &w.obs, &own, &w.timesteps, &w.valid, false);
                        let keep = w.valid.select(1, j).unsqueeze(-1).to_kind(Kind::Float);
                        own.select(1, j).copy_(&(pred.select(1, j) * keep));
                    }
                    own
                };
                (
                    Self::mse(&last(&w.rtg, &w.act), &target),
                    Self::mse(&last(&w.rtg, &w.act.zeros_like()), &target),
                    Self::mse(&last(&w.rtg, &own(&w.rtg)), &target),
                    Self::mse(&last(&hindsight.rtg, &own(&hindsight.rtg)), &target),
                )
            } else {
                let obs = data.observations(&self.slots, Device::Cpu);
                let e = policy.forward_normalized(&obs).map_or(f64::NAN, |pred| Self::mse(&pred, &target));
                (e, e, e, e)
            }
        });
        ActorProbeRow {
            name: name.to_string(),
            logged_history: error.0,
            no_action_history: error.1,
            own_history: error.2,
            own_history_true_return: error.3,
        }
    }
}
