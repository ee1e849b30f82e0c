//! Control-slot latency across test hosts (network namespaces, one host per actor, the world on its own):
//! observations out → all actions in → state out, at M = 3 and 6, on veth links to a kernel bridge and on
//! the userspace link emulator with no impairment, 10 ms ± 2 ms and 50 ms ± 10 ms of delay on every actor
//! link (each direction), and 10% loss on every link (each direction).
//!
//! Run (root, iproute2, /dev/net/tun): `cargo bench -p aeris-sitl --bench multihost_slot` (`-- --quick`: 50
//! slots).

use aeris_sitl::linkemu::Impairment;
use aeris_sitl::netns::HostFleet;
use aeris_sitl::*;
use std::time::Duration;

/// A link setting of one table row: which hosts get `impairment` (both directions); `None` = veth links.
struct Row {
    label: &'static str,
    links: Option<(Impairment, bool)>,
}

fn delay(ms: u64, jitter_ms: u64) -> Impairment {
    Impairment { delay: Duration::from_millis(ms), jitter: Duration::from_millis(jitter_ms), ..Default::default() }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let horizon = if quick { 50 } else { 200 };
    let rows = [
        Row { label: "veth, none", links: None },
        Row { label: "emulated, none", links: Some((Impairment::default(), false)) },
        Row { label: "10 ms ± 2 ms delay", links: Some((delay(10, 2), false)) },
        Row { label: "50 ms ± 10 ms delay", links: Some((delay(50, 10), false)) },
        Row { label: "10% loss", links: Some((Impairment { loss: 0.1, ..Default::default() }, true)) },
    ];
    println!("{:>4} {:>20} {:>8} {:>12} {:>10} {:>10}", "M", "links", "slots", "median ms", "p99 ms", "fallbacks");
    for m in [3usize, 6] {
        for (i, row) in rows.iter().enumerate() {
            let _lock = fleet_lock();
            let domain = unique_domain();
            let label = format!("b{m}{i}");
            let fleet = match &row.links {
                None => HostFleet::start(&label, m, domain),
                Some((impairment, world_too)) => {
                    let fleet = HostFleet::start_emulated(&label, m, domain, 5, false);
                    // Delay rows shape the actor links; the loss row every link, the world's included.
                    let first = if *world_too { 0 } else { 1 };
                    for h in first..=m {
                        fleet.emulator().set(h, Some(impairment.clone()), Some(impairment.clone()));
                    }
                    fleet
                }
            };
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
            let mut us: Vec<u64> = read_latencies_us(&latency).unwrap();
            us.sort_unstable();
            println!(
                "{m:>4} {:>20} {:>8} {:>12.3} {:>10.3} {:>10}",
                row.label,
                us.len(),
                percentile_ms(&us, 0.5),
                percentile_ms(&us, 0.99),
                fallbacks
            );
        }
    }
}
