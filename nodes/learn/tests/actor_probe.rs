//! `actor_probe` on the committed sample log: an actor that reads no past actions gives one error whatever
//! its window's actions are, one that reads them does not.

use aeris_bag::dataset::load_dataset;
use aeris_bag::reader::{Bag, ReadMode};
use aeris_learn::checkpoint::LearnedPolicy;
use aeris_learn::offline::actor_probe::ActorProbe;
use aeris_learn::offline::{self, OfflineConfig, OfflineData};
use std::path::PathBuf;
use tch::Device;

#[test]
fn the_probe_separates_actors_that_read_past_actions_from_those_that_do_not() {
    aeris_learn::set_threads(2);
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bags/sample_heuristic_m3");
    let dataset = load_dataset(&Bag::open(&path).unwrap(), ReadMode::Strict, false).unwrap();
    let data = OfflineData::new(&dataset, 0.3, 1).unwrap();
    let probe = ActorProbe::new(&data, 40, 1);
    assert_eq!(probe.slots.len(), 40);
    assert!(
        probe.slots.iter().all(|t| data.validation.contains(t) && data.slot_of(*t) > 0),
        "held-out slots with a past"
    );
    let base = OfflineConfig {
        gradient_steps: 150,
        validate_every: 50,
        checkpoint_every: 150,
        ..OfflineConfig::preset("smoke").unwrap()
    };
    let row = |algorithm: &str, past_actions: bool| {
        let mut cfg = base.clone();
        cfg.transformer.past_actions = past_actions;
        let out =
            std::env::temp_dir().join(format!("aeris-actor-probe-{algorithm}-{past_actions}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let outcome = offline::train(&data, algorithm, &cfg, &out, Device::Cpu, &mut |_| {}).unwrap();
        let policy = LearnedPolicy::load(&outcome.last, data.observation_len).unwrap();
        let _ = std::fs::remove_dir_all(&out);
        probe.score(algorithm, &policy, &data)
    };
    let with = row("dt", true);
    let without = row("dt", false);
    let bc = row("bc", true);
    println!("{with:?}\n{without:?}\n{bc:?}");
    for r in [&with, &without, &bc] {
        assert!(
            [r.logged_history, r.no_action_history, r.own_history].iter().all(|e| e.is_finite() && *e > 0.0),
            "{r:?}"
        );
    }
    assert!(
        (with.logged_history - with.no_action_history).abs() > 1e-6,
        "a DT with action tokens reads them: {with:?}"
    );
    assert_eq!((without.logged_history, without.logged_history), (without.no_action_history, without.own_history));
    assert_eq!((bc.logged_history, bc.logged_history), (bc.no_action_history, bc.own_history));
    let baselines = probe.baselines(&data);
    assert_eq!(baselines.len(), 2);
    assert!(baselines.iter().all(|(_, e)| e.is_finite() && *e > 0.0));
}
