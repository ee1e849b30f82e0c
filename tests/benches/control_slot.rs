//! Control-slot latency of a real fleet over DDS (world + M actor processes, heuristic policy, loopback):
//! observations out → all actions in → state out, median and p99, and episodes per second.
//!
//! Run: `cargo bench -p aeris-sitl --bench control_slot` (`-- --quick` for fewer slots).

use aeris_sitl::*;
use std::time::{Duration, Instant};

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let (episodes, horizon) = if quick { (1, 200) } else { (5, 200) };
    println!("{:>4} {:>8} {:>12} {:>10} {:>10} {:>12}", "M", "slots", "median ms", "p99 ms", "max ms", "episodes/s");
    for m in [3usize, 6, 12] {
        let dir = TempDir::new(&format!("bench{m}")).unwrap();
        let domain = unique_domain();
        let _actors = spawn_actors(domain, 0..m, &[], dir.path());
        let latency = dir.path().join("latency.txt");
        let args: Vec<String> = [
            "--uavs",
            &m.to_string(),
            "--episodes",
            &episodes.to_string(),
            "--horizon",
            &horizon.to_string(),
            "--timeout-ms",
            "5000",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain(["--ros-args".into(), "-p".into(), format!("latency_out:={}", latency.display())])
        .collect();
        let start = Instant::now();
        let mut world = spawn_world(domain, &args, &dir.path().join("world.log")).unwrap();
        let status = world.wait_for(Duration::from_secs(600)).unwrap();
        let wall = start.elapsed().as_secs_f64();
        assert!(status.success(), "{}", std::fs::read_to_string(dir.path().join("world.log")).unwrap_or_default());
        let mut us: Vec<u64> = std::fs::read_to_string(&latency).unwrap().lines().map(|l| l.parse().unwrap()).collect();
        us.sort_unstable();
        let slot_time: f64 = us.iter().sum::<u64>() as f64 / 1e6;
        println!(
            "{:>4} {:>8} {:>12.3} {:>10.3} {:>10.3} {:>12.2}",
            m,
            us.len(),
            percentile_ms(&us, 0.5),
            percentile_ms(&us, 0.99),
            *us.last().unwrap() as f64 / 1000.0,
            episodes as f64 / slot_time
        );
        eprintln!("(M = {m}: {wall:.1} s wall including start-up and discovery)");
    }
}
