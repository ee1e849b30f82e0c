//! The critic probe: can a centralized critic rank per-UAV corrections? STAR-CRDT's candidate search and
//! trust gate act on ΔQ between a UAV's own action variants, so that is what is measured.
//!
//! Ground truth from the world model: the slot reward depends on a UAV's beam dimensions (δ₁, δ₂, ρ) only
//! through the beams formed at the positions the slot ends in, and those positions are in the log (the
//! next global state). So for a held-out logged slot, replacing one UAV's beam dimensions changes the
//! reward by an exactly computable Δr (`isac::World::slot_reward`), while the positions — and so the next
//! slot's geometry — stay as logged. A critic that ranks actions well orders its ΔQ like Δr.
//!
//! Everything here uses log data only: the held-out log episodes of the run's own split.

use super::critic::IqlCritic;
use super::data::{OfflineData, TransitionBatch};
use super::ranker::RankQuery;
use crate::LearnError;
use aeris_dataset::Dataset;
use aeris_msgs::layout::ACTION_SIZE;
use isac::{Action, World, WorldConfig};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use tch::{Device, Kind, Tensor};

const A: usize = ACTION_SIZE;
/// The beam dimensions of an action: δ₁, δ₂, ρ.
const BEAM: std::ops::Range<usize> = 3..6;
/// Perturbation scales cycled over the random variants: σ_β, σ_π of Table I, and a large move.
const SIGMAS: [f64; 3] = [0.06, 0.18, 0.5];

/// Held-out logged slots, each UAV's beam variants and their exact reward changes.
pub struct CriticProbe {
    /// Cases are (slot, UAV) pairs; each has `variants` perturbed joint actions.
    pub cases: usize,
    pub variants: usize,
    /// Normalized global state per case `[cases, S]`, and the logged next state (the slot's end positions).
    state: Tensor,
    next_state: Tensor,
    /// The flat slot index (`OfflineData` numbering) of each case.
    case_slots: Vec<usize>,
    /// Joint actions per case, the logged one first: `[cases·(variants + 1), M·6]`.
    joint: Tensor,
    /// Δr of every variant, reward units, `[cases·variants]`.
    pub delta_r: Vec<f64>,
    /// Largest |recomputed − logged| slot reward over the probed slots (how exact the ground truth is).
    pub reward_error: f64,
}

/// A ranker as the probe sees it: (Q₁, Q₂) `[N]` of its twin for the rows of a [`RankQuery`] (states,
/// logged next states — which a beam change leaves as they are — and joint actions), in the ranker's own
/// (scaled) units.
pub type TwinScores<'a> = &'a dyn Fn(&RankQuery) -> (Tensor, Tensor);

/// What the probe measured of one critic. Gains are in reward units per slot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProbeReport {
    pub cases: usize,
    pub variants: usize,
    /// Spearman(ΔQ, Δr) over every variant of every case.
    pub spearman_pooled: f64,
    /// Spearman(ΔQ, Δr) among one case's variants, averaged over cases (the ranking a search relies on).
    pub spearman_within: f64,
    /// Cases where some variant truly beats the logged action.
    pub oracle_better: f64,
    /// Mean best true gain over the variants (≥ 0: the logged action is a candidate).
    pub oracle_gain: f64,
    /// Cases where the critic's argmax (logged action included) is not the logged action.
    pub picks_non_anchor: f64,
    /// Of those picks, the fraction truly better than the logged action.
    pub pick_precision: f64,
    /// Mean ΔQ the critic claims for its non-anchor picks, and the mean Δr they realize.
    pub claimed_gain: f64,
    pub realized_gain: f64,
    /// Mean |Q₁ − Q₂| of the variants over the spread (std) of ΔQ among them: > 1 means the twins disagree
    /// more than the critic distinguishes the candidates.
    pub disagreement_over_spread: f64,
    /// The uncertainty gate ΔQ > κ·|Q₁ − Q₂| at the pick: fraction of cases it opens, the precision and
    /// realized gain of what it lets through.
    pub gate_kappa: f64,
    pub gate_opens: f64,
    pub gate_precision: f64,
    pub gate_realized_gain: f64,
    /// Realized gain per case of following the gate (0 where it stays shut): the figure κ is chosen by.
    pub gate_gain_per_case: f64,
    pub reward_error: f64,
}

