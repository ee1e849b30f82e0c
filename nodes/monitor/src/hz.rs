//! `aeris-topic hz`: the rate of one topic, like `ros2 topic hz`.

use crate::receive::{topic_of, Receive, Sink};
use aeris_ros::RosNode;
use anyhow::Result;
use std::time::{Duration, Instant};

#[derive(clap::Args, Debug)]
pub struct Args {
    topic: String,
    #[arg(long, default_value_t = 100)]
    window: usize,
    /// Stop after this many seconds.
    #[arg(long)]
    timeout_s: Option<f64>,
    /// How long to wait for the graph to advertise a topic that is not an AERIS one (its type is learned
    /// from discovery).
    #[arg(long, default_value_t = 2.0)]
    wait_s: f64,
}

pub fn run(node: &mut RosNode, args: Args) -> Result<()> {
    let timeout = args.timeout_s.map(Duration::from_secs_f64);
    let sink = Rate { window: args.window.max(2), arrivals: Vec::new(), last_report: Instant::now() };
    let topic = topic_of(node, &args.topic, Duration::from_secs_f64(args.wait_s.max(0.0)))?;
    topic.visit(Receive { node, name: &args.topic, count: None, timeout, sink })
}

/// Once a second, the mean rate and the gaps' spread over the last `window` arrivals.
struct Rate {
    window: usize,
    arrivals: Vec<Instant>,
    last_report: Instant,
}

impl Sink for Rate {
    fn take<M: serde::Serialize>(&mut self, _: &M) -> Result<()> {
        self.arrivals.push(Instant::now());
        if self.arrivals.len() > self.window + 1 {
            self.arrivals.remove(0);
        }
        if self.last_report.elapsed() >= Duration::from_secs(1) {
            self.last_report = Instant::now();
            if let Some((rate, min, max, std)) = rate_stats(&self.arrivals) {
                let n = self.arrivals.len() - 1;
                out!("average rate: {rate:.3}\n\tmin: {min:.3}s max: {max:.3}s std dev: {std:.5}s window: {n}");
            }
        }
        Ok(())
    }
}

/// The gaps between consecutive arrivals: (mean rate in Hz, min, max, standard deviation in seconds).
fn rate_stats(arrivals: &[Instant]) -> Option<(f64, f64, f64, f64)> {
    let gaps: Vec<f64> = arrivals.windows(2).map(|w| (w[1] - w[0]).as_secs_f64()).collect();
    if gaps.is_empty() {
        return None;
    }
    let mean = gaps.iter().sum::<f64>() / gaps.len() as f64;
    let var = gaps.iter().map(|g| (g - mean).powi(2)).sum::<f64>() / gaps.len() as f64;
    let (min, max) = gaps.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &g| (lo.min(g), hi.max(g)));
    Some((1.0 / mean, min, max, var.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_stats_are_those_of_the_gaps() {
        let t0 = Instant::now();
        let at = |ms: u64| t0 + Duration::from_millis(ms);
        let (rate, min, max, std) = rate_stats(&[at(0), at(100), at(300), at(400)]).unwrap();
        assert!(
            (rate - 7.5).abs() < 1e-9 && (min - 0.1).abs() < 1e-9 && (max - 0.2).abs() < 1e-9,
            "{rate} {min} {max}"
        );
        assert!((std - (0.02f64 / 9.0).sqrt()).abs() < 1e-9, "{std}");
        assert_eq!(rate_stats(&[t0]), None);
    }
}
