//! `aeris-topic`: `list` the topics (and their ROS types) seen on the domain, or `echo` one AERIS topic as
//! YAML documents in the style of `ros2 topic echo`.

use aeris_msgs::{Clock, EpisodeSummary, RosMessage, TrainerProgress, UavAction, UavObservation, WorldState};
use aeris_ros::{parse_command_line, qos, RosNode, Shutdown};
use anyhow::{bail, Result};
use clap::{Parser, Subcommand};
use futures::StreamExt;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    name = "aeris-topic",
    version,
    about = "List and echo ROS 2 topics of an AERIS fleet (domain from ROS_DOMAIN_ID)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Topics seen on the domain, with their types (`-t`-style output of `ros2 topic list`).
    List {
        /// How long to listen for discovery before printing.
        #[arg(long, default_value_t = 2.0)]
        wait_s: f64,
    },
    /// Print the messages of one topic as YAML documents separated by `---`.
    Echo {
        topic: String,
        /// Stop after this many messages.
        #[arg(long)]
        count: Option<usize>,
        /// Stop after this many seconds.
        #[arg(long)]
        timeout_s: Option<f64>,
    },
}

/// `pkg::msg::dds_::Type_` → `pkg/msg/Type`.
fn ros_type_name(dds: &str) -> String {
    match dds.split("::").collect::<Vec<_>>().as_slice() {
        [pkg, "msg", "dds_", ty] => format!("{pkg}/msg/{}", ty.trim_end_matches('_')),
        _ => dds.to_string(),
    }
}

fn main() {
    aeris_ros::init_logging();
    aeris_ros::exit_on_error("aeris-topic", run().map_err(|e| format!("{e:#}")));
}

fn run() -> Result<()> {
    let (cli, ros) = parse_command_line::<Cli>()?;
    Shutdown::install()?;
    let mut node = RosNode::new("/", &format!("aeris_topic_{}", std::process::id()), &ros)?;
    match cli.command {
        Command::List { wait_s } => {
            let spinner = node.spinner()?;
            let executor = smol::Executor::new();
            executor.spawn(spinner).detach();
            smol::block_on(executor.run(smol::Timer::after(Duration::from_secs_f64(wait_s))));
            let mut topics: Vec<(String, String)> =
                node.context.discovered_topics().into_iter().map(|t| (t.name, ros_type_name(&t.type_name))).collect();
            topics.sort();
            topics.dedup();
            for (name, ty) in topics {
                println!("{name} [{ty}]");
            }
            Ok(())
        }
        Command::Echo { topic, count, timeout_s } => {
            let timeout = timeout_s.map(Duration::from_secs_f64);
            match topic.as_str() {
                t if t.ends_with("/observation") => echo::<UavObservation>(&mut node, t, count, timeout),
                t if t.ends_with("/action") => echo::<UavAction>(&mut node, t, count, timeout),
                "/world/state" => echo::<WorldState>(&mut node, &topic, count, timeout),
                "/world/episode" => echo::<EpisodeSummary>(&mut node, &topic, count, timeout),
                "/clock" => echo::<Clock>(&mut node, &topic, count, timeout),
                "/trainer/progress" => echo::<TrainerProgress>(&mut node, &topic, count, timeout),
                other => bail!(
                    "`{other}` is not an AERIS topic (known: /uavN/observation, /uavN/action, /world/state, \
                        /world/episode, /clock, /trainer/progress)"
                ),
            }
        }
    }
}

fn echo<M: RosMessage + 'static>(
    node: &mut RosNode,
    topic: &str,
    count: Option<usize>,
    timeout: Option<Duration>,
) -> Result<()> {
    // A volatile reader matches both volatile and latched writers.
    let sub = node.subscription::<M>(topic, qos::reliable_volatile())?;
    let spinner = node.spinner()?;
    let executor = smol::Executor::new();
    executor.spawn(spinner).detach();
    let started = Instant::now();
    smol::block_on(executor.run(async {
        let mut stream = std::pin::pin!(sub.async_stream());
        let mut seen = 0;
        loop {
            if count.is_some_and(|c| seen >= c) || Shutdown::requested() {
                return Ok(());
            }
            let left = timeout.map(|t| t.saturating_sub(started.elapsed()));
            if left == Some(Duration::ZERO) {
                return Ok(());
            }
            let wait = left.unwrap_or(Duration::from_millis(200)).min(Duration::from_millis(200));
            let next = smol::future::or(async { Some(stream.next().await) }, async {
                smol::Timer::after(wait).await;
                None
            });
            match next.await {
                None => continue,
                Some(None) => return Ok(()),
                Some(Some(Ok((msg, _)))) => {
                    println!("{}---", serde_yaml::to_string(&msg)?);
                    seen += 1;
                }
                Some(Some(Err(e))) => eprintln!("undecodable {}: {e:?}", M::type_name()),
            }
        }
    }))
}
