//! The chaos command: a recorded M-UAV fleet across emulated hosts under a seeded random schedule of
//! faults, several at once; prints the faults per kind and what was held, survived and lost, writes the
//! table, the schedule and the run's logs and bag under --out, and exits 1 if a check failed
//! (docs/benchmarks.md "Chaos"). Needs root (network namespaces, /dev/net/tun).
//!
//! Run: `cargo bench -p aeris-sitl --bench chaos -- --seed 7 --episodes 100 --out results/chaos/DATE`;
//! `--uavs M`, `--horizon T`, `--slots-per-s R`, `--mean-gap-s S`, `--timeout-ms MS`.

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
    let config = ChaosConfig {
        uavs: number("--uavs", 6.0) as usize,
        episodes: number("--episodes", 100.0) as u64,
        horizon: number("--horizon", 200.0) as usize,
        seed: number("--seed", 7.0) as u64,
        slots_per_s: number("--slots-per-s", 50.0),
        mean_gap_s: number("--mean-gap-s", 3.0),
        timeout_ms: number("--timeout-ms", 200.0) as u64,
        // Relative to the workspace root, not to tests/ where cargo runs a bench.
        out: flag("--out").map(|p| aeris_sitl::workspace_root().join(p)),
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
    if !report.failures().is_empty() {
        std::process::exit(1);
    }
}
