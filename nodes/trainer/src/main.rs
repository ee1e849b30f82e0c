//! `trainer`: the offline side of AERIS. `trainer inspect BAG` summarizes a recorded bag as a dataset.

mod inspect;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "trainer", version, about = "AERIS offline trainer")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Topics and counts, episodes, transitions, return and metric statistics, gaps and duplicates.
    Inspect {
        /// A bag folder or a lone .mcap file.
        bag: PathBuf,
        /// Keep (and count) episodes cut short instead of dropping them.
        #[arg(long)]
        keep_incomplete: bool,
    },
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("trainer: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Inspect { bag, keep_incomplete } => print!("{}", inspect::inspect(&bag, keep_incomplete)?),
    }
    Ok(())
}
