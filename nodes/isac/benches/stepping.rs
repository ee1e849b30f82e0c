//! World stepping throughput, single-episode and batched, at M = 3, 6, 16, 64 (one thread).
//!
//! Run: `cargo bench -p isac --bench stepping` (add `-- --quick` for a shorter run). Prints slots/s,
//! ns per UAV-slot and ns per (UAV, user) pair, the median of several repeats.

use isac::{BatchedWorld, StepOutcome, World, WorldConfig};
use std::hint::black_box;
use std::time::Instant;

fn actions(m: usize) -> Vec<[f32; 6]> {
    (0..m)
        .map(|u| {
            let t = u as f32 * 0.7;
            [t.sin(), t.cos(), 0.1, 0.2 * t.sin(), -0.3, 0.1]
        })
        .collect()
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

/// Seconds per slot stepping one episode after another.
fn single(m: usize, slots: usize) -> f64 {
    let cfg = WorldConfig::with_uavs(m);
    let mut w = World::new(cfg).unwrap();
    let joint = actions(m);
    let mut out = StepOutcome::default();
    let mut seed = 0;
    let start = Instant::now();
    for _ in 0..slots {
        if w.is_done() {
            seed += 1;
            w.reset(seed);
        }
        w.step_into(black_box(&joint), &mut out).unwrap();
        black_box(&out);
    }
    start.elapsed().as_secs_f64() / slots as f64
}

/// Seconds per slot stepping `episodes` episodes together, observations gathered into one flat buffer.
fn batched(m: usize, episodes: usize, rounds: usize) -> f64 {
    let cfg = WorldConfig::with_uavs(m);
    let mut b = BatchedWorld::new(cfg, episodes).unwrap();
    let seeds: Vec<u64> = (0..episodes as u64).collect();
    b.reset(&seeds);
    let joint: Vec<[f32; 6]> = (0..episodes).flat_map(|_| actions(m)).collect();
    let n = b.worlds()[0].observation_len();
    let mut obs = vec![0.0f32; episodes * m * n];
    let start = Instant::now();
    for round in 0..rounds {
        if b.worlds()[0].is_done() {
            let next: Vec<u64> = seeds.iter().map(|s| s + round as u64 * 1000).collect();
            b.reset(&next);
        }
        black_box(b.step(black_box(&joint)).unwrap());
        b.observations_into(&mut obs);
        black_box(&obs);
    }
    start.elapsed().as_secs_f64() / (rounds * episodes) as f64
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let repeats = if quick { 3 } else { 7 };
    // `--m 3` measures one fleet size only (for profiling).
    let args: Vec<String> = std::env::args().collect();
    let only: Option<usize> = args.iter().position(|a| a == "--m").and_then(|i| args.get(i + 1)?.parse().ok());
    println!("{:>8} {:>4} {:>14} {:>14} {:>16}", "path", "M", "slots/s", "ns/UAV-slot", "ns/(UAV,user)");
    for m in [3usize, 6, 16, 64].into_iter().filter(|m| only.is_none_or(|o| o == *m)) {
        let budget = if quick { 2e6 } else { 1e7 }; // UAV-user pairs per repeat
        let slots = ((budget / (m * 2 * m) as f64) as usize).max(50);
        for (path, secs) in [
            ("single", median((0..repeats).map(|_| single(m, slots)).collect())),
            ("batch64", median((0..repeats).map(|_| batched(m, 64, (slots / 64).max(2))).collect())),
        ] {
            println!(
                "{:>8} {:>4} {:>14.0} {:>14.1} {:>16.2}",
                path,
                m,
                1.0 / secs,
                secs * 1e9 / m as f64,
                secs * 1e9 / (m * 2 * m) as f64
            );
        }
    }
}
