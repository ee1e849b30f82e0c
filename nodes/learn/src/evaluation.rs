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
            return Err(LearnError::Data(format!(
                "a {k}-NN support test needs more than {k} logged joint actions, the log has {n}"
            )));
        }
        if !(0.0..=100.0).contains(&percentile) {
            return Err(LearnError::InvalidConfig(format!("support percentile must be in [0, 100], got {percentile}")));
        }
        let dim = joint_actions[0].len();
        if joint_actions.iter().any(|a| a.len() != dim) {
            return Err(LearnError::Data("logged joint actions of different lengths (mixed fleet sizes?)".into()));
        }
        let flat: Vec<f32> = joint_actions.iter().flatten().map(|v| v.clamp(-1.0, 1.0)).collect();
        let actions = Tensor::from_slice(&flat).view([n as i64, dim as i64]);
        let mut support = JointActionSupport { actions, k, percentile, threshold: 0.0 };
        if let Some(threshold) = threshold {
            support.threshold = threshold;
            return Ok(support);
        }
        // Each logged action is its own nearest neighbour at distance 0: ask for the (k+1)-th.
        let mut own = support.own_kth_distances(k + 1, OWN_BLOCK);
        own.sort_by(f64::total_cmp);
        let index = ((percentile / 100.0) * (n - 1) as f64).round() as usize;
        support.threshold = own[index];
        Ok(support)
    }

    pub fn dim(&self) -> usize {
        self.actions.size()[1] as usize
    }

    /// ‖x‖² of each logged action, and the log as [−2x, ‖x‖²]ᵀ: a block of queries as [q, 1]
    /// ([`with_ones`]) times it is ‖x‖² − 2 q·x for every (q, x), the squared distance less ‖q‖².
    fn augmented_log(&self) -> (Tensor, Tensor) {
        let logged_sq = (&self.actions * &self.actions).sum_dim_intlist(1, false, Kind::Float);
        let augmented = Tensor::cat(&[&self.actions * -2.0, logged_sq.unsqueeze(1)], 1).tr().contiguous();
        (logged_sq, augmented)
    }

    /// Each logged joint action's distance to its `k`-th nearest logged one (itself included, at 0), as
    /// exact f64 differences give it. Blocks of `block.0` rows against `block.1` logged columns: squared
    /// distances from one f32 matrix product per block (as in [`Self::outside`]); per row the `k + margin`
    /// smallest are kept, merged from a block's top-k only for rows whose block minimum beats their current
    /// cutoff, so most of the n² values are touched by the product and one minimum only. The row's own
    /// block comes first: the log is in time order, so its neighbours in time give a tight cutoff early.
    /// The kept candidates are then measured in f64; a row whose f32 rounding could have left out a closer
    /// action (its k-th exact distance within [`f32_band`] of the cutoff) is measured in f64 against all.
    fn own_kth_distances(&self, k: usize, block: (i64, i64)) -> Vec<f64> {
        let (n, dim) = (self.actions.size()[0], self.dim());
        let keep = (k + 8).min(n as usize);
        let flat = Vec::<f32>::try_from(self.actions.reshape([-1])).expect("the log is f32");
        let (logged_sq, logged_aug) = self.augmented_log();
        let squares = Vec::<f32>::try_from(&logged_sq).expect("f32");
        let band = f32_band(dim);
        let exact_d2 = |a: usize, b: usize| -> f64 {
            let (x, y) = (&flat[a * dim..(a + 1) * dim], &flat[b * dim..(b + 1) * dim]);
            x.iter().zip(y).map(|(u, v)| (*u as f64 - *v as f64).powi(2)).sum()
        };
        let (rows_per_block, cols_per_block) = block;
        let blocks = (n + cols_per_block - 1) / cols_per_block;
        let mut out = Vec::with_capacity(n as usize);
        for start in (0..n).step_by(rows_per_block as usize) {
            let c = (n - start).min(rows_per_block);
            let rows_aug = with_ones(&self.actions.narrow(0, start, c));
            // best[r]: (approximate squared distance, logged index), ascending, at most `keep`.
            let mut best: Vec<Vec<(f32, usize)>> = vec![Vec::with_capacity(keep + 1); c as usize];
            let first = start / cols_per_block;
            for b in (0..blocks).map(|b| (first + b) % blocks) {
                let (col0, w) = (b * cols_per_block, (n - b * cols_per_block).min(cols_per_block));
                // ‖x‖² − 2 q·x for every (q, x) of the block; adding ‖q‖² gives the squared distance.
                let partial = tch::no_grad(|| rows_aug.matmul(&logged_aug.narrow(1, col0, w)));
                // Only rows whose block minimum beats their cutoff (the worst kept candidate; none while a
                // row has fewer) can gain a candidate; each takes the block's `keep` smallest.
                let mins = Vec::<f32>::try_from(tch::no_grad(|| partial.amin(1, false))).expect("f32");
                let gaining: Vec<i64> = (0..c as usize)
                    .filter(|&r| best[r].len() < keep || mins[r] + squares[start as usize + r] < best[r][keep - 1].0)
                    .map(|r| r as i64)
                    .collect();
                if gaining.is_empty() {
                    continue;
                }
                let (values, indices) = tch::no_grad(|| {
                    let gaining = Tensor::from_slice(&gaining);
                    partial.index_select(0, &gaining).topk(keep.min(w as usize) as i64, 1, false, true)
                });
                let values = Vec::<f32>::try_from(values.reshape([-1])).expect("f32");
                let indices = Vec::<i64>::try_from(indices.reshape([-1])).expect("i64");
                let per_row = values.len() / gaining.len();
                for (g, &r) in gaining.iter().enumerate() {
                    let (r, q2) = (r as usize, squares[start as usize + r as usize]);
                    for j in g * per_row..(g + 1) * per_row {
                        insert(&mut best[r], (values[j] + q2, (col0 + indices[j]) as usize), keep);
                    }
                }
            }
            for (r, row) in best.iter().enumerate() {
                let i = start as usize + r;
                let mut exact: Vec<f64> = row.iter().map(|&(_, j)| exact_d2(i, j)).collect();
                exact.sort_by(f64::total_cmp);
                let kth = exact[k - 1];
                // An action left out had an approximate squared distance above the cutoff, so an exact one
                // above cutoff − band: if the k-th kept is below that (or 0, as for a repeated action), none
                // left out is closer.
                let cutoff = row[row.len() - 1].0 as f64;
                let all_kept = row.len() == n as usize;
                let kth = if all_kept || kth == 0.0 || kth <= cutoff - band {
                    kth
                } else {
                    let mut all: Vec<f64> = (0..n as usize).map(|j| exact_d2(i, j)).collect();
                    all.select_nth_unstable_by(k - 1, f64::total_cmp);
                    all[k - 1]
                };
                out.push(kth.sqrt());
            }
        }
        out
    }

    /// Which query rows lie outside the support: fewer than `k` logged joint actions within the threshold,
    /// which is the same as "the k-th nearest is farther than the threshold" without selecting the k-th
    /// (the selection cost most of a support test). Squared distances come from one f32 matrix product
    /// per block of `block.0` rows × `block.1` logged columns, small enough to stay in cache; each row counts
    /// the logged actions surely within the threshold and those possibly within it (the two edges of the
    /// f32 error band), and leaves the remaining blocks once `k` are surely within, as most rows inside
    /// the support do after a block or two. A row neither surely in nor surely out after all blocks is
    /// decided from exact f64 differences, so the verdicts are those of exact distances.
    fn outside(&self, queries: &Tensor, block: (i64, i64)) -> Vec<bool> {
        let (q, n) = (queries.size()[0], self.actions.size()[0]);
        // ‖q − x‖² ≤ T² ⇔ ‖x‖² − 2 q·x ≤ T² − ‖q‖²: the left side for every (q, x) from the product of
        // [q, 1] and [−2x, ‖x‖²]ᵀ.
        let (_, logged_aug) = self.augmented_log();
        let threshold_sq = self.threshold * self.threshold;
        let band = f32_band(self.dim());
        let k = self.k as i64;
        let (rows_per_block, cols_per_block) = block;
        // The f64 copy of the log for the exact decisions, made once and only if a row needs one.
        let mut logged_f64: Option<Tensor> = None;
        let mut verdicts = Vec::with_capacity(q as usize);
        for start in (0..q).step_by(rows_per_block as usize) {
            let c = (q - start).min(rows_per_block) as usize;
            let rows = queries.narrow(0, start, c as i64);
            let (rows_aug, bound) = tch::no_grad(|| {
                let rows_sq = (&rows * &rows).sum_dim_intlist(1, false, Kind::Float);
                (with_ones(&rows), rows_sq.neg() + threshold_sq)
            });
            let (mut surely, mut possibly) = (vec![0i64; c], vec![0i64; c]);
            let mut active: Vec<i64> = (0..c as i64).collect();
            for col0 in (0..n).step_by(cols_per_block as usize) {
                if active.is_empty() {
                    break;
                }
                let w = (n - col0).min(cols_per_block);
                let (lower, upper) = tch::no_grad(|| {
                    let (a, b) = if active.len() == c {
                        (rows_aug.shallow_clone(), bound.shallow_clone())
                    } else {
                        let idx = Tensor::from_slice(&active);
                        (rows_aug.index_select(0, &idx), bound.index_select(0, &idx))
                    };
                    let partial = a.matmul(&logged_aug.narrow(1, col0, w));
                    let b = b.unsqueeze(1);
                    let count = |t: Tensor| partial.le_tensor(&t).sum_dim_intlist(1, false, Kind::Int64);
                    (count(&b - band), count(&b + band))
                });
                let lower = Vec::<i64>::try_from(lower).expect("i64 counts");
                let upper = Vec::<i64>::try_from(upper).expect("i64 counts");
                for (j, &r) in active.iter().enumerate() {
                    surely[r as usize] += lower[j];
                    possibly[r as usize] += upper[j];
                }
                active.retain(|&r| surely[r as usize] < k);
            }
            for r in 0..c {
                verdicts.push(
                    surely[r] < k
                        && (possibly[r] < k || {
                            let logged = logged_f64.get_or_insert_with(|| self.actions.to_kind(Kind::Double));
                            self.exactly_outside(logged, &rows.get(r as i64), threshold_sq)
                        }),
                );
            }
        }
        verdicts
    }

    /// `outside` for one row from f64 differences (no cancellation); `logged_f64` is the log in f64.
    fn exactly_outside(&self, logged_f64: &Tensor, row: &Tensor, threshold_sq: f64) -> bool {
        tch::no_grad(|| {
            let diff = logged_f64 - row.to_kind(Kind::Double).unsqueeze(0);
            let d2 = (&diff * &diff).sum_dim_intlist(1, false, Kind::Double);
            d2.le(threshold_sq).sum(Kind::Int64).int64_value(&[]) < self.k as i64
        })
    }

    /// The OOD ratio of `joint_actions` (flat, `dim` values each; clipped to the box, as applied).
    pub fn test(&self, joint_actions: &[f32]) -> Result<SupportSummary, LearnError> {
        let dim = self.dim();
        if joint_actions.is_empty() || !joint_actions.len().is_multiple_of(dim) {
            return Err(LearnError::Data(format!(
                "{} values are not whole joint actions of {dim}",
                joint_actions.len()
            )));
        }
        let q = (joint_actions.len() / dim) as i64;
        let clipped: Vec<f32> = joint_actions.iter().map(|v| v.clamp(-1.0, 1.0)).collect();
        let queries = Tensor::from_slice(&clipped).view([q, dim as i64]).to_device(Device::Cpu);
        let outside = self.outside(&queries, QUERY_BLOCK).iter().filter(|&&o| o).count();
        Ok(SupportSummary {
            k: self.k,
            percentile: self.percentile,
            threshold: self.threshold,
            logged_actions: self.actions.size()[0] as usize,
            tested_actions: q as usize,
            ood_ratio: outside as f64 / q as f64,
        })
    }
}

