//! The STAR-CRDT pieces on hand-made critics: candidate set, rectification over both contexts, Lemma 1,
//! the trust coefficient in the ranker's noise units, beam-only corrections and the teacher.

use aeris_learn::nets::TwinCritic;
use aeris_learn::offline::star_crdt::{
    candidate_set, rectify, teacher, trust_coefficient, twin_gap, with_movement_of, ANCHOR,
};
use tch::{nn, Device, Kind, Tensor};

const B: i64 = 5;
const M: i64 = 3;
const S: i64 = 4;

fn rand_actions(scale: f64) -> Tensor {
    (Tensor::randn([B, M, 6], (Kind::Float, Device::Cpu)) * scale).clamp(-1.0, 1.0)
}

fn values(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.to_kind(Kind::Float).reshape([-1])).unwrap()
}

#[test]
fn candidate_set_has_two_plus_two_nr_members_all_in_the_box() {
    tch::manual_seed(1);
    // Actions at the edge of the box and a large σ: perturbations would leave it without the clip.
    let a_hat = Tensor::full([B, M, 6], 0.99, (Kind::Float, Device::Cpu));
    let a_beta = Tensor::full([B, M, 6], -0.99, (Kind::Float, Device::Cpu));
    for n_r in [0usize, 1, 4, 7] {
        let c = candidate_set(&a_hat, &a_beta, n_r, 0.5, 0.5);
        assert_eq!(c.size(), vec![B, M, 2 + 2 * n_r as i64, 6]);
        let v = values(&c);
        assert!(v.iter().all(|x| (-1.0..=1.0).contains(x)), "a candidate left the action box");
        assert!(c.select(2, 0).equal(&a_hat) && c.select(2, ANCHOR).equal(&a_beta), "â and a^β come first");
        if n_r > 0 {
            let around_hat = c.narrow(2, 2, n_r as i64);
            assert!(values(&around_hat).iter().any(|x| *x < 0.99), "perturbations around â are not all equal to it");
            assert!(values(&around_hat).contains(&1.0), "some perturbations were clipped to the box edge");
        }
    }
}

/// Q(s, a) = −‖a − g(s)‖² + (s · 1): a known concave critic with its maximum at g(s).
fn quadratic_critic(goal: Tensor) -> impl Fn(&Tensor, &Tensor) -> Tensor {
    move |s: &Tensor, a: &Tensor| {
        let n = a.size()[0];
        let g = goal.view([1, -1]).expand([n, M * 6], false);
        -(a - g).square().sum_dim_intlist(1, false, Kind::Float) + s.sum_dim_intlist(1, false, Kind::Float)
    }
}

/// `critic(s, a)` as rectify asks for it: each row names its sample in the batch.
fn by_row<'a>(
    critic: &'a dyn Fn(&Tensor, &Tensor) -> Tensor,
    state: &'a Tensor,
) -> impl Fn(&Tensor, &Tensor) -> Tensor + 'a {
    move |rows: &Tensor, a: &Tensor| critic(&state.index_select(0, rows), a)
}