impl CriticProbe {
    /// Probes `slots` held-out slots of `data` (the split `data` was built with), `variants` beam variants
    /// per UAV: the first sets δ = ρ = 0 (beams straight at the users, even split), the rest add Gaussian
    /// noise of σ ∈ {0.06, 0.18, 0.5} in turn to the logged beam dimensions.
    pub fn new(
        dataset: &Dataset,
        data: &OfflineData,
        world: &WorldConfig,
        slots: usize,
        variants: usize,
        seed: u64,
    ) -> Result<Self, LearnError> {
        super::ranker::check_slot_reward_world(data, world, "critic probe")?;
        let variants = variants.max(1);
        let m = data.num_uavs;
        // Flat index (OfflineData's numbering) → (episode, slot) of every held-out slot with a next state.
        let held_out: std::collections::HashSet<usize> = data.validation.iter().copied().collect();
        let mut candidates = Vec::new();
        let mut flat = 0usize;
        for (e, episode) in dataset.episodes.iter().enumerate().filter(|(_, e)| !e.is_empty()) {
            for t in 0..episode.len() {
                if episode.has_next_state(t) && held_out.contains(&(flat + t)) {
                    candidates.push((flat + t, e, t));
                }
            }
            flat += episode.len();
        }
        if candidates.is_empty() {
            return Err(LearnError::Data("critic probe: no held-out slot with a logged next state".into()));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x960B_E5EE);
        candidates.shuffle(&mut rng);
        candidates.truncate(slots.max(1));
        candidates.sort_unstable();

        let mut scratch = World::new(world.clone())?;
        let noise: Vec<Normal<f64>> = SIGMAS.iter().map(|s| Normal::new(0.0, *s).expect("σ > 0")).collect();
        let (mut states, mut next_states, mut joints, mut delta_r): (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f64>) =
            Default::default();
        let mut case_slots = Vec::new();
        let mut reward_error = 0.0f64;
        for &(index, e, t) in &candidates {
            let episode = &dataset.episodes[e];
            let positions = scratch.positions_in_state(episode.next_state(t)).ok_or_else(|| {
                LearnError::Data(format!(
                    "critic probe: episode {} slot {t}: state too short for {m} UAVs",
                    episode.episode
                ))
            })?;
            scratch.place(&positions);
            let logged: Vec<Action> =
                data.joint_action(index).chunks(A).map(|c| c.try_into().expect("6 values")).collect();
            let base = scratch.slot_reward(&logged).reward;
            reward_error = reward_error.max((base - episode.rewards[t]).abs());
            for uav in 0..m {
                case_slots.push(index);
                states.extend_from_slice(data.state(index));
                next_states.extend_from_slice(data.next_state(index));
                joints.extend(logged.iter().flatten());
                for v in 0..variants {
                    let mut joint = logged.clone();
                    for d in BEAM {
                        joint[uav][d] = match v {
                            0 => 0.0,
                            _ => (joint[uav][d] as f64 + noise[(v - 1) % SIGMAS.len()].sample(&mut rng))
                                .clamp(-1.0, 1.0) as f32,
                        };
                    }
                    delta_r.push(scratch.slot_reward(&joint).reward - base);
                    joints.extend(joint.iter().flatten());
                }
            }
        }
        let cases = candidates.len() * m;
        let (s, j) = (data.state_len as i64, (m * A) as i64);
        Ok(CriticProbe {
            cases,
            variants,
            state: Tensor::from_slice(&states).view([cases as i64, s]),
            next_state: Tensor::from_slice(&next_states).view([cases as i64, s]),
            case_slots,
            joint: Tensor::from_slice(&joints).view([(cases * (variants + 1)) as i64, j]),
            delta_r,
            reward_error,
        })
    }

