//! The chaos command: a recorded M-UAV fleet across emulated hosts under a seeded random schedule of
//! faults, several at once; prints the faults per kind and what was held, survived and lost, writes the
//! table, the schedule and the run's logs and bag under --out, and exits 1 if a check failed
//! (docs/benchmarks.md "Chaos"). Needs root (network namespaces, /dev/net/tun).
//!
//! Run: `cargo bench -p aeris-sitl --bench chaos -- --seed 7 --episodes 100 --out results/chaos/DATE`;
//! `--seeds A..B` instead of `--seed` runs seeds A to B one after another and prints one row per seed and
//! the totals (`sweep.md`, each run under OUT/seedS); `--uavs M`, `--horizon T`, `--slots-per-s R`,
//! `--mean-gap-s S`, `--timeout-ms MS`.

use aeris_sitl::chaos::{run, ChaosConfig};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let number = |name: &str, default: f64| match flag(name).map(|v| v.parse::<f64>().map_err(|_| v)) {
        None => default,
        Some(Ok(v)) => v,
        Some(Err(v)) => {
            eprintln!("chaos: {name}: not a number: {v}");
            std::process::exit(2)
        }
    };
    // `--seeds A..B` sweeps the seeds A to B (inclusive), one table row each, each run under OUT/seedS.
    let seeds: Vec<u64> = match flag("--seeds") {
        Some(range) => match range.split_once("..").and_then(|(a, b)| Some((a.parse().ok()?, b.parse().ok()?))) {
            Some((a, b)) if a <= b => (a..=b).collect(),
            _ => {
                eprintln!("chaos: --seeds: expected A..B with A ≤ B, got {range}");
                std::process::exit(2)
            }
        },
        None => vec![number("--seed", 7.0) as u64],
    };
    let out = flag("--out").map(|p| aeris_sitl::workspace_root().join(p));
    let mut rows = Vec::new();
    let mut failed = false;
    for &seed in &seeds {
        let config = ChaosConfig {
            uavs: number("--uavs", 6.0) as usize,
            episodes: number("--episodes", 100.0) as u64,
            horizon: number("--horizon", 200.0) as usize,
            seed,
            slots_per_s: number("--slots-per-s", 50.0),
            mean_gap_s: number("--mean-gap-s", 3.0),
            timeout_ms: number("--timeout-ms", 200.0) as u64,
            // Relative to the workspace root, not to tests/ where cargo runs a bench.
            out: out.as_ref().map(|o| if seeds.len() > 1 { o.join(format!("seed{seed}")) } else { o.clone() }),
        };
        println!("chaos: seed {} (the same seed draws the same schedule)", config.seed);
        let report = run(config).unwrap_or_else(|e| {
            eprintln!("chaos: {e:#}");
            std::process::exit(2)
        });
        let table = report.table();
        print!("{table}");
        if let Some(out) = &report.config.out {
            if let Err(e) = std::fs::write(out.join("chaos.md"), &table) {
                eprintln!("chaos: writing {}: {e}", out.join("chaos.md").display());
            }
        }
        failed |= !report.failures().is_empty();
        rows.push(report);
    }
    if seeds.len() > 1 {
        let sweep = aeris_sitl::chaos::ChaosReport::sweep_table(&rows);
        print!("\n{sweep}");
        if let Some(out) = &out {
            if let Err(e) = std::fs::create_dir_all(out).and_then(|_| std::fs::write(out.join("sweep.md"), &sweep)) {
                eprintln!("chaos: writing {}: {e}", out.join("sweep.md").display());
            }
        }
    }
    if failed {
        std::process::exit(1);
    }
}