#[test]
fn rectified_action_maximizes_the_critic_over_both_contexts() {
    tch::manual_seed(2);
    let goal = Tensor::rand([M * 6], (Kind::Float, Device::Cpu)) * 1.6 - 0.8;
    let critic = quadratic_critic(goal);
    let state = Tensor::randn([B, S], (Kind::Float, Device::Cpu));
    let (a_beta, a_pi) = (rand_actions(0.5), rand_actions(0.5));
    let candidates = candidate_set(&a_pi, &a_beta, 4, 0.18, 0.06);
    let r = rectify(&by_row(&critic, &state), &a_beta, &a_pi, &candidates);
    let c = candidates.size()[2];
    for b in 0..B {
        for i in 0..M {
            // Brute force: every candidate in both contexts, one joint action at a time.
            let mut best = (f64::NEG_INFINITY, 0, 0);
            for k in 0..c {
                for (chi, context) in [&a_beta, &a_pi].into_iter().enumerate() {
                    let joint = context.get(b).copy();
                    joint.get(i).copy_(&candidates.get(b).get(i).get(k));
                    let q = critic(&state.get(b).view([1, S]), &joint.view([1, M * 6])).double_value(&[0]);
                    if q > best.0 {
                        best = (q, k, chi as i64);
                    }
                }
            }
            let got = r.score.get(b).get(i).double_value(&[]);
            assert!((got - best.0).abs() < 1e-4, "sample {b} UAV {i}: score {got}, brute-force max {}", best.0);
            assert!(
                r.action.get(b).get(i).allclose(&candidates.get(b).get(i).get(best.1), 1e-6, 1e-6, false),
                "a* is the argmax candidate"
            );
        }
    }
    // When the actor's joint action sits at the critic's optimum and the logged one far from it, every
    // UAV's best candidate is found in the actor context.
    let goal = Tensor::rand([M * 6], (Kind::Float, Device::Cpu)) * 1.0 - 0.5;
    let critic = quadratic_critic(goal.shallow_clone());
    let a_pi = goal.view([1, M, 6]).expand([B, M, 6], false).copy();
    let a_beta = -a_pi.sign();
    let r = rectify(&by_row(&critic, &state), &a_beta, &a_pi, &candidate_set(&a_pi, &a_beta, 4, 0.18, 0.06));
    assert!(values(&r.context).iter().all(|c| *c == 1.0), "context {:?}", values(&r.context));
}

#[test]
fn lemma_1_the_gain_over_the_anchor_is_never_negative() {
    tch::manual_seed(3);
    // Arbitrary (random, non-concave) critics: Lemma 1 needs only that the anchor is a candidate.
    for trial in 0..10 {
        let vs = nn::VarStore::new(Device::Cpu);
        let twin = TwinCritic::new(&vs.root(), S as usize, (M * 6) as usize, &[32, 32]);
        let critic = |s: &Tensor, a: &Tensor| twin.min_q(s, a);
        let state = Tensor::randn([B, S], (Kind::Float, Device::Cpu));
        let (a_beta, a_pi) = (rand_actions(0.7), rand_actions(0.7));
        let candidates = candidate_set(&a_pi, &a_beta, 4, 0.18, 0.06);
        let r = tch::no_grad(|| rectify(&by_row(&critic, &state), &a_beta, &a_pi, &candidates));
        let gain = values(&(&r.score - &r.anchor_score));
        assert!(gain.iter().all(|g| *g >= 0.0), "trial {trial}: ΔQ over the anchor {gain:?}");
        // Q_floor is the anchor's own score in the chosen context.
        let anchor_in_both = r.scores.select(2, ANCHOR);
        let floor = anchor_in_both.gather(2, &r.context.unsqueeze(2), false).squeeze_dim(2);
        assert!(floor.allclose(&r.anchor_score, 1e-6, 1e-6, false));
    }
}

#[test]
fn trust_counts_the_gain_in_noise_units_is_zero_below_the_margin_bounded_by_tau_max_and_falls_with_distance() {
    // τ_max 0.4, margin κ = 1 noise unit, noise floor 1e-3, σ_τ 0.5.
    let t = |dq: f32, noise: f32, d2: f32| {
        let one = |v: f32| Tensor::from_slice(&[v]);
        trust_coefficient(&one(dq), &one(noise), &one(d2), 0.4, 1.0, 1e-3, 0.5).double_value(&[0])
    };
    // A gain inside the ranker's noise earns nothing, whatever the distance.
    assert_eq!(t(0.5, 1.0, 0.0), 0.0);
    assert_eq!(t(0.0, 0.1, 0.3), 0.0);
    // The same gain earns trust from a quieter ranker, and more from a quieter one still.
    assert!(t(0.5, 0.2, 0.0) > 0.0 && t(0.5, 0.2, 0.0) < t(0.5, 0.1, 0.0));
    // Never above τ_max, approaching it for gains many noise units above the margin.
    let big = t(1000.0, 1.0, 0.0);
    assert!(big > 0.399 && big <= 0.4 + 1e-6, "{big}");
    // An exact ranker (no noise: the floor) trusts any clear gain fully.
    assert!(t(0.05, 0.0, 0.0) > 0.399);
    let mut previous = f64::INFINITY;
    for d2 in [0.0f32, 0.05, 0.2, 0.5, 1.0, 3.0] {
        let v = t(3.0, 1.0, d2);
        assert!(v > 0.0 && v <= 0.4 + 1e-6 && v < previous, "trust {v} at distance² {d2} after {previous}");
        previous = v;
    }
    // Rises with the gain.
    assert!(t(1.5, 1.0, 0.1) < t(2.5, 1.0, 0.1));
}

