//! Properties of the world model that must hold for any action sequence.

use isac::{resolve_action, ActionStatus, World, WorldConfig, FALLBACK_ACTION};
use proptest::prelude::*;

fn any_action() -> impl Strategy<Value = [f32; 6]> {
    // Mostly in range, often far outside it, to exercise clamping.
    proptest::array::uniform6(prop_oneof![4 => -1.0f32..1.0, 1 => -1e30f32..1e30])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn invariants_hold_for_any_finite_actions(
        seed in any::<u64>(),
        m in 1usize..7,
        actions in proptest::collection::vec(any_action(), 1..40),
    ) {
        let cfg = WorldConfig { num_uavs: m, horizon: 40, ..Default::default() };
        let mut w = World::new(cfg.clone()).unwrap();
        w.reset(seed);
        let mut before = w.uav_positions().to_vec();
        for a in &actions {
            let joint = vec![*a; m];
            let out = w.step(&joint).unwrap();
            for (uav, q) in w.uav_positions().iter().enumerate() {
                prop_assert!((0.0..=cfg.area_x).contains(&q.x) && (0.0..=cfg.area_y).contains(&q.y));
                prop_assert!((cfg.altitude_min..=cfg.altitude_max).contains(&q.z));
                prop_assert!((q - before[uav]).norm() <= cfg.uav_max_displacement + 1e-9);
                prop_assert!(w.transmit_power(uav) <= cfg.max_power * (1.0 + 1e-12));
                let served = w.served_users(uav);
                prop_assert!(served.len() <= cfg.users_per_uav());
                prop_assert!(w.sensed_targets(uav).len() <= cfg.targets_per_uav());
            }
            let mut users: Vec<usize> = (0..m).flat_map(|u| w.served_users(u).to_vec()).collect();
            users.sort();
            prop_assert_eq!(users, (0..cfg.num_users()).collect::<Vec<_>>());
            for applied in &out.applied {
                prop_assert!(applied.iter().all(|v| (-1.0..=1.0).contains(v)));
            }
            prop_assert!(out.reward.is_finite() && out.sum_rate.is_finite() && out.margin_sum.is_finite());
            prop_assert!(out.local_rewards.iter().all(|r| r.is_finite()));
            prop_assert!(w.global_state().iter().all(|v| v.is_finite()));
            for uav in 0..m {
                prop_assert!(w.observation(uav).iter().all(|v| v.is_finite()));
            }
            before = w.uav_positions().to_vec();
        }
    }

    #[test]
    fn out_of_range_values_are_clamped(raw in proptest::array::uniform6(-1e6f32..1e6)) {
        let (applied, status) = resolve_action(&raw);
        prop_assert_eq!(status, ActionStatus::Accepted);
        for (a, r) in applied.iter().zip(raw) {
            prop_assert_eq!(*a, r.clamp(-1.0, 1.0));
        }
    }

    #[test]
    fn a_non_finite_value_rejects_the_whole_action(
        mut raw in proptest::array::uniform6(-2.0f32..2.0),
        index in 0usize..6,
        bad in prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY)],
    ) {
        raw[index] = bad;
        let mut w = World::new(WorldConfig::with_uavs(2)).unwrap();
        w.reset(3);
        let out = w.step(&[raw, [0.5; 6]]).unwrap();
        prop_assert_eq!(out.status[0], ActionStatus::NonFinite);
        prop_assert_eq!(out.applied[0], FALLBACK_ACTION);
        prop_assert_eq!(out.status[1], ActionStatus::Accepted);
        prop_assert!(out.reward.is_finite());
    }
}