    /// Scores `critic` (rewards scaled by `reward_scale` in training), one report per uncertainty-gate κ:
    /// the critic runs once, only the gate's figures differ between the reports.
    pub fn score(&self, critic: TwinScores, reward_scale: f64, kappas: &[f64], device: Device) -> Vec<ProbeReport> {
        let (c, p) = (self.cases as i64, self.variants as i64);
        let (q1, q2) = tch::no_grad(|| {
            let per_variant = |x: &Tensor| {
                x.unsqueeze(1).expand([c, p + 1, x.size()[1]], false).reshape([c * (p + 1), -1]).to_device(device)
            };
            let slots: Vec<usize> =
                self.case_slots.iter().flat_map(|&t| std::iter::repeat_n(t, (p + 1) as usize)).collect();
            let (state, next_state) = (per_variant(&self.state), per_variant(&self.next_state));
            critic(&RankQuery {
                slots: &slots,
                state: &state,
                next_state: &next_state,
                joint: &self.joint.to_device(device),
            })
        });
        let to_vec = |t: Tensor| {
            Vec::<f64>::try_from((t / reward_scale).to_device(Device::Cpu).to_kind(Kind::Double).view([-1]))
                .unwrap_or_default()
        };
        let score = to_vec(q1.minimum(&q2));
        let disagreement = to_vec((&q1 - &q2).abs());
        let (p, v1) = (self.variants, self.variants + 1);
        let delta_q: Vec<f64> = (0..self.cases)
            .flat_map(|i| (1..v1).map(move |v| (i, v)))
            .map(|(i, v)| score[i * v1 + v] - score[i * v1])
            .collect();

        let mut within = Vec::new();
        let (mut oracle_better, mut oracle_gain, mut spread_ratio) = (0usize, 0.0, Vec::new());
        let (mut picks, mut picks_good, mut claimed, mut realized) = (0usize, 0usize, 0.0, 0.0);
        // Per non-anchor pick: (ΔQ, |Q₁ − Q₂| there, Δr), for the gate at every κ.
        let mut picked = Vec::new();
        for i in 0..self.cases {
            let dq = &delta_q[i * p..(i + 1) * p];
            let dr = &self.delta_r[i * p..(i + 1) * p];
            if p > 1 {
                let rho = spearman(dq, dr);
                if rho.is_finite() {
                    within.push(rho);
                }
            }
            let best_true = dr.iter().copied().fold(0.0f64, f64::max);
            oracle_better += usize::from(best_true > 0.0);
            oracle_gain += best_true;
            let sd = std_dev(dq);
            let mean_disagreement = (1..v1).map(|v| disagreement[i * v1 + v]).sum::<f64>() / p as f64;
            if sd > 0.0 {
                spread_ratio.push(mean_disagreement / sd);
            }
            let (k, &top) = dq.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).expect("one variant at least");
            if top > 0.0 {
                picks += 1;
                picks_good += usize::from(dr[k] > 0.0);
                claimed += top;
                realized += dr[k];
                picked.push((top, disagreement[i * v1 + k + 1], dr[k]));
            }
        }
        let frac = |a: usize, b: usize| if b == 0 { f64::NAN } else { a as f64 / b as f64 };
        let mean = |x: f64, n: usize| if n == 0 { f64::NAN } else { x / n as f64 };
        let spearman_pooled = spearman(&delta_q, &self.delta_r);
        kappas
            .iter()
            .map(|&kappa| {
                let through: Vec<f64> =
                    picked.iter().filter(|(dq, gap, _)| *dq > kappa * gap).map(|(_, _, dr)| *dr).collect();
                let (opens, opens_good, gate_gain) =
                    (through.len(), through.iter().filter(|dr| **dr > 0.0).count(), through.iter().sum::<f64>());
                ProbeReport {
                    cases: self.cases,
                    variants: self.variants,
                    spearman_pooled,
                    spearman_within: mean(within.iter().sum(), within.len()),
                    oracle_better: frac(oracle_better, self.cases),
                    oracle_gain: mean(oracle_gain, self.cases),
                    picks_non_anchor: frac(picks, self.cases),
                    pick_precision: frac(picks_good, picks),
                    claimed_gain: mean(claimed, picks),
                    realized_gain: mean(realized, picks),
                    disagreement_over_spread: mean(spread_ratio.iter().sum(), spread_ratio.len()),
                    gate_kappa: kappa,
                    gate_opens: frac(opens, self.cases),
                    gate_precision: frac(opens_good, opens),
                    gate_realized_gain: mean(gate_gain, opens),
                    gate_gain_per_case: gate_gain / self.cases.max(1) as f64,
                    reward_error: self.reward_error,
                }
            })
            .collect()
    }
}

