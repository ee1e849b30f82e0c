//! `trainer`: the offline side of AERIS, one module per subcommand (its flags beside its `run`).
//! Logs: `inspect` summarizes a bag, `capture` records one from live topics. Learning: `train` runs one
//! offline algorithm on a bag, `td3` trains the behavior controller online in-process, `config` prints a
//! preset, `plan` the experiment plan the shell executors read. Measuring: `evaluate` flies any policy on held-out episodes, `critic-probe` and `actor-probe`
//! test critics and actors on held-out log slots, `export` writes a bag's dataset as D4RL-style HDF5, `headroom` measures a log's beam headroom, `risk` is the online-risk diagnostic, `trajectory` draws
//! a rollout, `report` writes a pipeline's REPORT.md.

mod actor_probe_cmd;
mod capture_cmd;
mod config_cmd;
mod evaluate_cmd;
mod export_cmd;
mod headroom_cmd;
mod inspect;
mod plan_cmd;
mod plot;
mod probe_cmd;
mod report;
mod risk_cmd;
mod support_cache;
mod td3_cmd;
mod train_cmd;
mod trajectory_cmd;
mod world_args;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(name = "trainer", version, about = "AERIS offline trainer")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Topics and counts, episodes, transitions, return and metric statistics, gaps and duplicates.
    Inspect(inspect::Args),
    /// Train an offline algorithm on a recorded bag (best/last checkpoints, curve.csv, curve.png, resumable).
    Train(train_cmd::Args),
    /// Build the dataset from live topics (a running fleet or a replayed bag) and save it as a bag.
    Capture(capture_cmd::Args),
    /// Can the critics rank one UAV's beam corrections? Held-out log slots, exact reward changes from the
    /// world model, Spearman / argmax precision / claimed vs realized gain / the uncertainty gate.
    CriticProbe(probe_cmd::Args),
    /// Do trained actors lean on their window's past actions? Error against the logged action on held-out
    /// slots with logged, no, or the actor's own past actions in its window.
    ActorProbe(actor_probe_cmd::Args),
    /// Print the hyperparameters of a preset (YAML), the starting point of an --algo-config file.
    Config(config_cmd::Args),
    /// Print a preset's experiment plan (methods, seeds, episodes, protocols) as shell assignments.
    Plan(plan_cmd::Args),
    /// Train the TD3 behavior controller online, in-process (checkpoints, curve.csv, curve.png).
    Td3(td3_cmd::Args),
    /// Online-risk diagnostic (paper Fig. 1a) of a `trainer td3` run: risk.csv, risk_*.png in the run.
    Risk(risk_cmd::Args),
    /// Run a policy on held-out episodes in-process, all episodes in lockstep with one network call per slot;
    /// print the metrics table, optionally write the JSON evaluation (per-episode metrics, support test) and
    /// JSON lines per episode.
    #[command(visible_alias = "eval")]
    Evaluate(evaluate_cmd::Args),
    /// The log's beam headroom: every slot's best beams for its logged movement (the cached beam labels),
    /// the open-loop return they give against the logged one, and the share a policy's beams capture.
    Headroom(headroom_cmd::Args),
    /// Write the offline dataset of a bag as HDF5 with D4RL's keys (for d3rlpy and CORL).
    Export(export_cmd::Args),
    /// Write REPORT.md and its plots from a pipeline's results folder.
    Report(report::Args),
    /// Draw one rollout top-down and in 3-D (PNG, plus the positions as CSV beside it).
    Trajectory(trajectory_cmd::Args),
}

fn main() {
    aeris_ros::init_logging();
    let parsed = aeris_ros::parse_command_line::<Cli>();
    let result = parsed.map_err(anyhow::Error::from).and_then(|(cli, ros)| run(cli, ros));
    if let Err(e) = result {
        eprintln!("trainer: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli, ros: aeris_ros::RosArgs) -> Result<()> {
    match cli.command {
        Command::Inspect(args) => inspect::run(args),
        Command::Train(args) => train_cmd::run(args, &ros),
        Command::Capture(args) => capture_cmd::run(args, &ros),
        Command::CriticProbe(args) => probe_cmd::run(args),
        Command::ActorProbe(args) => actor_probe_cmd::run(args),
        Command::Config(args) => config_cmd::run(args),
        Command::Plan(args) => plan_cmd::run(args),
        Command::Td3(args) => td3_cmd::run(args),
        Command::Risk(args) => risk_cmd::run(args),
        Command::Evaluate(args) => evaluate_cmd::run(args),
        Command::Export(args) => export_cmd::run(args),
        Command::Headroom(args) => headroom_cmd::run(args),
        Command::Report(args) => report::run(args),
        Command::Trajectory(args) => trajectory_cmd::run(args),
    }
}
