//! Beam labels of a log: every logged slot's best beams for its logged movement at its logged end-of-slot
//! geometry ([`isac::beams::optimum_at`]), computed once per (dataset, world, search) and cached, so every
//! training seed and method reads the same labels and no gradient step runs the search. The world model's
//! reward function makes them: they are part of the problem definition, not of the data, and the report
//! names every method that reads them.
//!
//! A slot whose end-of-slot geometry the log lacks (an episode's last slot) has no label: its logged beams
//! stand in, and `labelled` says so.

use crate::offline::data::{AttachedLabels, OfflineData};
use crate::LearnError;
use aeris_msgs::layout::ACTION_SIZE;
use isac::{Action, BeamSearch, World, WorldConfig};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Bumped whenever what a label means changes, so old caches are not read.
const LABELS_VERSION: &str = "1";

/// The labels of every slot of an [`OfflineData`] (its flat slot numbering).
#[derive(Debug, Clone, PartialEq)]
pub struct BeamLabels {
    pub num_uavs: usize,
    /// `[slot][uav][δ₁, δ₂, ρ]`: the label's beams, or the logged ones where unlabelled.
    beams: Vec<f32>,
    /// Whether the slot has a label.
    pub labelled: Vec<bool>,
    /// Slot rewards at the end-of-slot geometry, unscaled: of the logged joint action, of every UAV's best
    /// response to the others' logged beams applied together, and of the label (after the joint polish).
    /// The logged reward where unlabelled.
    pub logged_reward: Vec<f64>,
    pub best_response_reward: Vec<f64>,
    pub label_reward: Vec<f64>,
    pub search: BeamSearch,
    /// The dataset digest the labels belong to.
    pub digest: String,
    /// Seconds the search took (0 when read from the cache).
    pub seconds: f64,
}

impl BeamLabels {
    /// Labels every slot of `data`, `threads` slots at a time. `world` must reproduce the logged rewards.
    pub fn compute(
        data: &OfflineData,
        world: &WorldConfig,
        search: &BeamSearch,
        threads: usize,
    ) -> Result<Self, LearnError> {
        crate::offline::ranker::check_slot_reward_world(data, world, "beam labels")?;
        let started = std::time::Instant::now();
        let (m, slots) = (data.num_uavs, data.slot_count());
        let threads = threads.clamp(1, slots.max(1));
        let chunk = slots.div_ceil(threads);
        let parts = std::thread::scope(|scope| {
            let handles: Vec<_> = (0..threads)
                .map(|i| {
                    let range = i * chunk..((i + 1) * chunk).min(slots);
                    scope.spawn(move || label_range(data, world, search, range))
                })
                .collect();
            handles.into_iter().map(|h| h.join().expect("a label thread panicked")).collect::<Vec<_>>()
        });
        let mut labels = BeamLabels {
            num_uavs: m,
            beams: Vec::with_capacity(slots * m * 3),
            labelled: Vec::with_capacity(slots),
            logged_reward: Vec::with_capacity(slots),
            best_response_reward: Vec::with_capacity(slots),
            label_reward: Vec::with_capacity(slots),
            search: *search,
            digest: data.digest.clone(),
            seconds: 0.0,
        };
        let mut worst = 0.0f64;
        for part in parts {
            let part = part?;
            worst = worst.max(part.worst_mismatch);
            labels.beams.extend(part.beams);
            labels.labelled.extend(part.labelled);
            labels.logged_reward.extend(part.logged_reward);
            labels.best_response_reward.extend(part.best_response_reward);
            labels.label_reward.extend(part.label_reward);
        }
        if worst > 1e-3 {
            return Err(LearnError::Data(format!(
                "beam labels: this world config recomputes the log's rewards only to within {worst:.3e}; give the \
                 world config the log was recorded with"
            )));
        }
        labels.seconds = started.elapsed().as_secs_f64();
        Ok(labels)
    }

    /// The cached labels of `data` under `cache_dir` if they were computed for the same dataset, world and
    /// search, else computed and cached (written atomically). Returns the labels and the file.
    pub fn load_or_compute(
        data: &OfflineData,
        world: &WorldConfig,
        search: &BeamSearch,
        cache_dir: &Path,
        threads: usize,
    ) -> Result<(Self, PathBuf), LearnError> {
        let key = cache_key(&data.digest, world, search);
        let path = cache_dir.join(format!("beam_labels_{}.safetensors", &key[..32]));
        if path.exists() {
            match Self::read(&path, &key, data) {
                Ok(labels) => return Ok((labels, path)),
                Err(e) => eprintln!("beam labels: {e}; computing them again"),
            }
        }
        let labels = Self::compute(data, world, search, threads)?;
        std::fs::create_dir_all(cache_dir).map_err(|cause| LearnError::Io { path: cache_dir.into(), cause })?;
        labels.write(&path, &key)?;
        Ok((labels, path))
    }

