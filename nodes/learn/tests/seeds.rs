//! The protocol's stages draw disjoint simulator episodes: TD3 training, TD3 validation, the log and the
//! held-out evaluation. A shared run seed or a hash collision would leak one stage into another.

use aeris_learn::seeds::{protocol_episodes, LOG_RUN_SEED, RESERVED_RUN_SEEDS, TD3_TRAINING_RUN_SEED};
use aeris_learn::td3::Td3Config;
use std::collections::HashMap;

#[test]
fn every_stage_draws_its_own_episodes() {
    let paper = Td3Config::preset("paper").unwrap();
    let horizon = isac::WorldConfig::default().horizon as u64;
    // TD3 starts an episode in every parallel slot and one more each time one ends.
    let td3_episodes = paper.total_slots as u64 / horizon + paper.parallel_episodes as u64;
    let stages = protocol_episodes(td3_episodes, (paper.eval_episodes + paper.confirm_episodes) as u64);
    let mut run_seeds = HashMap::new();
    for s in &stages {
        assert!(s.episodes > 0, "{} draws no episode", s.stage);
        if let Some(other) = run_seeds.insert(s.run_seed, s.stage) {
            panic!("{} and {other} share run seed {}", s.stage, s.run_seed);
        }
    }
    let mut owner: HashMap<u64, &str> = HashMap::new();
    for s in &stages {
        for e in 0..s.episodes {
            if let Some(other) = owner.insert(isac::episode_seed(s.run_seed, e), s.stage) {
                panic!("episode {e} of {} is also an episode of {other}", s.stage);
            }
        }
    }
    assert_eq!(owner.len() as u64, stages.iter().map(|s| s.episodes).sum::<u64>());
}

#[test]
fn td3_defaults_to_its_training_seed_and_refuses_the_others() {
    for preset in ["smoke", "cpu", "paper"] {
        assert_eq!(Td3Config::preset(preset).unwrap().seed, TD3_TRAINING_RUN_SEED);
    }
    for (stage, seed) in RESERVED_RUN_SEEDS {
        let err = Td3Config { seed, ..Td3Config::default() }.validate().unwrap_err().to_string();
        assert!(err.contains(stage), "{err}");
    }
}

#[test]
fn collect_script_logs_on_the_log_seed() {
    // collect.sh's default --seed is the plan's log run seed, which `trainer plan` prints.
    let shell = aeris_learn::plan::ExperimentPlan::preset("cpu").unwrap().to_shell();
    assert!(shell.lines().any(|l| l == format!("log_run_seed={LOG_RUN_SEED}")), "{shell}");
    let script =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch_scripts/collect.sh")).unwrap();
    assert!(script.contains(r#"plan=$("$root/target/release/trainer" plan --preset "$preset")"#), "reads the plan");
    assert!(script.contains(r#": "${seed:=$log_run_seed}""#), "collect.sh's default --seed is the plan's log run seed");
}
