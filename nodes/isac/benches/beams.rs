//! The beam search's cost on one core: the deployable local optimizer per UAV and slot (what an actor
//! node adds to its base policy's forward), the label of one logged slot (every UAV's best response and
//! the joint polish), and the oracle per slot (a simulated step and the same search). The slots are a
//! noisy heuristic's flight at M = 3, a fresh episode every 200 slots.
//!
//! Run: `cargo bench -p isac --bench beams` (add `-- --quick` for 300 slots instead of 2,000). Prints the
//! median, p99 and largest time per call in milliseconds, and the slot rewards the search evaluated.

use isac::beams::{optimum_at, oracle_beams};
use isac::{Action, BeamSearch, HeuristicPolicy, LocalBeamOptimizer, NoisyPolicy, Policy, World, WorldConfig};
use std::time::Instant;

/// The actor node's budget per slot: the world re-sends a slot's observation to a UAV that has not
/// answered after `retry_ms` (50 ms by default), well before its 1,000 ms action deadline.
const SLOT_BUDGET_MS: f64 = 50.0;

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

fn row(name: &str, mut ms: Vec<f64>, evaluations: f64) {
    ms.sort_by(f64::total_cmp);
    println!(
        "| {name} | {} | {:.3} | {:.3} | {:.3} | {:.0} |",
        ms.len(),
        quantile(&ms, 0.5),
        quantile(&ms, 0.99),
        ms[ms.len() - 1],
        evaluations
    );
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let slots = if quick { 300 } else { 2_000 };
    let cfg = WorldConfig::default();
    let search = BeamSearch::default();
    let mut world = World::new(cfg.clone()).unwrap();
    let mut scratch = World::new(cfg.clone()).unwrap();
    let mut local = LocalBeamOptimizer::new(&cfg, search).unwrap();
    let mut policies: Vec<NoisyPolicy> =
        (0..cfg.num_uavs).map(|u| NoisyPolicy::new(Box::new(HeuristicPolicy::new(&cfg)), 0.3, u as u64)).collect();
    let (mut local_ms, mut label_ms, mut oracle_ms) = (Vec::new(), Vec::new(), Vec::new());
    let mut label_evaluations = 0.0;
    let mut seed = 0;
    world.reset(seed);
    for _ in 0..slots {
        if world.is_done() {
            seed += 1;
            world.reset(seed);
        }
        let observations: Vec<Vec<f32>> = (0..cfg.num_uavs).map(|u| world.observation(u)).collect();
        let joint: Vec<Action> = policies.iter_mut().zip(&observations).map(|(p, o)| p.act(o).unwrap()).collect();
        for (o, a) in observations.iter().zip(&joint) {
            let start = Instant::now();
            std::hint::black_box(local.refine(o, a).unwrap());
            local_ms.push(start.elapsed().as_secs_f64() * 1e3);
        }
        let mut oracle = joint.clone();
        let start = Instant::now();
        oracle_beams(&world, &mut scratch, &mut oracle, &search);
        oracle_ms.push(start.elapsed().as_secs_f64() * 1e3);
        world.step(&joint).unwrap();
        let end = world.positions();
        let start = Instant::now();
        let optimum = optimum_at(&mut scratch, &end, &joint, &search);
        label_ms.push(start.elapsed().as_secs_f64() * 1e3);
        label_evaluations += optimum.evaluations as f64;
    }
    println!("beam search, one core, M = {}, {slots} slots (search {search:?})\n", cfg.num_uavs);
    println!("| call | calls | median ms | p99 ms | max ms | slot rewards per call |\n|---|---|---|---|---|---|");
    row("local optimizer, one UAV (deployable)", local_ms.clone(), f64::NAN);
    row("label of one slot, all UAVs (offline)", label_ms, label_evaluations / slots as f64);
    row("oracle, one slot (evaluation only)", oracle_ms, f64::NAN);
    let worst = local_ms.iter().copied().fold(0.0, f64::max);
    println!(
        "\nlocal optimizer: worst {worst:.3} ms per UAV and slot against the actor's {SLOT_BUDGET_MS} ms slot budget \
         (the world's first re-send): {}",
        if worst < SLOT_BUDGET_MS { "within it" } else { "OVER IT" }
    );
}
