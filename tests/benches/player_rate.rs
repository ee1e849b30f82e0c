//! Does the player keep its rate factor? Bags of 10·r seconds of simulation time (in-process fleet logs,
//! one slot per second) are played at -r r, so every run is about 10 s of wall time; the player reports
//! the bag span and the wall span between its first and last publish. Prints a table; asserts nothing.
//!
//! Run: `cargo bench -p aeris-sitl --bench player_rate`.

use aeris_bag::{BagWriter, WriterOptions};
use aeris_sitl::record_in_process;
use aeris_sitl::{binary, unique_domain, TempDir};
use std::process::Command;

fn main() {
    let player = binary("player");
    let dir = TempDir::new("player-rate").unwrap();
    println!("{:>6} {:>12} {:>12} {:>12} {:>10}", "-r", "bag span s", "wall span s", "achieved", "error %");
    for rate in [1.0f64, 2.0, 4.0] {
        let horizon = (10.0 * rate) as usize;
        let bag = dir.path().join(format!("bag_r{rate}"));
        let cfg = isac::WorldConfig { horizon, ..Default::default() };
        let mut world = isac::World::new(cfg.clone()).unwrap();
        let mut policies: Vec<Box<dyn isac::Policy>> =
            (0..3).map(|_| Box::new(isac::HeuristicPolicy::new(&cfg)) as Box<dyn isac::Policy>).collect();
        let mut writer = BagWriter::create(&bag, WriterOptions::default()).unwrap();
        record_in_process(&mut writer, &mut world, &mut policies, 1, 0..1).unwrap();
        writer.finish().unwrap();
        let out = Command::new(&player)
            .args([bag.to_str().unwrap(), "-r", &rate.to_string(), "--delay-s", "0.5"])
            .env("ROS_DOMAIN_ID", unique_domain().to_string())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let line = stderr.lines().find(|l| l.contains("bag span")).unwrap_or_else(|| panic!("player said: {stderr}"));
        let number = |after: &str| -> f64 {
            line.split(after)
                .nth(1)
                .and_then(|r| r.split_whitespace().next())
                .and_then(|v| v.trim_end_matches(',').parse().ok())
                .unwrap_or(f64::NAN)
        };
        let (bag_span, wall_span) = (number("bag span "), number("played in "));
        let achieved = bag_span / wall_span;
        println!(
            "{rate:>6} {bag_span:>12.3} {wall_span:>12.3} {achieved:>12.4} {:>10.3}",
            100.0 * (achieved - rate) / rate
        );
    }
}
