//! Control-slot latency across test hosts (network namespaces and veth links, one host per actor, the world
//! on its own): observations out → all actions in → state out, at M = 3 and 6, with no added delay and with
//! 50 ms ± 10 ms of `tc netem` delay on every actor link. Where the kernel has no sch_netem the delay rows say
//! so instead of a number.
//!
//! Run (root, iproute2): `cargo bench -p aeris-sitl --bench multihost_slot` (`-- --quick`: 50 slots).

use aeris_sitl::netns::HostFleet;
use aeris_sitl::*;

fn percentile(sorted: &[u64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i] as f64 / 1000.0
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let horizon = if quick { 50 } else { 200 };
    println!(
        "{:>4} {:>20} {:>8} {:>12} {:>10} {:>10}",
        "M", "actor links", "slots", "median ms", "p99 ms", "fallbacks"
    );
    for m in [3usize, 6] {
        for delayed in [false, true] {
            let _lock = fleet_lock();
            let domain = unique_domain();
            let fleet = HostFleet::start(&format!("b{m}{}", u8::from(delayed)), m, domain);
            let label = if delayed { "50 ms ± 10 ms delay" } else { "no added delay" };
            if delayed {
                if let Err(e) = (1..=m).try_for_each(|h| fleet.net.netem(h, &["delay", "50ms", "10ms"])) {
                    println!(
                        "{m:>4} {label:>20}   unavailable here: {}",
                        format!("{e:#}").lines().next().unwrap_or("")
                    );
                    continue;
                }
            }
            let latency = fleet.dir.path().join("latency.txt");
            let args: Vec<String> = [
                "--uavs",
                &m.to_string(),
                "--episodes",
                "1",
                "--horizon",
                &horizon.to_string(),
                "--timeout-ms",
                "2000",
            ]
            .iter()
            .map(|s| s.to_string())
            .chain(["--ros-args".into(), "-p".into(), format!("latency_out:={}", latency.display())])
            .collect();
            let (reports, _, _) = fleet.run_world(domain, &args);
            let fallbacks: u64 = reports.map(|r| r.iter().map(|e| e.fallback_timeout).sum()).unwrap_or(0);
            let mut us: Vec<u64> =
                std::fs::read_to_string(&latency).unwrap().lines().map(|l| l.parse().unwrap()).collect();
            us.sort_unstable();
            println!(
                "{m:>4} {label:>20} {:>8} {:>12.3} {:>10.3} {:>10}",
                us.len(),
                percentile(&us, 0.5),
                percentile(&us, 0.99),
                fallbacks
            );
        }
    }
}