    /// Makes these labels (computed for `data`'s log) its training data: its windows and label actions
    /// carry them from now on. Labels of another log are refused.
    pub fn attach_to(&self, data: &mut OfflineData) -> Result<(), LearnError> {
        if self.digest != data.digest || self.slot_count() != data.slot_count() || self.num_uavs != data.num_uavs {
            return Err(LearnError::Data(format!(
                "beam labels of dataset {} ({} slots, M = {}) do not belong to this log ({}, {} slots, M = {})",
                self.digest,
                self.slot_count(),
                self.num_uavs,
                data.digest,
                data.slot_count(),
                data.num_uavs
            )));
        }
        let slots = data.slot_count();
        let mut attached = AttachedLabels {
            actions: Vec::with_capacity(slots * data.num_uavs * ACTION_SIZE),
            labelled: self.labelled.clone(),
            gain: Vec::with_capacity(slots),
        };
        for t in 0..slots {
            attached.actions.extend(self.joint_action(t, data.joint_action(t)).iter().map(|v| v.clamp(-1.0, 1.0)));
            let gain = (self.label_reward[t] - self.logged_reward[t]).max(0.0) * data.reward_scale;
            attached.gain.push(gain as f32);
        }
        data.set_labels(attached);
        Ok(())
    }

    /// The label of slot `t`: the logged joint action with each UAV's beams replaced (`[M·6]`).
    pub fn joint_action(&self, t: usize, logged: &[f32]) -> Vec<f32> {
        let m = self.num_uavs;
        let mut out = logged.to_vec();
        for uav in 0..m {
            out[uav * ACTION_SIZE + 3..uav * ACTION_SIZE + 6].copy_from_slice(&self.beams[(t * m + uav) * 3..][..3]);
        }
        out
    }

    pub fn slot_count(&self) -> usize {
        self.labelled.len()
    }

    fn write(&self, path: &Path, key: &str) -> Result<(), LearnError> {
        let bad = |reason: String| LearnError::Checkpoint { path: path.display().to_string(), reason };
        let bytes = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let beams: Vec<u8> = self.beams.iter().flat_map(|x| x.to_le_bytes()).collect();
        let labelled: Vec<u8> = self.labelled.iter().map(|&l| l as u8).collect();
        let rewards = [bytes(&self.logged_reward), bytes(&self.best_response_reward), bytes(&self.label_reward)];
        let (n, m) = (self.slot_count(), self.num_uavs);
        fn view<'a>(dtype: Dtype, shape: Vec<usize>, data: &'a [u8]) -> Result<TensorView<'a>, String> {
            TensorView::new(dtype, shape, data).map_err(|e| format!("{e:?}"))
        }
        let tensors = vec![
            ("beams", view(Dtype::F32, vec![n, m, 3], &beams).map_err(bad)?),
            ("labelled", view(Dtype::U8, vec![n], &labelled).map_err(bad)?),
            ("logged_reward", view(Dtype::F64, vec![n], &rewards[0]).map_err(bad)?),
            ("best_response_reward", view(Dtype::F64, vec![n], &rewards[1]).map_err(bad)?),
            ("label_reward", view(Dtype::F64, vec![n], &rewards[2]).map_err(bad)?),
        ];
        let metadata = HashMap::from([
            ("key".to_string(), key.to_string()),
            ("digest".to_string(), self.digest.clone()),
            ("search".to_string(), serde_json::to_string(&self.search).expect("a search serializes")),
            ("seconds".to_string(), self.seconds.to_string()),
        ]);
        let tmp = path.with_extension("tmp");
        safetensors::tensor::serialize_to_file(tensors, &Some(metadata), &tmp).map_err(|e| bad(format!("{e:?}")))?;
        std::fs::rename(&tmp, path).map_err(|cause| LearnError::Io { path: path.into(), cause })
    }

    fn read(path: &Path, key: &str, data: &OfflineData) -> Result<Self, LearnError> {
        let bad = |reason: String| LearnError::Checkpoint { path: path.display().to_string(), reason };
        let buffer = std::fs::read(path).map_err(|cause| LearnError::Io { path: path.into(), cause })?;
        let (_, metadata) = SafeTensors::read_metadata(&buffer).map_err(|e| bad(format!("unreadable: {e:?}")))?;
        let meta = metadata.metadata().clone().unwrap_or_default();
        if meta.get("key").map(String::as_str) != Some(key) {
            return Err(bad("labels of another dataset, world or search".into()));
        }
        let file = SafeTensors::deserialize(&buffer).map_err(|e| bad(format!("unreadable: {e:?}")))?;
        let (n, m) = (data.slot_count(), data.num_uavs);
        let tensor = |name: &str, dtype: Dtype, shape: &[usize]| -> Result<Vec<u8>, LearnError> {
            let t = file.tensor(name).map_err(|e| bad(format!("`{name}`: {e:?}")))?;
            if t.dtype() != dtype || t.shape() != shape {
                return Err(bad(format!("`{name}` is {:?} {:?}, expected {dtype:?} {shape:?}", t.dtype(), t.shape())));
            }
            Ok(t.data().to_vec())
        };
        let f64s = |name: &str| -> Result<Vec<f64>, LearnError> {
            let raw = tensor(name, Dtype::F64, &[n])?;
            Ok(raw.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
        };
        let beams = tensor("beams", Dtype::F32, &[n, m, 3])?
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect();
        let search = meta.get("search").and_then(|s| serde_json::from_str(s).ok()).unwrap_or_default();
        Ok(BeamLabels {
            num_uavs: m,
            beams,
            labelled: tensor("labelled", Dtype::U8, &[n])?.iter().map(|&b| b != 0).collect(),
            logged_reward: f64s("logged_reward")?,
            best_response_reward: f64s("best_response_reward")?,
            label_reward: f64s("label_reward")?,
            search,
            digest: data.digest.clone(),
            seconds: 0.0,
        })
    }
}

