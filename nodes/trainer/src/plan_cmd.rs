//! `trainer plan`: a preset's experiment plan (`aeris_learn::plan`) as shell assignments, so the shell
//! executors (`pipeline.sh`, `collect.sh`) take the method list, seeds, episode counts and result layout
//! from the same code the trainer and the report use: `eval "$(trainer plan --preset cpu)"`.

use aeris_learn::plan::ExperimentPlan;
use anyhow::Result;
use clap::builder::PossibleValuesParser;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[arg(long, default_value = aeris_learn::DEFAULT_PRESET, value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
    preset: String,
}

pub fn run(args: Args) -> Result<()> {
    print!("{}", ExperimentPlan::preset(&args.preset)?.to_shell());
    Ok(())
}
