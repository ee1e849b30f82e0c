//! Self-describing actor checkpoints: weights as safetensors (`NAME.safetensors`) and a JSON sidecar
//! (`NAME.json`) with the architecture, the observation layout version, the normalization statistics and
//! the training config, so the actor node can rebuild the policy from the file alone.

use crate::nets::{MlpActor, MlpConfig, TransformerActor, TransformerConfig};
use crate::LearnError;
use aeris_msgs::layout::{ACTION_SIZE, LAYOUT_VERSION};
use isac::{Action, BatchPolicy, HeuristicPolicy, Policy, PolicyError};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use tch::{nn, Device, Kind, Tensor};

pub const FORMAT: &str = "aeris-checkpoint/1";

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Architecture {
    MlpActor(MlpConfig),
    TransformerActor {
        #[serde(flatten)]
        config: TransformerConfig,
        /// Returns-to-go are divided by this before they enter the network.
        return_scale: f64,
        /// R̂ of the first slot of an episode (unscaled); each slot subtracts the reward it observed.
        target_return: f64,
    },
}

/// Observation normalization (o − mean) / (std + 1e-3), as TD3+BC and most reference codes do it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Normalization {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

impl Normalization {
    pub fn identity(n: usize) -> Self {
        Normalization { mean: vec![0.0; n], std: vec![1.0 - 1e-3; n] }
    }

    /// From rows of observations.
    pub fn fit<'a>(rows: impl Iterator<Item = &'a [f32]>, n: usize) -> Self {
        let (mut sum, mut sq, mut count) = (vec![0.0f64; n], vec![0.0f64; n], 0usize);
        for r in rows {
            for i in 0..n {
                sum[i] += r[i] as f64;
                sq[i] += (r[i] as f64).powi(2);
            }
            count += 1;
        }
        let c = count.max(1) as f64;
        let mean: Vec<f32> = sum.iter().map(|s| (s / c) as f32).collect();
        let std = sq.iter().zip(&mean).map(|(q, m)| ((q / c - (*m as f64).powi(2)).max(0.0).sqrt()) as f32).collect();
        Normalization { mean, std }
    }

    pub fn apply(&self, x: &Tensor) -> Tensor {
        let device = x.device();
        let mean = Tensor::from_slice(&self.mean).to_device(device);
        let std = Tensor::from_slice(&self.std).to_device(device);
        (x - mean) / (std + 1e-3)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sidecar {
    pub format: String,
    pub layout_version: u32,
    pub observation_len: usize,
    pub action_size: usize,
    pub architecture: Architecture,
    pub normalization: Normalization,
    /// Which algorithm made it (td3, bc, star_crdt, ...).
    pub algorithm: String,
    /// The training config, for provenance.
    pub training: serde_json::Value,
    /// Set when the network learned a correction to this controller rather than the whole action
    /// ([`crate::nets::residual_action`]): the checkpoint carries the controller, so it acts the same in
    /// any world it is loaded into.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_base: Option<HeuristicPolicy>,
}

impl Sidecar {
    /// The sidecar of an actor with this architecture, for the current observation layout.
    pub fn new(
        architecture: Architecture,
        normalization: Normalization,
        algorithm: &str,
        training: serde_json::Value,
    ) -> Self {
        let (observation_len, action_size) = match &architecture {
            Architecture::MlpActor(c) => (c.observation_len, c.action_size),
            Architecture::TransformerActor { config, .. } => (config.observation_len, config.action_size),
        };
        Sidecar {
            format: FORMAT.into(),
            layout_version: LAYOUT_VERSION,
            observation_len,
            action_size,
            architecture,
            normalization,
            algorithm: algorithm.into(),
            training,
            residual_base: None,
        }
    }

    /// The same sidecar for an actor that corrects `base`'s actions.
    pub fn residual_on(self, base: HeuristicPolicy) -> Self {
        Sidecar { residual_base: Some(base), ..self }
    }
}

/// `base`'s actions on rows of raw observations `[R, n]` → `[R, 6]`: the input of a residual actor.
pub fn base_actions(base: &HeuristicPolicy, observations: &Tensor) -> Result<Tensor, PolicyError> {
    let n = base.observation_len();
    let values = Vec::<f32>::try_from(observations.to_device(Device::Cpu).to_kind(Kind::Float).reshape([-1]))
        .map_err(|e| PolicyError::Failed(e.to_string()))?;
    let mut out = Vec::with_capacity(values.len() / n.max(1) * ACTION_SIZE);
    for row in values.chunks(n.max(1)) {
        out.extend_from_slice(&base.action(row)?);
    }
    Ok(Tensor::from_slice(&out).view([-1, ACTION_SIZE as i64]).to_device(observations.device()))
}

/// `x.safetensors` / `x.json` / `x` → the pair of paths.
pub fn checkpoint_paths(path: &Path) -> (PathBuf, PathBuf) {
    let base = match path.extension().and_then(|e| e.to_str()) {
        Some("safetensors") | Some("json") => path.with_extension(""),
        _ => path.to_path_buf(),
    };
    (base.with_extension("safetensors"), base.with_extension("json"))
}

/// Writes the weights of `vs` and the sidecar.
pub fn save(vs: &nn::VarStore, sidecar: &Sidecar, path: &Path) -> Result<PathBuf, LearnError> {
    let (weights, meta) = checkpoint_paths(path);
    if let Some(dir) = weights.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| LearnError::Checkpoint { path: dir.display().to_string(), reason: e.to_string() })?;
    }
    vs.save(&weights)
        .map_err(|e| LearnError::Checkpoint { path: weights.display().to_string(), reason: e.to_string() })?;
    let text = serde_json::to_string_pretty(sidecar).expect("sidecar serializes");
    std::fs::write(&meta, text)
        .map_err(|e| LearnError::Checkpoint { path: meta.display().to_string(), reason: e.to_string() })?;
    Ok(weights)
}

