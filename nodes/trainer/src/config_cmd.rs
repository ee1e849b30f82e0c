//! `trainer config`: a preset's hyperparameters as YAML, the starting point of an `--algo-config` file;
//! and the one place that turns a preset, an overlay file and a seed into an offline config.

use aeris_learn::offline::OfflineConfig;
use anyhow::{Context, Result};
use clap::builder::PossibleValuesParser;
use std::path::Path;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[arg(long, default_value = aeris_learn::DEFAULT_PRESET, value_parser = PossibleValuesParser::new(aeris_learn::PRESETS))]
    preset: String,
}

pub fn run(args: Args) -> Result<()> {
    print!("{}", serde_yaml::to_string(&OfflineConfig::preset(&args.preset)?)?);
    Ok(())
}

/// `preset` with the YAML (or JSON) file `overlay` on top, for training seed `seed`.
pub fn offline_config(preset: &str, overlay: Option<&Path>, seed: u64) -> Result<OfflineConfig> {
    let text =
        overlay.map(|p| std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))).transpose()?;
    let mut config = OfflineConfig::preset_with_overlay(preset, text.as_deref())
        .with_context(|| overlay.map_or("preset".into(), |p| p.display().to_string()))?;
    config.seed = seed;
    Ok(config)
}
