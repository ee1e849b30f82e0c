//! `trainer export --bag BAG --out FILE.h5`: the offline dataset the trainer builds from a bag, as HDF5
//! with D4RL's keys, for Python offline-RL frameworks that read D4RL files (d3rlpy, CORL); with `--format
//! minari --out ROOT/ID`, as a Minari dataset (see [`minari`]).
//!
//! One row per (episode, slot) transition, episodes in order. `observations` is the centralized global
//! state s_t (what the critics see), `actions` the joint action as applied (M × 6), `rewards` the team
//! reward. An episode of this world ends only at its horizon, a time limit: so `terminals` is false
//! everywhere and `timeouts` marks each complete episode's last slot, as D4RL writes time-limit ends.
//! `next_observations` at that slot is the state the episode ends in; in bags recorded before the world
//! published it (until 2026-12-25) it is the slot's own state, and `infos/next_observation_logged` is
//! false there, so a loader can drop those rows (the AERIS learners do). What is per UAV or
//! per episode sits under `infos/`; the world config and the dataset's shape are file attributes.
//! The top-level keys have D4RL's dtypes (float32 observations, actions and rewards, bool terminals and
//! timeouts); states and actions are the dataset's own f32 values bit for bit, the team reward is the
//! dataset's f64 reward rounded to f32. What sits under `infos/` keeps the dataset's precision (the exact
//! f64 local rewards and episode returns).

use crate::world_args::WorldArgs;
use aeris_bag::dataset::load_dataset;
use aeris_bag::{Bag, ReadMode};
use aeris_dataset::Dataset;
use anyhow::{bail, Context, Result};
use hdf5::types::VarLenUnicode;
use ndarray::{Array1, Array2, Array3};
use std::path::{Path, PathBuf};

mod minari;

/// The file format `export` writes.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// One HDF5 file with D4RL's flat keys (`--out FILE.h5`).
    D4rl,
    /// A Minari dataset folder (`--out ROOT/ID`, opened as `minari.load_dataset("ID")` with
    /// `MINARI_DATASETS_PATH=ROOT`).
    Minari,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A bag folder or a lone .mcap file.
    #[arg(long)]
    bag: PathBuf,
    /// The HDF5 file to write (replaced if it exists); with `--format minari` the dataset's folder
    /// ROOT/ID, which must not hold anything yet.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, value_enum, default_value = "d4rl")]
    format: Format,
    /// The Minari dataset id (`(namespace/)name-vN`; `--out` must end with it). By default `--out`'s
    /// path under `$MINARI_DATASETS_PATH` where it lies there, else its last component.
    #[arg(long)]
    dataset_id: Option<String>,
    /// The world the log was flown in, stored as the `world_config` attribute.
    #[command(flatten)]
    world: WorldArgs,
    /// Read a damaged bag (one cut by a crash) as far as it goes instead of refusing it, as `train
    /// --salvage` does: its complete episodes are exported.
    #[arg(long)]
    salvage: bool,
}

pub fn run(args: Args) -> Result<()> {
    let folder = args.out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if args.format == Format::D4rl && !folder.is_dir() {
        bail!("--out {}: the folder {} does not exist", args.out.display(), folder.display());
    }
    let datasets_path = std::env::var_os("MINARI_DATASETS_PATH").map(PathBuf::from);
    let minari_id = match args.format {
        Format::Minari => Some(minari::dataset_id(&args.out, args.dataset_id.as_deref(), datasets_path.as_deref())?),
        Format::D4rl if args.dataset_id.is_some() => bail!("--dataset-id names a Minari dataset: add --format minari"),
        Format::D4rl => None,
    };
    let ds = load_dataset(&Bag::open(&args.bag)?, ReadMode::salvaging(args.salvage), false)?;
    crate::train_cmd::say_incomplete(&ds, false);
    if ds.episodes.is_empty() {
        bail!("{} holds no complete episode to export", args.bag.display());
    }
    let cfg = args.world.for_bag(&args.bag, ds.num_uavs)?;
    let world_yaml = serde_yaml::to_string(&cfg)?;
    match &minari_id {
        Some(id) => {
            let description = format!("AERIS-rs flight log {} ({} UAVs)", args.bag.display(), ds.num_uavs);
            minari::write(&ds, id, (&description, &world_yaml), &args.out)?
        }
        None => {
            write(&ds, &world_yaml, &args.bag, &args.out).with_context(|| format!("writing {}", args.out.display()))?
        }
    }
    println!(
        "{}: {} transitions of {} episodes (M = {}, global state {}, observation {}), dataset digest {}",
        args.out.display(),
        ds.transitions(),
        ds.episodes.len(),
        ds.num_uavs,
        ds.state_len,
        ds.observation_len,
        ds.digest()
    );
    Ok(())
}

/// Rows of `width` values gathered slot by slot over every episode.
fn rows<T: Copy>(
    ds: &Dataset,
    width: usize,
    row: impl Fn(&aeris_dataset::Episode, usize) -> Vec<T>,
) -> Result<Array2<T>> {
    let values: Vec<T> =
        ds.episodes.iter().flat_map(|e| (0..e.len()).flat_map(|t| row(e, t)).collect::<Vec<_>>()).collect();
    Ok(Array2::from_shape_vec((ds.transitions(), width), values)?)
}