/// Compares the tensor names and shapes in the weights' safetensors header with the architecture the
/// sidecar builds in `vs`, so a sidecar that does not fit its weights is refused with the tensor and both
/// shapes named, before libtorch sees the file.
fn check_weight_shapes(vs: &nn::VarStore, weights: &Path) -> Result<(), LearnError> {
    let refuse = |reason: String| LearnError::Checkpoint { path: weights.display().to_string(), reason };
    let bytes = std::fs::read(weights).map_err(|e| refuse(format!("cannot read the weights: {e}")))?;
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes)
        .map_err(|e| refuse(format!("not a safetensors file: {e:?}")))?;
    let stored = header.tensors();
    let mut needed: Vec<(String, Vec<i64>)> = vs.variables().into_iter().map(|(n, t)| (n, t.size())).collect();
    needed.sort();
    for (name, shape) in needed {
        let Some(info) = stored.get(&name) else {
            return Err(refuse(format!(
                "the sidecar's architecture needs tensor `{name}` {shape:?}; the weights lack it"
            )));
        };
        let held: Vec<i64> = info.shape.iter().map(|&d| d as i64).collect();
        if held != shape {
            return Err(refuse(format!(
                "the weights do not fit the sidecar's architecture: tensor `{name}` is {held:?} in the weights, \
                 {shape:?} in the architecture"
            )));
        }
    }
    Ok(())
}

pub fn read_sidecar(path: &Path) -> Result<Sidecar, LearnError> {
    let (_, meta) = checkpoint_paths(path);
    let text = std::fs::read_to_string(&meta)
        .map_err(|e| LearnError::Checkpoint { path: meta.display().to_string(), reason: format!("no sidecar: {e}") })?;
    let sidecar: Sidecar = serde_json::from_str(&text)
        .map_err(|e| LearnError::Checkpoint { path: meta.display().to_string(), reason: e.to_string() })?;
    if sidecar.format != FORMAT {
        return Err(LearnError::Checkpoint {
            path: meta.display().to_string(),
            reason: format!("format `{}`, expected `{FORMAT}`", sidecar.format),
        });
    }
    Ok(sidecar)
}

enum Net {
    Mlp(MlpActor),
    Transformer { net: Box<TransformerActor>, return_scale: f64, target_return: f64 },
}

struct Step {
    rtg: f32,
    obs: Vec<f32>,
    act: Action,
    t: i64,
}

/// One UAV's history as a Transformer actor keeps it: its last K slots, its slot count, its return-to-go.
struct RowHistory {
    steps: VecDeque<Step>,
    slot: usize,
    rtg: f64,
}

