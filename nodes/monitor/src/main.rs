//! `aeris-topic`, one module per subcommand: `list` the topics seen on the domain (`-t`: with their ROS
//! types) like `ros2 topic list`, `echo` one AERIS topic as YAML documents in the style of `ros2 topic
//! echo`, `hz` its rate, `node list` the nodes, `param list|get` a node's parameters, `enclaves` the
//! SROS2 enclaves of a fleet.

/// `println!` that ends the program quietly when stdout is closed (`aeris-topic echo … | head`), as the
/// `ros2` CLI does, instead of panicking.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if writeln!(std::io::stdout(), $($arg)*).is_err() {
            std::process::exit(0);
        }
    }};
}

mod echo;
mod enclaves;
mod hz;
mod list;
mod node_cmd;
mod param;
mod receive;

use aeris_ros::{parse_command_line, RosNode, Shutdown};
use anyhow::Result;
use clap::{Parser, Subcommand};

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
    /// Each node's SROS2 enclave and the DDS topics it may publish (the topic contract's publishers), one
    /// line per node: `ENCLAVE TOPIC...`; launch_scripts/security.sh writes the permissions from it.
    Enclaves(enclaves::Args),
    /// Topics seen on the domain by ROS name, like `ros2 topic list` (services' request/reply topics hidden).
    List(list::Args),
    /// The rate of one topic, like `ros2 topic hz`: once a second, the mean rate and the min / max / standard
    /// deviation of the gaps between messages over the last `--window` messages.
    Hz(hz::Args),
    /// The nodes on the domain, like `ros2 node list`: from the `ros_discovery_info` each participant
    /// publishes (latched), so nodes of any ROS 2 implementation are listed.
    Node {
        #[command(subcommand)]
        action: node_cmd::Action,
    },
    /// A node's parameters through its parameter services, like `ros2 param list|get`.
    Param(param::Args),
    /// Print the messages of one topic as YAML documents separated by `---`.
    Echo(echo::Args),
}

fn main() {
    aeris_ros::init_logging();
    aeris_ros::exit_on_error("aeris-topic", run().map_err(|e| format!("{e:#}")));
}

fn run() -> Result<()> {
    let (cli, ros) = parse_command_line::<Cli>()?;
    if let Command::Enclaves(args) = cli.command {
        enclaves::run(args);
        return Ok(());
    }
    Shutdown::install()?;
    let mut node = RosNode::new("/", &format!("aeris_topic_{}", std::process::id()), &ros)?;
    match cli.command {
        Command::List(args) => list::run(&mut node, args),
        Command::Node { action } => node_cmd::run(&mut node, action),
        Command::Param(args) => param::run(&mut node, args),
        Command::Echo(args) => echo::run(&mut node, args),
        Command::Hz(args) => hz::run(&mut node, args),
        // Answered above, before the node.
        Command::Enclaves(_) => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn echo_takes_ros2s_once_flag_and_refuses_it_beside_a_count() {
        let once = Cli::try_parse_from(["aeris-topic", "echo", "/world/state", "--once"]).unwrap();
        assert!(matches!(once.command, Command::Echo(_)), "{once:?}");
        let both = Cli::try_parse_from(["aeris-topic", "echo", "/world/state", "--once", "--count", "2"]);
        let error = both.unwrap_err().to_string();
        assert!(error.contains("--once") && error.contains("--count"), "{error}");
    }
}