/// Blocks of [`JointActionSupport::own_kth_distances`]: 256 rows against 8,192 logged actions (8 MiB of
/// f32 per product).
const OWN_BLOCK: (i64, i64) = (256, 8192);

/// Blocks of [`JointActionSupport::outside`]: 256 query rows against 4,096 logged actions (4 MiB of f32
/// per product).
const QUERY_BLOCK: (i64, i64) = (256, 4096);

/// |f32 error| of ‖q‖² + ‖x‖² − 2 q·x for `dim` values in [−1, 1]: a few ulps of its magnitude (≤ 4 dim),
/// with a wide margin.
fn f32_band(dim: usize) -> f64 {
    64.0 * f32::EPSILON as f64 * 4.0 * dim as f64
}

/// `rows` with a column of ones appended: the query side of [`JointActionSupport::augmented_log`].
fn with_ones(rows: &Tensor) -> Tensor {
    Tensor::cat(&[rows.shallow_clone(), Tensor::ones([rows.size()[0], 1], (Kind::Float, Device::Cpu))], 1)
}

/// Puts `candidate` into the ascending `row`, keeping its `keep` smallest.
fn insert(row: &mut Vec<(f32, usize)>, candidate: (f32, usize), keep: usize) {
    if row.len() == keep && candidate.0 >= row[keep - 1].0 {
        return;
    }
    let at = row.partition_point(|c| c.0 <= candidate.0);
    row.insert(at, candidate);
    row.truncate(keep);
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
    let oracle = policy.strip_prefix(aeris_policy::ORACLE_BEAMS);
    if oracle.is_some() && world.rician_k_db.is_some() {
        return Err(LearnError::InvalidConfig(format!(
            "`{policy}`: the oracle optimizes beams for a known channel; small-scale fading (rician_k_db) \
             draws it at random"
        )));
    }
    let mut batch_policy = crate::batch_policy_from_spec(oracle.unwrap_or(policy), world)?;
    let support = support.filter(|s| s.dim() == m * aeris_msgs::layout::ACTION_SIZE);
    // The oracle's scratch world, placed at each slot's end-of-slot geometry.
    let mut scratch = oracle.map(|_| isac::World::new(world.clone())).transpose()?;
    let search = isac::BeamSearch::default();
    let mut oversee = |w: &isac::World, joint: &mut [isac::Action]| {
        if let Some(scratch) = scratch.as_mut() {
            isac::beams::oracle_beams(w, scratch, joint, &search);
        }
    };
    // Per episode, so the support test sees the joint actions in the order one-at-a-time stepping has.
    let mut applied: Vec<Vec<f32>> = vec![Vec::new(); episodes as usize];
    let mut on_slot = |e: usize, _: &isac::World, out: &isac::StepOutcome| {
        if support.is_some() {
            applied[e].extend(out.applied.iter().flatten());
        }
    };
    let reports = isac::batched_rollouts_overseen(
        world,
        batch_policy.as_mut(),
        run_seed,
        0..episodes,
        &mut oversee,
        &mut on_slot,
    )?;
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

#[cfg(test)]
mod support_tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// Whether `query`'s k-th nearest logged action is farther than `threshold`, from f64 distances.
    fn reference_outside(logged: &[Vec<f32>], query: &[f32], k: usize, threshold: f64) -> bool {
        let mut d: Vec<f64> = logged
            .iter()
            .map(|x| x.iter().zip(query).map(|(a, b)| (*a as f64 - *b as f64).powi(2)).sum::<f64>().sqrt())
            .collect();
        d.sort_by(f64::total_cmp);
        d[k - 1] > threshold
    }

    #[test]
    fn the_blocked_kth_distances_are_the_exact_ones() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let dim = 4;
        // A random walk in time order, as a log is, with repeated actions (ties at distance 0) mixed in.
        let mut at = vec![0.0f32; dim];
        let logged: Vec<Vec<f32>> = (0..1300)
            .map(|i| {
                if i % 7 != 0 {
                    at.iter_mut().for_each(|v| *v = (*v + rng.random_range(-0.1f32..0.1)).clamp(-1.0, 1.0));
                }
                at.clone()
            })
            .collect();
        let support = JointActionSupport::with_threshold(&logged, 5, 90.0, 0.0).unwrap();
        for k in [1, 6, 20] {
            let want: Vec<f64> = logged
                .iter()
                .map(|q| {
                    let mut d: Vec<f64> = logged
                        .iter()
                        .map(|x| x.iter().zip(q).map(|(a, b)| (*a as f64 - *b as f64).powi(2)).sum::<f64>())
                        .collect();
                    d.sort_by(f64::total_cmp);
                    d[k - 1].sqrt()
                })
                .collect();
            // Blocks that do not divide the log, and one block holding it all.
            for block in [(64, 100), (300, 257), (2000, 5000)] {
                assert_eq!(support.own_kth_distances(k, block), want, "k {k}, blocks {block:?}");
            }
        }
    }

    #[test]
    fn the_counting_test_decides_every_row_as_exact_distances_do() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let dim = 6;
        let logged: Vec<Vec<f32>> =
            (0..1500).map(|_| (0..dim).map(|_| rng.random_range(-1.0f32..1.0)).collect()).collect();
        let support = JointActionSupport::new(&logged, 5, 90.0).unwrap();
        // New points, and the logged ones themselves: one of them has its k-th neighbour exactly at the
        // threshold (it is the percentile's point), so ties at the threshold are tested too.
        let fresh: Vec<Vec<f32>> =
            (0..1500).map(|_| (0..dim).map(|_| rng.random_range(-1.2f32..1.2)).collect()).collect();
        for queries in [&fresh, &logged] {
            // As `test` does: actions are compared as applied, clipped to the box.
            let clipped: Vec<Vec<f32>> =
                queries.iter().map(|q| q.iter().map(|v| v.clamp(-1.0, 1.0)).collect()).collect();
            let flat: Vec<f32> = clipped.iter().flatten().copied().collect();
            let want: Vec<bool> = clipped.iter().map(|q| reference_outside(&logged, q, 5, support.threshold)).collect();
            let outside = want.iter().filter(|&&o| o).count();
            assert!(outside > 0 && outside < queries.len(), "both verdicts occur: {outside}");
            // Blocks that do not divide either side (rows leave early, some after the first block), and
            // one block holding it all.
            for block in [(100, 64), (256, 700), (4000, 4096)] {
                let got = support.outside(&Tensor::from_slice(&flat).view([queries.len() as i64, dim as i64]), block);
                let differ: Vec<usize> = (0..want.len()).filter(|&i| got[i] != want[i]).collect();
                assert!(differ.is_empty(), "blocks {block:?}: rows decided unlike exact distances: {differ:?}");
            }
        }
    }
}