/// How far a fitted IQL critic has come, on the held-out transitions of its split (reward units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitPoint {
    pub steps: usize,
    /// L_Q on the training batches since the previous point.
    pub train_q_loss: f64,
    /// √mean (Q₁ − (r + γV(s')))² on the held-out transitions.
    pub held_out_td_rmse: f64,
    /// Mean Q₁ and V there.
    pub held_out_q_mean: f64,
    pub held_out_v_mean: f64,
}

impl FitPoint {
    pub const TABLE_HEADER: &'static str =
        "| IQL critic steps | train L_Q (scaled) | held-out TD RMSE | held-out mean Q | \
        held-out mean V |\n|---|---|---|---|---|";

    pub fn measure(
        critic: &IqlCritic,
        held_out: &TransitionBatch,
        reward_scale: f64,
        steps: usize,
        (loss_sum, losses): (f64, usize),
    ) -> FitPoint {
        tch::no_grad(|| {
            let y = critic.td_target(held_out);
            let q1 = critic.q.net.q1(&held_out.state, &held_out.action);
            let mean = |t: &Tensor| t.mean(Kind::Double).double_value(&[]);
            FitPoint {
                steps,
                train_q_loss: loss_sum / losses.max(1) as f64,
                held_out_td_rmse: mean(&(&q1 - &y).square()).sqrt() / reward_scale,
                held_out_q_mean: mean(&q1) / reward_scale,
                held_out_v_mean: mean(&critic.v.forward(&held_out.state)) / reward_scale,
            }
        })
    }

    pub fn table_row(&self) -> String {
        format!(
            "| {} | {:.5} | {:.3} | {:.2} | {:.2} |",
            self.steps, self.train_q_loss, self.held_out_td_rmse, self.held_out_q_mean, self.held_out_v_mean
        )
    }
}

impl ProbeReport {
    /// One Markdown table row: `| name | … |` in the order of [`ProbeReport::TABLE_HEADER`].
    pub fn table_row(&self, name: &str) -> String {
        format!(
            "| {name} | {:.3} | {:.3} | {:.2} | {:.2} | {:.4} / {:.4} | {:.2} | {:.2} / {:.2} / {:.4} | {:+.5} | \
                {:.2} / {:.4} |",
            self.spearman_pooled,
            self.spearman_within,
            self.picks_non_anchor,
            self.pick_precision,
            self.claimed_gain,
            self.realized_gain,
            self.disagreement_over_spread,
            self.gate_opens,
            self.gate_precision,
            self.gate_realized_gain,
            self.gate_gain_per_case,
            self.oracle_better,
            self.oracle_gain,
        )
    }

    pub const TABLE_HEADER: &'static str = "| critic | Spearman pooled | Spearman within | picks ≠ log | pick \
        precision | claimed / realized gain | twin gap / ΔQ spread | gate opens / precision / gain | gated gain per case | oracle better / gain |\n|---|---|---|---|---|---|---|---|---|---|";
}

/// Spearman's rank correlation (average ranks for ties); NaN when either side is constant.
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let (rx, ry) = (ranks(x), ranks(y));
    pearson(&rx, &ry)
}

fn ranks(x: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..x.len()).collect();
    order.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && x[order[j + 1]] == x[order[i]] {
            j += 1;
        }
        let average = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            r[k] = average;
        }
        i = j + 1;
    }
    r
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len().min(y.len()) as f64;
    if n < 2.0 {
        return f64::NAN;
    }
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx).powi(2);
        syy += (b - my).powi(2);
    }
    if sxx == 0.0 || syy == 0.0 {
        return f64::NAN;
    }
    sxy / (sxx * syy).sqrt()
}

fn std_dev(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::spearman;

    #[test]
    fn spearman_of_monotone_and_reversed_orders() {
        let x = [1.0, 2.0, 3.0, 4.0, 10.0];
        assert!((spearman(&x, &[0.1, 0.5, 0.7, 2.0, 3.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&x, &[5.0, 4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        // Ties get average ranks: x ranks 1, 2.5, 2.5, 4 against 1, 2, 3, 4.
        let rho = spearman(&[1.0, 2.0, 2.0, 3.0], &[1.0, 2.0, 3.0, 4.0]);
        assert!((rho - 0.9486832980505138).abs() < 1e-12, "{rho}");
        assert!(spearman(&[1.0, 1.0], &[1.0, 2.0]).is_nan());
    }
}
