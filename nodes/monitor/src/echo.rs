//! `aeris-topic echo`: one AERIS topic's messages as YAML documents separated by `---`, in the style of
//! `ros2 topic echo`.

use crate::receive::{known_topic, Receive, Sink};
use aeris_ros::RosNode;
use anyhow::Result;
use std::time::Duration;

#[derive(clap::Args, Debug)]
pub struct Args {
    topic: String,
    /// Stop after this many messages.
    #[arg(long)]
    count: Option<usize>,
    /// Print the first message and stop (as `--count 1`; ros2's flag).
    #[arg(long, conflicts_with = "count")]
    once: bool,
    /// Stop after this many seconds.
    #[arg(long)]
    timeout_s: Option<f64>,
}

pub fn run(node: &mut RosNode, args: Args) -> Result<()> {
    let timeout = args.timeout_s.map(Duration::from_secs_f64);
    let count = if args.once { Some(1) } else { args.count };
    known_topic(&args.topic)?.visit(Receive { node, name: &args.topic, count, timeout, sink: Yaml })
}

/// Each message as one YAML document.
struct Yaml;

impl Sink for Yaml {
    fn take<M: serde::Serialize>(&mut self, msg: &M) -> Result<()> {
        out!("{}---", serde_yaml::to_string(msg)?);
        Ok(())
    }
}
