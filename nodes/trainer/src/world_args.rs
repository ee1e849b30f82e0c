//! The flags several subcommands share: the world (a config file, the fleet size, a road scene) and the
//! compute of a training run (libtorch threads, CUDA).

use anyhow::Result;
use isac::WorldConfig;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct WorldArgs {
    /// World config YAML (docs/world-model.md defaults for what it leaves out).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Fleet size M.
    #[arg(long)]
    uavs: Option<usize>,
    /// Road scene file: users and targets walk its roads (mobility: road).
    #[arg(long)]
    roads: Option<PathBuf>,
}

impl WorldArgs {
    pub fn load(&self) -> Result<WorldConfig> {
        let mut cfg = match &self.config {
            Some(p) => WorldConfig::from_yaml_file(p)?,
            None => WorldConfig::default(),
        };
        if let Some(m) = self.uavs {
            cfg.num_uavs = m;
        }
        if let Some(scene) = &self.roads {
            cfg.mobility = isac::Mobility::Road;
            cfg.road_scene = Some(scene.clone());
        }
        cfg.validate()?;
        Ok(cfg)
    }
}

/// Where a training run computes.
#[derive(clap::Args, Debug)]
pub struct ComputeArgs {
    /// libtorch threads.
    #[arg(long, default_value_t = 2)]
    threads: usize,
    /// Use CUDA when available.
    #[arg(long)]
    cuda: bool,
}

impl ComputeArgs {
    /// Sets libtorch's threads for this process and returns the device to train on.
    pub fn apply(&self) -> tch::Device {
        aeris_learn::set_threads(self.threads);
        aeris_learn::device(self.cuda)
    }
}
