//! A learned actor deployed as real actor nodes over DDS acts exactly as the same checkpoint in-process (the
//! evaluator and `aeris-sim`).

use aeris_learn::checkpoint::{self, Architecture, Normalization, Sidecar};
use aeris_learn::nets::{MlpActor, MlpConfig};
use aeris_learn::LearnedPolicy;
use aeris_sitl::*;
use std::time::Duration;

/// Two episodes of 3 actor nodes running `policy` with a world node over DDS: the reports and the world's log.
fn fly_over_dds(dir: &std::path::Path, policy: &str, seed: u64, horizon: usize) -> (Vec<isac::EpisodeReport>, String) {
    let domain = unique_domain();
    let _actors = spawn_actors(domain, 0..3, &["--policy", policy], dir);
    let metrics = dir.join("metrics.jsonl");
    let args: Vec<String> = [
        "--uavs",
        "3",
        "--episodes",
        "2",
        "--seed",
        &seed.to_string(),
        "--horizon",
        &horizon.to_string(),
        "--timeout-ms",
        "10000",
        "--metrics",
        metrics.to_str().unwrap(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut world = spawn_world(domain, &args, &dir.join("world.log")).unwrap();
    let status = world.wait_for(Duration::from_secs(180)).unwrap();
    let log = std::fs::read_to_string(dir.join("world.log")).unwrap_or_default();
    assert!(status.success(), "{log}");
    (read_reports(&metrics).unwrap(), log)
}

#[test]
fn actor_nodes_with_a_checkpoint_equal_its_in_process_evaluation() {
    let _lock = fleet_lock();
    let dir = TempDir::new("learned").unwrap();
    // A seeded (untrained) MLP actor is as good a checkpoint as any for this test: what matters is that
    // the same weights give the same flight in both places.
    tch::manual_seed(17);
    let vs = tch::nn::VarStore::new(tch::Device::Cpu);
    let config = MlpConfig { observation_len: 35, action_size: 6, hidden: vec![64, 64] };
    let _actor = MlpActor::new(&vs.root(), config.clone());
    let sidecar = Sidecar::new(
        Architecture::MlpActor(config),
        Normalization::identity(35),
        "test",
        serde_json::json!({"note": "seeded initialization, untrained"}),
    );
    let ckpt = checkpoint::save(&vs, &sidecar, &dir.path().join("actor")).unwrap();

    let (over_dds, log) = fly_over_dds(dir.path(), ckpt.to_str().unwrap(), 9, 100);

    aeris_learn::set_threads(1);
    let cfg = isac::WorldConfig { horizon: 100, ..Default::default() };
    let reference = in_process(&cfg, 9, 2, &|_| Box::new(LearnedPolicy::load(&ckpt, 35).unwrap()));
    println!("{}", isac::format_table(&over_dds));
    assert_eq!(over_dds, reference, "{log}");
}

#[test]
fn a_trained_star_crdt_transformer_flies_the_same_over_dds_as_in_the_evaluator() {
    let _lock = fleet_lock();
    let dir = TempDir::new("learned-dt").unwrap();
    // Train STAR-CRDT (smoke preset) on the committed sample bag, as `trainer train` does.
    aeris_learn::set_threads(2);
    let bag = aeris_bag::reader::Bag::open(&workspace_root().join("bags/sample_heuristic_m3")).unwrap();
    let dataset = aeris_bag::dataset::load_dataset(&bag, aeris_bag::reader::ReadMode::Strict, false).unwrap();
    let cfg = aeris_learn::offline::OfflineConfig::preset("smoke").unwrap();
    let mut data = aeris_learn::offline::OfflineData::new(&dataset, cfg.validation_fraction, 1).unwrap();
    aeris_learn::labels::attach_computed(&mut data, 2).unwrap();
    let outcome =
        aeris_learn::offline::train(&data, "star_crdt", &cfg, &dir.path().join("run"), tch::Device::Cpu, &mut |_| {})
            .unwrap();
    assert!(matches!(
        checkpoint::read_sidecar(&outcome.best).unwrap().architecture,
        Architecture::TransformerActor { .. }
    ));

    let policy_arg = outcome.best.to_str().unwrap().to_string();
    let (over_dds, log) = fly_over_dds(dir.path(), &policy_arg, aeris_learn::seeds::EVALUATION_RUN_SEED, 60);

    aeris_learn::set_threads(1);
    let world_cfg = isac::WorldConfig { horizon: 60, ..Default::default() };
    let evaluator =
        aeris_learn::evaluation::evaluate(&world_cfg, &policy_arg, 2, aeris_learn::seeds::EVALUATION_RUN_SEED, None)
            .unwrap();
    println!("{}", isac::format_table(&over_dds));
    assert_eq!(over_dds, evaluator.episodes, "{log}");
    // And the in-process runner a user calls, with the same checkpoint.
    let metrics = dir.path().join("sim.jsonl");
    let seed = aeris_learn::seeds::EVALUATION_RUN_SEED.to_string();
    let sim_args = ["--policy", &policy_arg, "--episodes", "2", "--seed", &seed, "--horizon", "60", "--metrics"];
    run_to_end("aeris-sim", &[&sim_args[..], &[metrics.to_str().unwrap()]].concat(), Duration::from_secs(120)).unwrap();
    assert_eq!(read_reports(&metrics).unwrap(), over_dds, "aeris-sim --policy CHECKPOINT");
}
