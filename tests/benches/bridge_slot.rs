//! Does a Foxglove client slow the lockstep? Control-slot latency of a real 3-UAV fleet over DDS (world
//! publishing its scene markers, heuristic actors) without the bridge, with the bridge and no client,
//! with a client subscribed to every channel and reading, and with a client that subscribes to every
//! channel and then stops reading (its queue fills and the SDK drops its oldest messages).
//!
//! Run: `cargo bench -p aeris-sitl --bench bridge_slot` (`-- --quick` for one episode per case).

use aeris_sitl::foxglove::{spawn_bridge, FoxgloveClient};
use aeris_sitl::*;
use std::collections::HashSet;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

#[derive(Clone, Copy, PartialEq)]
enum Case {
    NoBridge,
    BridgeAlone,
    ReadingClient,
    StalledClient,
}

impl Case {
    fn label(self) -> &'static str {
        match self {
            Case::NoBridge => "no bridge",
            Case::BridgeAlone => "bridge, no client",
            Case::ReadingClient => "bridge + reading client",
            Case::StalledClient => "bridge + stalled client",
        }
    }
}

/// Subscribes to every channel as it is advertised; a stalled client stops reading once it has the scene
/// markers. Counts the message frames it read into `frames`.
fn client(port: u16, stall: bool, stop: Arc<AtomicBool>, frames: Arc<AtomicU64>) {
    let mut client = FoxgloveClient::connect(port, Duration::from_secs(20)).expect("connects");
    let mut subscribed = HashSet::new();
    while !stop.load(Ordering::Relaxed) {
        if client.next(Duration::from_millis(20)).expect("reads").is_some() {
            frames.fetch_add(1, Ordering::Relaxed);
        }
        for id in client.channels.keys().copied().collect::<Vec<_>>() {
            if subscribed.insert(id) {
                client.subscribe(id as u32, id).expect("subscribes");
            }
        }
        if stall && client.channels.values().any(|c| c.topic == "/world/markers") {
            while !stop.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let episodes = if quick { 1 } else { 3 };
    println!(
        "{:<26} {:>7} {:>10} {:>8} {:>8} {:>14}",
        "case (M = 3, markers on)", "slots", "median ms", "p99 ms", "max ms", "frames read"
    );
    for case in [Case::NoBridge, Case::BridgeAlone, Case::ReadingClient, Case::StalledClient] {
        let dir = TempDir::new("bridge_bench").unwrap();
        let domain = unique_domain();
        let bridge = (case != Case::NoBridge)
            .then(|| spawn_bridge(domain, &["--uavs", "3"], &dir.path().join("bridge.log")).expect("bridge"));
        let stop = Arc::new(AtomicBool::new(false));
        let frames = Arc::new(AtomicU64::new(0));
        let reader = match (&bridge, case) {
            (Some((_, port)), Case::ReadingClient | Case::StalledClient) => {
                let (port, stop, frames) = (*port, stop.clone(), frames.clone());
                Some(std::thread::spawn(move || client(port, case == Case::StalledClient, stop, frames)))
            }
            _ => None,
        };
        let _actors = spawn_actors(domain, 0..3, &[], dir.path());
        let latency = dir.path().join("latency.txt");
        let args: Vec<String> = ["--uavs", "3", "--episodes", &episodes.to_string(), "--horizon", "200"]
            .into_iter()
            .chain(["--timeout-ms", "5000", "--ros-args", "-p"])
            .map(String::from)
            .chain([format!("latency_out:={}", latency.display())])
            .collect();
        let mut world = spawn_world(domain, &args, &dir.path().join("world.log")).unwrap();
        assert!(world.wait_for(Duration::from_secs(600)).unwrap().success());
        stop.store(true, Ordering::Relaxed);
        if let Some(reader) = reader {
            reader.join().expect("the client thread");
        }
        let mut us = read_latencies_us(&latency).unwrap();
        us.sort_unstable();
        let frames = if case == Case::NoBridge || case == Case::BridgeAlone {
            "-".to_string()
        } else {
            frames.load(Ordering::Relaxed).to_string()
        };
        let max = *us.last().unwrap() as f64 / 1000.0;
        let (median, p99) = (percentile_ms(&us, 0.5), percentile_ms(&us, 0.99));
        println!("{:<26} {:>7} {:>10.3} {:>8.3} {:>8.3} {:>14}", case.label(), us.len(), median, p99, max, frames);
        drop(bridge);
    }
}
