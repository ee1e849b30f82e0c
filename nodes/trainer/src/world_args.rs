//! The flags several subcommands share: the world (a config file, the fleet size, a road scene) and the
//! compute of a training run (libtorch threads, CUDA).

use anyhow::Result;
use isac::WorldConfig;
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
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

    /// The world a bag was flown in: this config with the bag's fleet size, which `--uavs` may only repeat.
    pub fn for_bag(&self, bag: &std::path::Path, flown_by: usize) -> Result<WorldConfig> {
        if let Some(m) = self.uavs.filter(|&m| m != flown_by) {
            anyhow::bail!(
                "--uavs {m}, but {} was flown by {flown_by} UAVs: give --uavs {flown_by} or leave it out",
                bag.display()
            );
        }
        WorldArgs { uavs: Some(flown_by), ..self.clone() }.load()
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

/// Where the log's beam labels are cached, and how many threads compute them when they are not.
#[derive(clap::Args, Debug)]
pub struct LabelArgs {
    /// Folder of cached beam labels (one file per dataset, world and search; default
    /// `$XDG_CACHE_HOME/aeris-rs/beam-labels`).
    #[arg(long)]
    label_cache: Option<PathBuf>,
    /// Threads the beam search uses when the labels are not cached yet (default: every core).
    #[arg(long)]
    label_threads: Option<usize>,
}

impl LabelArgs {
    /// The labels of `data` in its world, from the cache or computed (and then cached); says which.
    pub fn labels(&self, data: &aeris_learn::offline::OfflineData) -> Result<aeris_learn::labels::BeamLabels> {
        let dir = self.label_cache.clone().unwrap_or_else(aeris_learn::labels::default_cache_dir);
        let threads = self.label_threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        let (labels, path) = aeris_learn::labels::BeamLabels::load_or_compute(
            data,
            &data.world,
            &isac::BeamSearch::default(),
            &dir,
            threads,
        )?;
        if labels.seconds > 0.0 {
            eprintln!(
                "beam labels: {} slots searched in {:.0} s on {threads} threads → {}",
                labels.slot_count(),
                labels.seconds,
                path.display()
            );
        } else {
            eprintln!("beam labels: read from {}", path.display());
        }
        Ok(labels)
    }
}