/// A learned actor behind the `isac::Policy` interface (one UAV: what the actor node runs) and the
/// `isac::BatchPolicy` one (many rows at once: batched evaluation). Both go through `act_rows`, so a row's
/// history and action are computed the same way whether it is alone or in a batch.
pub struct LearnedPolicy {
    name: String,
    sidecar: Sidecar,
    _vs: nn::VarStore,
    net: Net,
    reward_index: usize,
    rows: Vec<RowHistory>,
}

impl LearnedPolicy {
    /// Loads a checkpoint for a world whose observations have `observation_len` features of layout
    /// `layout_version`; refuses one made for another layout or action size.
    pub fn load(path: &Path, observation_len: usize) -> Result<LearnedPolicy, LearnError> {
        let sidecar = read_sidecar(path)?;
        let (weights, _) = checkpoint_paths(path);
        let here = weights.display().to_string();
        if sidecar.layout_version != LAYOUT_VERSION {
            return Err(LearnError::Mismatch {
                path: here,
                reason: format!(
                    "observation layout {} but this build reads layout {LAYOUT_VERSION}",
                    sidecar.layout_version
                ),
            });
        }
        if sidecar.observation_len != observation_len {
            return Err(LearnError::Mismatch {
                path: here,
                reason: format!(
                    "made for {} observation features, this world has {observation_len}",
                    sidecar.observation_len
                ),
            });
        }
        if sidecar.action_size != ACTION_SIZE {
            return Err(LearnError::Mismatch {
                path: here,
                reason: format!("action size {}, the world takes {ACTION_SIZE}", sidecar.action_size),
            });
        }
        match (&sidecar.residual_base, &sidecar.architecture) {
            (Some(_), Architecture::TransformerActor { .. }) => {
                return Err(LearnError::Mismatch {
                    path: here,
                    reason: "a residual base is only defined for an MLP actor".into(),
                })
            }
            (Some(base), _) if base.observation_len() != observation_len => {
                return Err(LearnError::Mismatch {
                    path: here,
                    reason: format!(
                        "its residual base reads {} observation features, this world has {observation_len}",
                        base.observation_len()
                    ),
                })
            }
            _ => {}
        }
        let mut vs = nn::VarStore::new(Device::Cpu);
        let net = match &sidecar.architecture {
            Architecture::MlpActor(c) => Net::Mlp(MlpActor::new(&vs.root(), c.clone())),
            Architecture::TransformerActor { config, return_scale, target_return } => Net::Transformer {
                net: Box::new(TransformerActor::new(&vs.root(), config.clone())),
                return_scale: *return_scale,
                target_return: *target_return,
            },
        };
        check_weight_shapes(&vs, &weights)?;
        vs.load(&weights).map_err(|e| LearnError::Checkpoint {
            path: here.clone(),
            reason: format!("weights do not fit the sidecar's architecture: {}", crate::torch_message(&e)),
        })?;
        vs.freeze();
        Ok(LearnedPolicy {
            name: format!(
                "{} ({})",
                sidecar.algorithm,
                weights.file_name().map_or_else(String::new, |n| n.to_string_lossy().into_owned())
            ),
            // The previous local reward is the last feature of every layout (aeris_msgs::layout).
            reward_index: observation_len - 1,
            sidecar,
            _vs: vs,
            net,
            rows: Vec::new(),
        })
    }

    pub fn sidecar(&self) -> &Sidecar {
        &self.sidecar
    }

    /// The Transformer of a history actor (None for an MLP), for diagnostics on logged windows.
    pub fn transformer(&self) -> Option<&TransformerActor> {
        match &self.net {
            Net::Transformer { net, .. } => Some(net),
            Net::Mlp(_) => None,
        }
    }

    /// An MLP actor's actions on observations already normalized `[.., n]` → `[.., 6]` (None for a
    /// Transformer, which needs its history, and for a residual actor, whose base reads raw observations).
    pub fn forward_normalized(&self, obs: &Tensor) -> Option<Tensor> {
        match &self.net {
            Net::Mlp(_) if self.sidecar.residual_base.is_some() => None,
            Net::Mlp(actor) => {
                let n = *obs.size().last().unwrap_or(&1);
                Some(actor.forward(&obs.reshape([-1, n])))
            }
            Net::Transformer { .. } => None,
        }
    }
}