#[test]
fn a_beam_only_correction_keeps_the_logged_movement() {
    tch::manual_seed(6);
    let (a_beta, a_pi) = (rand_actions(0.5), rand_actions(0.5));
    let candidates = with_movement_of(&candidate_set(&a_pi, &a_beta, 4, 0.18, 0.06), &a_beta.unsqueeze(2));
    let c = candidates.size()[2];
    let logged_movement = a_beta.narrow(2, 0, 3).unsqueeze(2).expand([B, M, c, 3], false);
    assert!(candidates.narrow(3, 0, 3).equal(&logged_movement), "every candidate moves as logged");
    // The beams still vary: the actor's own beams are the first candidate.
    assert!(candidates.select(2, 0).narrow(2, 3, 3).equal(&a_pi.narrow(2, 3, 3)));
}

#[test]
fn the_teacher_lies_on_the_segment_between_anchor_and_rectified_action() {
    tch::manual_seed(4);
    let (anchor, rectified) = (rand_actions(0.5), rand_actions(0.5));
    let tau = Tensor::rand([B, M], (Kind::Float, Device::Cpu)) * 0.45;
    let teach = teacher(&anchor, &rectified, &tau);
    let norm = |x: Tensor| x.square().sum_dim_intlist(-1, false, Kind::Float).sqrt();
    let (a, b, whole) = (norm(&teach - &anchor), norm(&rectified - &teach), norm(&rectified - &anchor));
    assert!((a.shallow_clone() + b).allclose(&whole, 1e-5, 1e-5, false), "the teacher is off the segment");
    assert!(a.allclose(&(&tau * &whole), 1e-5, 1e-5, false), "it sits at fraction τ from the anchor");
}

#[test]
fn the_twin_gap_is_read_at_the_pick_in_its_own_context() {
    tch::manual_seed(5);
    let goal = Tensor::rand([M * 6], (Kind::Float, Device::Cpu)) * 1.6 - 0.8;
    let critic = quadratic_critic(goal);
    // A twin whose second head is the first plus |a| summed: the gap at (s, a) is Σ|a| by construction.
    let state = Tensor::randn([B, S], (Kind::Float, Device::Cpu));
    let twins = |rows: &Tensor, a: &Tensor| {
        let q1 = critic(&state.index_select(0, rows), a);
        let q2 = &q1 + a.abs().sum_dim_intlist(1, false, Kind::Float);
        (q1, q2)
    };
    let (a_beta, a_pi) = (rand_actions(0.5), rand_actions(0.5));
    let r = rectify(&by_row(&critic, &state), &a_beta, &a_pi, &candidate_set(&a_pi, &a_beta, 4, 0.18, 0.06));
    let gap = twin_gap(&twins, &a_beta, &a_pi, &r);
    assert_eq!(gap.size(), vec![B, M]);
    for b in 0..B {
        for i in 0..M {
            let context = if r.context.int64_value(&[b, i]) == 1 { &a_pi } else { &a_beta };
            let joint = context.get(b).copy();
            joint.get(i).copy_(&r.action.get(b).get(i));
            let want = joint.abs().sum(Kind::Float).double_value(&[]);
            assert!(
                (gap.double_value(&[b, i]) - want).abs() < 1e-4,
                "case ({b}, {i}): gap {} want {want}",
                gap.double_value(&[b, i])
            );
        }
    }
}
