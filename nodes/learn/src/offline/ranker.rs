//! Rankers: what STAR-CRDT's candidate search and the critic probe ask — "at this logged slot, which of
//! these joint actions is better, and how sure are you?" Each answers with a twin of scores (Q₁, Q₂) in
//! scaled reward units: the search maximizes min(Q₁, Q₂), the trust gate reads |Q₁ − Q₂| as the ranker's
//! own noise. A new ranker is one type here and one probe row.
//!
//! - [`RankerKind::Iql`]: the paper's centralized critic, min_j Q̄_j(s, a) of the IQL twins.
//! - [`RankerKind::RewardModel`]: Q decomposed as r̂_j(s, a) + γ·V(s′) with a learned one-step reward model
//!   (twin heads) and the IQL value of the logged next state.
//! - [`RankerKind::RewardEnsemble`]: the same with an ensemble of reward models, scored pessimistically as
//!   (mean − std, mean + std) over the members, so min is a lower confidence bound and the gap is 2 std.
//! - [`RankerKind::SlotReward`]: the exact slot reward of the ISAC world model at the logged end-of-slot
//!   geometry, plus γ·V(s′). Not the paper's method: it uses the reward function, which is part of the
//!   problem definition, and the positions the centralized log holds.
//!
//! The slot-reward forms (every ranker but IQL) hold the next state as logged, so they rank what a beam
//! change does (δ₁, δ₂, ρ move no UAV) and nothing about movement: [`RankerKind::ranks_movement`] says so.

use super::config::OfflineConfig;
pub use super::config::RankerKind;
use super::critic::{IqlCritic, RewardModel};
use super::data::{OfflineData, TransitionBatch};
use crate::LearnError;
use aeris_msgs::layout::ACTION_SIZE;
use isac::{Action, SlotPositions, World};
use std::cell::RefCell;
use tch::{Device, Kind, Tensor};

/// Rows to rank: the flat slot index of each row (`OfflineData` numbering), its normalized state and
/// logged next state `[N,S]`, and the joint action `[N,M·6]` to score there.
pub struct RankQuery<'a> {
    pub slots: &'a [usize],
    pub state: &'a Tensor,
    pub next_state: &'a Tensor,
    pub joint: &'a Tensor,
}

/// The learned parts a ranker may own besides the IQL critic, trained on the log like a critic.
pub struct RankerModels {
    pub reward: Vec<RewardModel>,
}

impl RankerModels {
    /// Members for `kind`: none for IQL and the slot reward, one reward model, or `ensemble` of them.
    pub fn new(
        kind: RankerKind,
        ensemble: usize,
        data: &OfflineData,
        cfg: &OfflineConfig,
        device: Device,
    ) -> Result<Self, LearnError> {
        let count = match kind {
            RankerKind::RewardModel => 1,
            RankerKind::RewardEnsemble => ensemble.max(2),
            RankerKind::Iql | RankerKind::SlotReward => 0,
        };
        let reward = (0..count).map(|_| RewardModel::new(data, cfg, false, device)).collect::<Result<_, _>>()?;
        Ok(RankerModels { reward })
    }

    /// One regression step of every member, each on its own batch (an ensemble's members must not see
    /// the same samples in the same order, or they stay one model).
    pub fn update(&mut self, batches: &mut dyn FnMut() -> TransitionBatch) -> f64 {
        let mut total = 0.0;
        for r in &mut self.reward {
            total += r.update(&batches());
        }
        total / self.reward.len().max(1) as f64
    }

    pub fn stores(&self) -> Vec<(String, &tch::nn::VarStore)> {
        self.reward.iter().enumerate().map(|(i, r)| (format!("reward{i}"), &r.vs)).collect()
    }

    pub fn stores_mut(&mut self) -> Vec<(String, &mut tch::nn::VarStore)> {
        self.reward.iter_mut().enumerate().map(|(i, r)| (format!("reward{i}"), &mut r.vs)).collect()
    }
}

/// Whether `world` can recompute the slot rewards of `data`'s log: the same fleet size, and no
/// small-scale fading (which would make the slot reward a random draw). `user` names the caller in the
/// error.
pub(crate) fn check_slot_reward_world(
    data: &OfflineData,
    world: &isac::WorldConfig,
    user: &str,
) -> Result<(), LearnError> {
    if world.rician_k_db.is_some() {
        return Err(LearnError::Data(format!(
            "{user}: small-scale fading makes the slot reward random; use a world without rician_k_db"
        )));
    }
    if world.num_uavs != data.num_uavs {
        return Err(LearnError::Data(format!(
            "{user}: the world has {} UAVs, the log {}",
            world.num_uavs, data.num_uavs
        )));
    }
    Ok(())
}