impl BatchPolicy for LearnedPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset_rows(&mut self, rows: usize) {
        let rtg = match &self.net {
            Net::Transformer { target_return, .. } => *target_return,
            Net::Mlp(_) => 0.0,
        };
        self.rows.clear();
        self.rows.resize_with(rows, || RowHistory { steps: VecDeque::new(), slot: 0, rtg });
    }

    fn act_rows(&mut self, observations: &[f32], actions: &mut [Action]) -> Result<(), PolicyError> {
        let n = self.sidecar.observation_len;
        let r = actions.len();
        if observations.len() != r * n {
            return Err(PolicyError::ObservationSize { got: observations.len() / r.max(1), expected: n });
        }
        if self.rows.len() != r {
            self.reset_rows(r);
        }
        let raw = Tensor::from_slice(observations).view([r as i64, n as i64]);
        let obs = self.sidecar.normalization.apply(&raw);
        // A Transformer keeps each row's normalized observation in its history (r × n values).
        let normalized = match &self.net {
            Net::Transformer { .. } => {
                Vec::<f32>::try_from(obs.reshape([-1])).map_err(|e| PolicyError::Failed(e.to_string()))?
            }
            Net::Mlp(_) => Vec::new(),
        };
        let base = match &self.sidecar.residual_base {
            Some(base) => Some(base_actions(base, &raw)?),
            None => None,
        };
        let out: Tensor = tch::no_grad(|| match &self.net {
            Net::Mlp(actor) => actor.forward_on(&obs, base.as_ref()),
            Net::Transformer { net, return_scale, .. } => {
                let k = net.config.context;
                let (mut rtgs, mut obss) = (vec![0.0f32; r * k], vec![0.0f32; r * k * n]);
                let (mut acts, mut ts, mut valid) =
                    (vec![0.0f32; r * k * ACTION_SIZE], vec![0i64; r * k], vec![false; r * k]);
                for (i, row) in self.rows.iter_mut().enumerate() {
                    // The observation carries the local reward of the previous slot: spend it from the
                    // return-to-go.
                    if row.slot > 0 {
                        row.rtg -= observations[i * n + self.reward_index] as f64;
                    }
                    let o = normalized[i * n..(i + 1) * n].to_vec();
                    row.steps.push_back(Step {
                        rtg: (row.rtg / return_scale) as f32,
                        obs: o,
                        act: [0.0; 6],
                        t: row.slot as i64,
                    });
                    while row.steps.len() > k {
                        row.steps.pop_front();
                    }
                    // Left padding, as in training windows.
                    let pad = k - row.steps.len();
                    for (j, step) in row.steps.iter().enumerate() {
                        let at = i * k + pad + j;
                        rtgs[at] = step.rtg;
                        obss[at * n..(at + 1) * n].copy_from_slice(&step.obs);
                        acts[at * ACTION_SIZE..(at + 1) * ACTION_SIZE].copy_from_slice(&step.act);
                        ts[at] = step.t;
                        valid[at] = true;
                    }
                }
                let (r, k) = (r as i64, k as i64);
                let pred = net.forward(
                    &Tensor::from_slice(&rtgs).view([r, k, 1]),
                    &Tensor::from_slice(&obss).view([r, k, n as i64]),
                    &Tensor::from_slice(&acts).view([r, k, ACTION_SIZE as i64]),
                    &Tensor::from_slice(&ts).view([r, k]),
                    &Tensor::from_slice(&valid).view([r, k]),
                    false,
                );
                pred.select(1, k - 1)
            }
        });
        let values = Vec::<f32>::try_from(out.to_kind(Kind::Float).reshape([-1]))
            .map_err(|e| PolicyError::Failed(e.to_string()))?;
        if values.len() != r * ACTION_SIZE {
            return Err(PolicyError::Failed(format!("the network gave {} values for {r} rows", values.len())));
        }
        for ((a, v), row) in actions.iter_mut().zip(values.chunks(ACTION_SIZE)).zip(&mut self.rows) {
            a.copy_from_slice(v);
            if let Some(last) = row.steps.back_mut() {
                last.act = *a;
            }
            row.slot += 1;
        }
        Ok(())
    }
}

impl Policy for LearnedPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        self.reset_rows(1);
    }

    fn act(&mut self, observation: &[f32]) -> Result<Action, PolicyError> {
        if observation.len() != self.sidecar.observation_len {
            return Err(PolicyError::ObservationSize {
                got: observation.len(),
                expected: self.sidecar.observation_len,
            });
        }
        let mut action = [[0.0f32; ACTION_SIZE]];
        self.act_rows(observation, &mut action)?;
        Ok(action[0])
    }
}
