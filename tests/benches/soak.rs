//! The soak command: a 6-UAV fleet over DDS with a splitting recorder and an echo subscriber for as many
//! episodes as asked, every process sampled from /proc; prints the table (and writes it, the samples' plot
//! and the run's logs under --out) and exits 1 if a target was missed (docs/benchmarks.md "Soak").
//!
//! Run: `cargo bench -p aeris-sitl --bench soak -- --episodes 5000 --out results/soak/DATE` (over an hour
//! here); `--uavs M`, `--horizon T`, `--split-mb MB` (or `--no-split`: one file), `--window-slots N`,
//! `--sample-s S`.

use aeris_sitl::soak::{run, SoakConfig, SoakTargets};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let flag = |name: &str| args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).cloned();
    let number = |name: &str, default: f64| {
        flag(name).map_or(default, |v| v.parse().unwrap_or_else(|_| panic!("{name}: not a number: {v}")))
    };
    let config = SoakConfig {
        uavs: number("--uavs", 6.0) as usize,
        episodes: number("--episodes", 5000.0) as u64,
        horizon: number("--horizon", 200.0) as usize,
        split_mb: (!args.iter().any(|a| a == "--no-split")).then(|| number("--split-mb", 100.0) as u64),
        window_slots: number("--window-slots", 50_000.0) as u64,
        sample_s: number("--sample-s", 5.0),
        // Relative to the workspace root, not to tests/ where cargo runs a bench.
        out: flag("--out").map(|p| aeris_sitl::workspace_root().join(p)),
        targets: SoakTargets::HOUR,
    };
    let report = run(config).unwrap_or_else(|e| {
        eprintln!("soak: {e:#}");
        std::process::exit(2)
    });
    print!("{}", report.table());
    if !report.failures().is_empty() {
        std::process::exit(1);
    }
}