/// The exact slot reward at a logged slot's end positions: the positions of every logged next state,
/// recovered from the dataset's raw states.
pub struct SlotRewardModel {
    world: RefCell<World>,
    /// End-of-slot positions per flat slot (None for an episode's last slot, whose next state the log
    /// lacks).
    positions: Vec<Option<SlotPositions>>,
    reward_scale: f64,
}

impl SlotRewardModel {
    /// The world model of `world` (the one the log was recorded in), checked against the log: the
    /// recomputed reward of the logged joint action must match the logged reward to 1e-3 on every slot
    /// with a logged next state.
    pub fn new(data: &OfflineData, world: &isac::WorldConfig) -> Result<Self, LearnError> {
        check_slot_reward_world(data, world, "slot-reward ranker")?;
        let mut scratch = World::new(world.clone())?;
        let slots = data.slot_count();
        let mut positions = Vec::with_capacity(slots);
        let mut worst = 0.0f64;
        for t in 0..slots {
            let Some(raw) = data.end_positions(t) else {
                positions.push(None);
                continue;
            };
            let p = scratch.positions_in_state(raw).ok_or_else(|| {
                LearnError::Data(format!("slot-reward ranker: slot {t}: state too short for this world"))
            })?;
            scratch.place(&p);
            let logged: Vec<Action> =
                data.joint_action(t).chunks(ACTION_SIZE).map(|c| std::array::from_fn(|i| c[i])).collect();
            worst = worst.max((scratch.slot_reward(&logged).reward - data.logged_reward(t)).abs());
            positions.push(Some(p));
        }
        if worst > 1e-3 {
            return Err(LearnError::Data(format!(
                "slot-reward ranker: this world config recomputes the log's rewards only to within {worst:.3e}; \
                 give the world config the log was recorded with"
            )));
        }
        Ok(SlotRewardModel { world: RefCell::new(scratch), positions, reward_scale: data.reward_scale })
    }

    /// r(s′, a) in scaled reward units `[N]` (rows of an episode's last slot score 0: no geometry logged).
    pub fn rewards(&self, slots: &[usize], joint: &Tensor) -> Tensor {
        let n = slots.len();
        let values =
            Vec::<f32>::try_from(joint.to_device(Device::Cpu).to_kind(Kind::Float).reshape([-1])).unwrap_or_default();
        let width = values.len() / n.max(1);
        let mut out = vec![0.0f32; n];
        // Rows of one slot are placed once: sort by slot, keep the order for the output.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&i| slots[i]);
        let mut world = self.world.borrow_mut();
        let mut placed = usize::MAX;
        for i in order {
            let Some(p) = self.positions.get(slots[i]).and_then(Option::as_ref) else { continue };
            if placed != slots[i] {
                world.place(p);
                placed = slots[i];
            }
            let actions: Vec<Action> = values[i * width..(i + 1) * width]
                .chunks(ACTION_SIZE)
                .map(|c| std::array::from_fn(|d| c[d].clamp(-1.0, 1.0)))
                .collect();
            out[i] = (world.slot_reward(&actions).reward * self.reward_scale) as f32;
        }
        Tensor::from_slice(&out).to_device(joint.device())
    }
}

/// A ranker: a kind and what it reads.
pub struct Ranker<'a> {
    pub kind: RankerKind,
    pub critic: &'a IqlCritic,
    pub models: &'a RankerModels,
    pub slot_reward: Option<&'a SlotRewardModel>,
    pub gamma: f64,
}

impl Ranker<'_> {
    /// (Q₁, Q₂) `[N]` of every row, scaled reward units.
    pub fn twin_scores(&self, q: &RankQuery) -> (Tensor, Tensor) {
        let future = || self.critic.v.forward(q.next_state) * self.gamma;
        match self.kind {
            RankerKind::Iql => self.critic.twins(q.state, q.joint),
            RankerKind::RewardModel => {
                let (r1, r2) = self.models.reward[0].forward(q.state, q.next_state, q.joint);
                let v = future();
                (r1 + &v, r2 + v)
            }
            RankerKind::RewardEnsemble => {
                let members: Vec<Tensor> = self
                    .models
                    .reward
                    .iter()
                    .map(|r| {
                        let (a, b) = r.forward(q.state, q.next_state, q.joint);
                        (a + b) * 0.5
                    })
                    .collect();
                let stacked = Tensor::stack(&members, 0);
                let (mean, std) = (stacked.mean_dim(0, false, Kind::Float), stacked.std_dim(0, true, false));
                let v = future();
                (&mean - &std + &v, mean + std + v)
            }
            RankerKind::SlotReward => {
                let exact = self
                    .slot_reward
                    .expect("a slot-reward ranker is built with its world model")
                    .rewards(q.slots, q.joint)
                    + future();
                (exact.shallow_clone(), exact)
            }
        }
    }

    /// min(Q₁, Q₂).
    pub fn score(&self, q: &RankQuery) -> Tensor {
        let (a, b) = self.twin_scores(q);
        a.minimum(&b)
    }
}
