//! The tail of the control-slot latency under 10% loss on every link (M = 3, world and actors on their own
//! hosts of the userspace link emulator): how often a slot takes longer than 100 ms … 1 s, which is what an
//! action deadline on a lossy link must cover.
//!
//! Run (root, iproute2, /dev/net/tun): `cargo run --release -p aeris-sitl --example loss_tail -- [SLOTS]`
//! (default 1,000 slots, about 100 s).

use aeris_sitl::linkemu::Impairment;
use aeris_sitl::netns::HostFleet;
use aeris_sitl::*;

fn main() {
    let slots: usize = std::env::args().nth(1).map(|s| s.parse().expect("SLOTS: a number")).unwrap_or(1000);
    let _lock = fleet_lock();
    let domain = unique_domain();
    let fleet = HostFleet::start_emulated("t", 3, domain, 11, false);
    let loss = Impairment { loss: 0.10, ..Default::default() };
    for h in 0..4 {
        fleet.emulator().set(h, Some(loss.clone()), Some(loss.clone()));
    }
    let latency = fleet.dir.path().join("latency.txt");
    let args: Vec<String> = ["--uavs", "3", "--episodes", "1", "--seed", "21", "--timeout-ms", "10000"]
        .iter()
        .map(|s| s.to_string())
        .chain(["--horizon".into(), slots.to_string()])
        .chain(["--ros-args".into(), "-p".into(), format!("latency_out:={}", latency.display())])
        .collect();
    let (reports, seconds, _) = fleet.run_world(domain, &args);
    let fallbacks: u64 = reports.expect("world metrics").iter().map(|r| r.fallback_timeout).sum();
    let us = read_latencies_us(&latency).expect("the world's latency file");
    println!("{} slots in {seconds:.1} s, {fallbacks} timeout fallbacks (10 s deadline)", us.len());
    println!("{:>10} {:>12}", "slot > ms", "fraction");
    for ms in (100..=1000).step_by(100) {
        let over = us.iter().filter(|&&u| u > ms * 1000).count();
        println!("{ms:>10} {:>12.4}", over as f64 / us.len() as f64);
    }
    println!("longest slot: {:.0} ms", us.iter().max().copied().unwrap_or(0) as f64 / 1000.0);
}
