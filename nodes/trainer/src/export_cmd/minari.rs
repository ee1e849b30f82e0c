//! `trainer export --format minari --out ROOT/ID`: the dataset as a Minari dataset (the layout Minari 0.5.4
//! writes with its HDF5 storage), which `minari.load_dataset("ID")` opens with `MINARI_DATASETS_PATH=ROOT`.
//!
//! `ROOT/ID/data/main_data.hdf5` holds one group `episode_i` per episode, in the dataset's order: T + 1
//! `observations` (the global states s_0..s_T, the last the state the episode ends in), T `actions` (the
//! joint action as applied), `rewards` (the team reward, float64 as Minari's collector stores a Python
//! float), `terminations` (false: this world has no terminal state) and `truncations` (true at the last
//! slot: the horizon is a time limit), and `infos/local_observations` (T + 1 rows of each UAV's local
//! observation, as Minari's infos have one row per observation). Its attributes are Minari's `id` and
//! `total_steps`, and `log_episode`, the episode's number in the log. `ROOT/ID/data/metadata.json` names
//! the id, the spaces (Box, float32: the state unbounded, the action in [-1, 1]), the counts, the Minari
//! version whose format this is, and the world the log was flown in (`world_config`, YAML).

use aeris_dataset::Dataset;
use anyhow::{bail, Context, Result};
use ndarray::{Array1, Array2, Array3};
use std::path::Path;

/// The Minari release whose dataset format this writes (`metadata.json`'s `minari_version`).
pub const MINARI_VERSION: &str = "0.5.4";

/// The dataset id of `--out`: `explicit` if given (it must be how `--out` ends), else `out`'s path under
/// `$MINARI_DATASETS_PATH` when it lies there, else its last component.
pub fn dataset_id(out: &Path, explicit: Option<&str>, datasets_path: Option<&Path>) -> Result<String> {
    let id = match (explicit, datasets_path.and_then(|root| out.strip_prefix(root).ok())) {
        (Some(id), _) => id.to_string(),
        (None, Some(relative)) => relative.to_string_lossy().into_owned(),
        (None, None) => out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
    };
    let parts: Vec<&str> = id.split('/').collect();
    let well_formed = |p: &&str| !p.is_empty() && p.chars().all(|c| c.is_alphanumeric() || c == '-' || c == '_');
    if !parts.iter().all(well_formed) {
        bail!("--out {}: `{id}` is not a Minari dataset id ((namespace/)name-vN)", out.display());
    }
    if !out.ends_with(&id) {
        bail!("--dataset-id {id}: --out {} does not end with it (give --out ROOT/{id})", out.display());
    }
    Ok(id)
}

/// Writes `ds` as the Minari dataset `id` into the folder `out` (ROOT/ID), which must not hold one yet.
pub fn write(ds: &Dataset, id: &str, (description, world_yaml): (&str, &str), out: &Path) -> Result<()> {
    let without_end: Vec<u32> = ds.episodes.iter().filter(|e| e.final_state.is_none()).map(|e| e.episode).collect();
    if let Some(first) = without_end.first() {
        bail!(
            "{} of {} episodes (the first: episode {first}) lack the state they end in, which Minari's T + 1 \
             observations need: the bag was recorded before the world published it (2026-12-25); record it \
             again, or export it --format d4rl",
            without_end.len(),
            ds.episodes.len()
        );
    }
    if out.read_dir().is_ok_and(|mut entries| entries.next().is_some()) {
        bail!("--out {}: the folder is not empty (Minari datasets are not overwritten)", out.display());
    }
    let data = out.join("data");
    std::fs::create_dir_all(&data).with_context(|| format!("creating {}", data.display()))?;
    let main = data.join("main_data.hdf5");
    write_episodes(ds, &main).with_context(|| format!("writing {}", main.display()))?;
    let mut metadata = metadata(ds, id, description, std::fs::metadata(&main)?.len());
    metadata["world_config"] = world_yaml.into();
    let path = data.join("metadata.json");
    std::fs::write(&path, serde_json::to_string(&metadata)?).with_context(|| format!("writing {}", path.display()))
}