fn per_slot<T: Copy>(ds: &Dataset, value: impl Fn(&aeris_dataset::Episode, usize) -> T) -> Array1<T> {
    ds.episodes.iter().flat_map(|e| (0..e.len()).map(|t| value(e, t)).collect::<Vec<_>>()).collect()
}

fn write(ds: &Dataset, world_yaml: &str, bag: &Path, out: &Path) -> Result<()> {
    let (n, m) = (ds.transitions(), ds.num_uavs);
    let file = hdf5::File::create(out)?;
    let put = |group: &hdf5::Group, name: &str, data: ndarray::ArrayViewD<'_, f32>| -> Result<()> {
        group.new_dataset_builder().with_data(data).create(name)?;
        Ok(())
    };
    put(&file, "observations", rows(ds, ds.state_len, |e, t| e.global_states[t].clone())?.view().into_dyn())?;
    put(&file, "next_observations", rows(ds, ds.state_len, |e, t| e.next_state(t).to_vec())?.view().into_dyn())?;
    put(&file, "actions", rows(ds, m * 6, |e, t| e.joint_actions[t].clone())?.view().into_dyn())?;
    file.new_dataset_builder().with_data(&per_slot(ds, |e, t| e.rewards[t] as f32)).create("rewards")?;
    file.new_dataset_builder().with_data(&per_slot(ds, |_, _| false)).create("terminals")?;
    file.new_dataset_builder().with_data(&per_slot(ds, |e, t| e.done(t))).create("timeouts")?;

    let infos = file.create_group("infos")?;
    infos
        .new_dataset_builder()
        .with_data(&per_slot(ds, |e, t| e.has_next_state(t)))
        .create("next_observation_logged")?;
    infos.new_dataset_builder().with_data(&per_slot(ds, |e, _| e.episode)).create("episode")?;
    infos.new_dataset_builder().with_data(&per_slot(ds, |_, t| t as u32)).create("slot")?;
    let local: Vec<f32> = ds
        .episodes
        .iter()
        .flat_map(|e| {
            (0..e.len())
                .flat_map(|t| e.observations.iter().flat_map(|o| o[t].clone()).collect::<Vec<_>>())
                .collect::<Vec<_>>()
        })
        .collect();
    let local = Array3::from_shape_vec((n, m, ds.observation_len), local)?;
    put(&infos, "local_observations", local.view().into_dyn())?;
    infos.new_dataset_builder().with_data(&rows(ds, m, |e, t| e.local_rewards[t].clone())?).create("local_rewards")?;
    infos.new_dataset_builder().with_data(&rows(ds, m, |e, t| e.action_status[t].clone())?).create("action_status")?;
    write_episode_metrics(ds, &infos.create_group("episodes")?)?;

    let text = |s: &str| s.parse::<VarLenUnicode>().map_err(|e| anyhow::anyhow!("{e}"));
    file.new_attr::<VarLenUnicode>().create("world_config")?.write_scalar(&text(world_yaml)?)?;
    file.new_attr::<VarLenUnicode>().create("source_bag")?.write_scalar(&text(&bag.display().to_string())?)?;
    file.new_attr::<VarLenUnicode>().create("dataset_digest")?.write_scalar(&text(&ds.digest())?)?;
    for (name, value) in [("num_uavs", m), ("observation_len", ds.observation_len), ("state_len", ds.state_len)] {
        file.new_attr::<u64>().create(name)?.write_scalar(&(value as u64))?;
    }
    Ok(())
}

/// One of the paper's per-episode metrics, read off an episode summary.
type Metric = fn(&aeris_msgs::EpisodeSummary) -> f64;

/// The paper's metrics of each exported episode, from its `/world/episode` summary.
fn write_episode_metrics(ds: &Dataset, group: &hdf5::Group) -> Result<()> {
    let summaries: Vec<&aeris_msgs::EpisodeSummary> = ds
        .episodes
        .iter()
        .map(|e| {
            ds.report
                .summaries
                .iter()
                .find(|s| s.episode == e.episode)
                .with_context(|| format!("episode {} has no summary in the log", e.episode))
        })
        .collect::<Result<_>>()?;
    group
        .new_dataset_builder()
        .with_data(&summaries.iter().map(|s| s.episode).collect::<Array1<u32>>())
        .create("episode")?;
    let metrics: [(&str, Metric); 6] = [
        ("episode_return", |s| s.episode_return),
        ("comm_sum_rate", |s| s.comm_sum_rate),
        ("sensing_pass_rate", |s| s.sensing_pass_rate),
        ("sensing_margin", |s| s.sensing_margin),
        ("collision_risk", |s| s.collision_risk),
        ("isac_violation_cost", |s| s.isac_violation_cost),
    ];
    for (name, of) in metrics {
        group
            .new_dataset_builder()
            .with_data(&summaries.iter().map(|s| of(s)).collect::<Array1<f64>>())
            .create(name)?;
    }
    Ok(())
}