/// What one thread labelled.
struct Part {
    beams: Vec<f32>,
    labelled: Vec<bool>,
    logged_reward: Vec<f64>,
    best_response_reward: Vec<f64>,
    label_reward: Vec<f64>,
    /// The largest |recomputed − logged| reward of the logged joint action.
    worst_mismatch: f64,
}

fn label_range(
    data: &OfflineData,
    world: &WorldConfig,
    search: &BeamSearch,
    range: std::ops::Range<usize>,
) -> Result<Part, LearnError> {
    let m = data.num_uavs;
    let mut scratch = World::new(world.clone())?;
    let mut part = Part {
        beams: Vec::with_capacity(range.len() * m * 3),
        labelled: Vec::with_capacity(range.len()),
        logged_reward: Vec::with_capacity(range.len()),
        best_response_reward: Vec::with_capacity(range.len()),
        label_reward: Vec::with_capacity(range.len()),
        worst_mismatch: 0.0,
    };
    for t in range {
        let logged: Vec<Action> =
            data.joint_action(t).chunks(ACTION_SIZE).map(|c| std::array::from_fn(|i| c[i])).collect();
        let Some(raw) = data.end_positions(t) else {
            part.beams.extend(logged.iter().flat_map(|a| a[3..6].iter().copied()));
            part.labelled.push(false);
            let r = data.logged_reward(t);
            part.logged_reward.push(r);
            part.best_response_reward.push(r);
            part.label_reward.push(r);
            continue;
        };
        let end = scratch
            .positions_in_state(raw)
            .ok_or_else(|| LearnError::Data(format!("beam labels: slot {t}: state too short for this world")))?;
        let optimum = isac::beams::optimum_at(&mut scratch, &end, &logged, search);
        part.worst_mismatch = part.worst_mismatch.max((optimum.start_reward - data.logged_reward(t)).abs());
        part.beams.extend(optimum.joint.iter().flat_map(|a| a[3..6].iter().copied()));
        part.labelled.push(true);
        part.logged_reward.push(optimum.start_reward);
        part.best_response_reward.push(optimum.best_response_reward);
        part.label_reward.push(optimum.reward);
    }
    Ok(part)
}

/// Computes `data`'s labels in its own world with the default search (no cache) and attaches them: what
/// tests and benches that train label-reading methods on a small log need.
pub fn attach_computed(data: &mut OfflineData, threads: usize) -> Result<(), LearnError> {
    let labels = BeamLabels::compute(data, &data.world, &BeamSearch::default(), threads)?;
    labels.attach_to(data)
}

/// SHA-256 of what the labels depend on: the dataset, the world config, the search and this code's
/// version of them.
fn cache_key(digest: &str, world: &WorldConfig, search: &BeamSearch) -> String {
    use sha2::{Digest, Sha256};
    let text = serde_json::json!({ "version": LABELS_VERSION, "digest": digest, "world": world, "search": search });
    Sha256::digest(text.to_string().as_bytes()).iter().map(|b| format!("{b:02x}")).collect()
}

/// Where labels are cached unless a command is told otherwise: `$XDG_CACHE_HOME/aeris-rs/beam-labels`
/// (`~/.cache/...` without it), the place command-line tools keep what they can recompute.
pub fn default_cache_dir() -> PathBuf {
    std::env::var_os("XDG_CACHE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir)
        .join("aeris-rs")
        .join("beam-labels")
}