fn write_episodes(ds: &Dataset, path: &Path) -> Result<()> {
    let (m, n, s) = (ds.num_uavs, ds.observation_len, ds.state_len);
    let file = hdf5::File::create(path)?;
    for (i, e) in ds.episodes.iter().enumerate() {
        let (t, Some(end)) = (e.len(), e.final_state.as_ref()) else {
            bail!("episode {} lacks the state it ends in", e.episode);
        };
        let group = file.create_group(&format!("episode_{i}"))?;
        group.new_attr::<i64>().create("id")?.write_scalar(&(i as i64))?;
        group.new_attr::<i64>().create("total_steps")?.write_scalar(&(t as i64))?;
        group.new_attr::<u32>().create("log_episode")?.write_scalar(&e.episode)?;
        let states: Vec<f32> = e.global_states.iter().chain([end]).flatten().copied().collect();
        group.new_dataset_builder().with_data(&Array2::from_shape_vec((t + 1, s), states)?).create("observations")?;
        let actions: Vec<f32> = e.joint_actions.iter().flatten().copied().collect();
        group.new_dataset_builder().with_data(&Array2::from_shape_vec((t, m * 6), actions)?).create("actions")?;
        group.new_dataset_builder().with_data(&Array1::from(e.rewards.clone())).create("rewards")?;
        group.new_dataset_builder().with_data(&Array1::from_elem(t, false)).create("terminations")?;
        let truncations: Array1<bool> = (0..t).map(|slot| e.done(slot)).collect();
        group.new_dataset_builder().with_data(&truncations).create("truncations")?;
        let local: Vec<f32> = (0..=t)
            .flat_map(|slot| (0..m).flat_map(move |uav| local_observation(e, uav, slot).iter().copied()))
            .collect();
        let infos = group.create_group("infos")?;
        infos
            .new_dataset_builder()
            .with_data(&Array3::from_shape_vec((t + 1, m, n), local)?)
            .create("local_observations")?;
    }
    Ok(())
}

/// UAV `uav`'s local observation at slot `slot` of `e`, where slot T is the state the episode ends in.
fn local_observation(e: &aeris_dataset::Episode, uav: usize, slot: usize) -> &[f32] {
    match slot.checked_sub(1) {
        Some(before) if slot == e.len() => e.next_observation(uav, before),
        _ => &e.observations[uav][slot],
    }
}

/// A gymnasium Box of `len` float32 values in [-bound, bound] (unbounded for None), as Minari's
/// `serialize_space` writes it: JSON text, with Python's `Infinity` for an unbounded value.
fn box_space(len: usize, bound: Option<f32>) -> String {
    let values = |v: String| vec![v; len].join(", ");
    let (low, high) = match bound {
        Some(b) => (values(format!("{:?}", -b)), values(format!("{b:?}"))),
        None => (values("-Infinity".into()), values("Infinity".into())),
    };
    format!(r#"{{"type": "Box", "dtype": "float32", "shape": [{len}], "low": [{low}], "high": [{high}]}}"#)
}

fn metadata(ds: &Dataset, id: &str, description: &str, main_bytes: u64) -> serde_json::Value {
    serde_json::json!({
        "dataset_id": id,
        "minari_version": MINARI_VERSION,
        "data_format": "hdf5",
        "jpeg_encoding": false,
        "observation_space": box_space(ds.state_len, None),
        "action_space": box_space(ds.num_uavs * 6, Some(1.0)),
        "total_episodes": ds.episodes.len(),
        "total_steps": ds.transitions(),
        "dataset_size": (main_bytes as f64 / 1e6 * 10.0).round() / 10.0,
        "description": description,
        "dataset_digest": ds.digest(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_id_is_given_found_under_the_datasets_path_or_the_last_component() {
        let out = Path::new("/data/minari/aeris/m3-v0");
        assert_eq!(dataset_id(out, None, None).unwrap(), "m3-v0");
        assert_eq!(dataset_id(out, None, Some(Path::new("/data/minari"))).unwrap(), "aeris/m3-v0");
        assert_eq!(dataset_id(out, Some("aeris/m3-v0"), None).unwrap(), "aeris/m3-v0");
        let other = dataset_id(out, Some("other/m3-v0"), None).unwrap_err().to_string();
        assert!(other.contains("does not end with it"), "{other}");
        assert!(dataset_id(Path::new("/data/a b"), None, None).is_err(), "a space");
    }

    #[test]
    fn spaces_read_as_minari_writes_them() {
        let space: serde_json::Value = serde_json::from_str(&box_space(2, Some(1.0))).expect("finite bounds are JSON");
        assert_eq!(space["low"], serde_json::json!([-1.0, -1.0]));
        assert!(box_space(2, None).contains(r#""low": [-Infinity, -Infinity]"#));
    }
}
