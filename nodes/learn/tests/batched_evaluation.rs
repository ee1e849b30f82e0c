//! Batched evaluation (every episode in lockstep, the actor once per slot on all rows) against stepping each
//! episode alone with one policy instance per UAV: the same per-episode metrics for every actor kind (MLP,
//! Transformer with and without past-action tokens, the heuristic), on random and road mobility and a
//! larger fleet. libtorch may compute a batched matmul in another order than a single row, so actions can
//! differ in their last bits (f32: about 1e-7); every metric must agree within 1e-5 relative, and the test prints the
//! largest difference it saw.

use aeris_bag::dataset::load_dataset;
use aeris_bag::reader::{Bag, ReadMode};
use aeris_learn::offline::{self, OfflineConfig, OfflineData};
use isac::{EpisodeReport, World, WorldConfig};
use std::path::PathBuf;
use tch::Device;

fn checkpoints(dir: &std::path::Path) -> Vec<String> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let bag = Bag::open(&root.join("bags/sample_heuristic_m3")).unwrap();
    let data = OfflineData::new(&load_dataset(&bag, ReadMode::Strict, false).unwrap(), 0.3, 1).unwrap();
    let base = OfflineConfig {
        gradient_steps: 40,
        validate_every: 20,
        checkpoint_every: 40,
        ..OfflineConfig::preset("smoke").unwrap()
    };
    let mut specs = vec!["heuristic".to_string()];
    for (algorithm, past_actions) in [("bc", true), ("dt", true), ("dt", false)] {
        let mut cfg = base.clone();
        cfg.transformer.past_actions = past_actions;
        let out = dir.join(format!("{algorithm}_{past_actions}"));
        let outcome = offline::train(&data, algorithm, &cfg, &out, Device::Cpu, &mut |_| {}).unwrap();
        specs.push(outcome.last.to_str().unwrap().to_string());
    }
    specs
}

fn one_at_a_time(cfg: &WorldConfig, spec: &str, episodes: u64, seed: u64) -> Vec<EpisodeReport> {
    let mut world = World::new(cfg.clone()).unwrap();
    let mut policies: Vec<_> = (0..cfg.num_uavs).map(|_| aeris_learn::policy_from_spec(spec, cfg).unwrap()).collect();
    isac::rollouts(&mut world, &mut policies, seed, 0..episodes).unwrap()
}

fn largest_relative_difference(a: &[EpisodeReport], b: &[EpisodeReport]) -> f64 {
    let metrics = |r: &EpisodeReport| {
        [
            r.episode_return,
            r.comm_sum_rate,
            r.sensing_pass_rate,
            r.sensing_margin,
            r.collision_risk,
            r.isac_violation_cost,
        ]
    };
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| metrics(x).into_iter().zip(metrics(y)))
        .map(|(x, y)| (x - y).abs() / x.abs().max(y.abs()).max(1e-12))
        .fold(0.0, f64::max)
}

#[test]
fn batched_evaluation_gives_the_episodes_one_at_a_time_stepping_gives() {
    aeris_learn::set_threads(2);
    let dir = std::env::temp_dir().join(format!("aeris-batched-eval-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let specs = checkpoints(&dir);
    let road = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../launch_scripts/scenes/kotka_corridor.yaml");
    let worlds = [
        ("random M = 3", WorldConfig { num_uavs: 3, horizon: 40, ..Default::default() }),
        (
            "road M = 3",
            WorldConfig {
                num_uavs: 3,
                horizon: 40,
                mobility: isac::Mobility::Road,
                road_scene: Some(road),
                ..Default::default()
            },
        ),
        ("random M = 6", WorldConfig { num_uavs: 6, horizon: 40, ..Default::default() }),
    ];
    for (label, cfg) in &worlds {
        for spec in &specs {
            let alone = one_at_a_time(cfg, spec, 4, 17);
            let batched = aeris_learn::evaluation::evaluate(cfg, spec, 4, 17, None).unwrap().episodes;
            assert_eq!(batched.len(), alone.len());
            for (b, a) in batched.iter().zip(&alone) {
                assert_eq!((b.episode, b.seed, b.slots, b.num_uavs), (a.episode, a.seed, a.slots, a.num_uavs));
            }
            let worst = largest_relative_difference(&batched, &alone);
            println!("{label:<14} {spec}: largest relative difference {worst:.2e}");
            assert!(
                worst <= 1e-5,
                "{label}, {spec}: batched and one-at-a-time differ by {worst:.2e}\n{batched:#?}\n{alone:#?}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
