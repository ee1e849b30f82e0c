//! Gradient steps per second of every offline algorithm at the `cpu` and `paper` presets, on the committed
//! 3-UAV sample log (real observation and state sizes), STAR-CRDT's cost per step relative to CRDT, and
//! where a STAR-CRDT step goes: the CPU-side batch assembly (sampling slots, gathering the transition batch
//! and the windows into tensors) against the whole step. Also each method's critic pre-fit step and the
//! validation critic's step, and what they add up to for one training seed of the preset (every method's
//! pre-fit, actor steps and validation critic): the compute a seed of the protocol costs before its
//! evaluations, at this thread count.
//!
//! Run: `cargo bench -p aeris-learn --bench offline_steps` (`-- --preset cpu`, `-- --threads N`,
//! `-- --quick`). A table is printed; nothing is asserted.

use aeris_bag::dataset::load_dataset;
use aeris_bag::reader::{Bag, ReadMode};
use aeris_learn::offline::data::ReturnToGo;
use aeris_learn::offline::{self, OfflineConfig, OfflineData, ALGORITHMS};
use rand::SeedableRng;
use std::time::Instant;
use tch::Device;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str| args.iter().position(|a| a == flag).and_then(|i| args.get(i + 1)).cloned();
    let quick = args.iter().any(|a| a == "--quick");
    let threads: usize = value("--threads").and_then(|t| t.parse().ok()).unwrap_or(2);
    let presets: Vec<String> = value("--preset").map_or_else(|| vec!["cpu".into(), "paper".into()], |p| vec![p]);
    aeris_learn::set_threads(threads);
    let bag = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../bags/sample_heuristic_m3");
    let dataset =
        load_dataset(&Bag::open(&bag).expect("sample bag"), ReadMode::Strict, false).expect("sample bag reads");
    println!("offline gradient steps on {} ({} threads, M = {})", bag.display(), threads, dataset.num_uavs);
    println!("{:<7} {:<14} {:>10} {:>12} {:>14}", "preset", "algorithm", "ms/step", "steps/s", "pre-fit ms");
    for preset in presets {
        let cfg = OfflineConfig::preset(&preset).expect("preset");
        let mut data = OfflineData::new(&dataset, cfg.validation_fraction, cfg.seed).expect("dataset");
        aeris_learn::labels::attach_computed(&mut data, threads).expect("beam labels");
        let mut per_step = std::collections::BTreeMap::new();
        let mut seed_s = 0.0;
        for name in ALGORITHMS {
            tch::manual_seed(0);
            let mut algo = offline::build(name, &cfg, &data, Device::Cpu).expect("algorithm");
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
            let sequence = matches!(name, "star_crdt" | "crdt" | "dt");
            let steps = match (preset.as_str(), sequence, quick) {
                ("paper", true, _) => 3,
                (_, _, true) => 5,
                (_, true, false) => 20,
                _ => 50,
            };
            algo.critic_pretrain_step(&data, &mut rng).expect("warm-up pre-fit step");
            let t = Instant::now();
            for _ in 0..steps {
                algo.critic_pretrain_step(&data, &mut rng).expect("pre-fit step");
            }
            let pre = t.elapsed().as_secs_f64() / steps as f64;
            algo.train_step(&data, &mut rng, 0.5).expect("warm-up step");
            let t = Instant::now();
            for _ in 0..steps {
                algo.train_step(&data, &mut rng, 0.5).expect("step");
            }
            let s = t.elapsed().as_secs_f64() / steps as f64;
            per_step.insert(name, s);
            seed_s += cfg.critic_pretrain_steps as f64 * pre + cfg.gradient_steps as f64 * s;
            println!("{:<7} {:<14} {:>10.1} {:>12.2} {:>14.1}", preset, name, s * 1e3, 1.0 / s, pre * 1e3);
        }
        // Every run fits its own log-only validation critic (the same one, from its own seeded stream).
        // Timed through `Validator::fit` itself, for fewer steps.
        let mut validator = offline::Validator::new(&cfg, &data, Device::Cpu).expect("validation critic");
        let reps = if quick { 5 } else { 50 };
        let fit = OfflineConfig { critic_pretrain_steps: reps, ..cfg.clone() };
        let t = Instant::now();
        validator.fit(&fit, &data, Device::Cpu);
        let validation = t.elapsed().as_secs_f64() / reps as f64;
        seed_s += ALGORITHMS.len() as f64 * cfg.critic_pretrain_steps as f64 * validation;
        println!(
            "{:<7} validation critic {:.1} ms/step; one training seed ({} methods: {} pre-fit steps, {} actor \
             steps and {} validation-critic steps each) {:.0} s of compute on {} threads",
            preset,
            validation * 1e3,
            ALGORITHMS.len(),
            cfg.critic_pretrain_steps,
            cfg.gradient_steps,
            cfg.critic_pretrain_steps,
            seed_s,
            threads
        );
        println!(
            "{:<7} STAR-CRDT / CRDT cost per step: {:.2}x (goal <= 1.5x)",
            preset,
            per_step["star_crdt"] / per_step["crdt"]
        );
        // The batches one STAR-CRDT step assembles: a transition batch for its critics, windows for its actor.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let reps = if quick { 5 } else { 50 };
        let t = Instant::now();
        for _ in 0..reps {
            let _ = data.transitions(&data.sample_transition_slots(&mut rng, cfg.batch_size), Device::Cpu);
            let slots = data.sample_slots(&mut rng, cfg.window_slots());
            let _ = data.windows(&slots, cfg.transformer.context, ReturnToGo::Logged, Device::Cpu);
        }
        let assembly = t.elapsed().as_secs_f64() / reps as f64;
        println!(
            "{:<7} STAR-CRDT batch assembly {:.2} ms of a {:.1} ms step ({:.1}%, goal <= 10%)",
            preset,
            assembly * 1e3,
            per_step["star_crdt"] * 1e3,
            100.0 * assembly / per_step["star_crdt"]
        );
    }
}
