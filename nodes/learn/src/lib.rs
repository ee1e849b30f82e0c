//! Learning on libtorch through `tch` (SPEC §4): networks, self-describing checkpoints, the learned-policy
//! adapter behind `isac::Policy`, and the online TD3 behavior controller. No ROS in here.

pub mod checkpoint;
pub mod evaluation;
pub mod nets;
pub mod offline;
pub mod replay;
pub mod seeds;
pub mod td3;

pub use checkpoint::{LearnedPolicy, Sidecar};

/// The budget presets every offline algorithm and TD3 share (`OfflineConfig::preset`, `Td3Config::preset`).
pub const PRESETS: [&str; 3] = ["smoke", "cpu", "paper"];

#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error("checkpoint {path}: {reason}")]
    Checkpoint { path: String, reason: String },
    #[error("checkpoint {path} does not fit: {reason}")]
    Mismatch { path: String, reason: String },
    #[error(transparent)]
    World(#[from] isac::WorldError),
    #[error(transparent)]
    Config(#[from] isac::ConfigError),
    #[error(transparent)]
    Torch(#[from] tch::TchError),
    #[error("{0}")]
    Other(String),
}

/// CPU unless `cuda` is asked for and present.
pub fn device(cuda: bool) -> tch::Device {
    if cuda && tch::Cuda::is_available() {
        tch::Device::Cuda(0)
    } else {
        tch::Device::Cpu
    }
}

/// Intra-op threads of libtorch for this process (one per actor node: they share the cores).
pub fn set_threads(n: usize) {
    tch::set_num_threads(n.max(1) as i32);
}

/// Seeds libtorch's generator (weights init, noise) for a reproducible run.
pub fn seed_torch(seed: u64) {
    tch::manual_seed(seed as i64);
}

/// TD3's target policy smoothing: clip(a' + clip(ε, −c, c), −1, 1), ε ~ N(0, σ²) per element.
pub fn smoothed_target_action(action: &tch::Tensor, sigma: f64, clip: f64) -> tch::Tensor {
    let noise = (action.randn_like() * sigma).clamp(-clip, clip);
    (action + noise).clamp(-1.0, 1.0)
}

/// Polyak averaging θ' ← (1 − τ) θ' + τ θ, matching variables by name.
pub fn soft_update(target: &mut tch::nn::VarStore, source: &tch::nn::VarStore, tau: f64) {
    let src = source.variables();
    tch::no_grad(|| {
        for (name, mut t) in target.variables() {
            if let Some(s) = src.get(&name) {
                t.copy_(&(&t * (1.0 - tau) + s * tau));
            }
        }
    });
}

/// The policy a `policy` setting names: `heuristic`, or the path of a checkpoint (`.safetensors` with its
/// `.json` sidecar). One object per UAV; learned ones run libtorch on the calling thread.
pub fn policy_from_spec(spec: &str, world: &isac::WorldConfig) -> Result<Box<dyn isac::Policy>, LearnError> {
    match spec {
        "heuristic" => Ok(Box::new(isac::HeuristicPolicy::new(world))),
        path => Ok(Box::new(load_checkpoint_spec(path, world)?)),
    }
}

fn load_checkpoint_spec(spec: &str, world: &isac::WorldConfig) -> Result<LearnedPolicy, LearnError> {
    let p = std::path::Path::new(spec);
    let (weights, _) = checkpoint::checkpoint_paths(p);
    if !weights.exists() {
        return Err(LearnError::Other(format!(
            "unknown policy `{spec}`: not `heuristic` and no checkpoint {} exists",
            weights.display()
        )));
    }
    LearnedPolicy::load(p, world.observation_layout().len())
}

/// [`policy_from_spec`] for many rows at once (batched evaluation): a checkpoint acts on every row in one
/// network call per slot; the heuristic runs one instance per row.
pub fn batch_policy_from_spec(spec: &str, world: &isac::WorldConfig) -> Result<Box<dyn isac::BatchPolicy>, LearnError> {
    match spec {
        "heuristic" => {
            let world = world.clone();
            Ok(Box::new(isac::PerRow::new(Box::new(move || Box::new(isac::HeuristicPolicy::new(&world))))))
        }
        path => Ok(Box::new(load_checkpoint_spec(path, world)?)),
    }
}

/// `base` with the keys of a YAML (or JSON) document laid over it, nested sections merged key by key;
/// unknown keys are errors naming them (the config structs deny them). `what` names the file in errors.
pub fn overlay<T: serde::Serialize + serde::de::DeserializeOwned>(
    base: &T,
    text: &str,
    what: &str,
) -> Result<T, LearnError> {
    fn merge(base: &mut serde_json::Value, over: serde_json::Value) {
        match (base, over) {
            (serde_json::Value::Object(b), serde_json::Value::Object(o)) => {
                for (k, v) in o {
                    match b.get_mut(&k) {
                        Some(slot) => merge(slot, v),
                        None => {
                            b.insert(k, v);
                        }
                    }
                }
            }
            (slot, v) => *slot = v,
        }
    }
    let mut value = serde_json::to_value(base).map_err(|e| LearnError::Other(format!("{what}: {e}")))?;
    let over: serde_json::Value = serde_yaml::from_str(text).map_err(|e| LearnError::Other(format!("{what}: {e}")))?;
    merge(&mut value, over);
    serde_json::from_value(value).map_err(|e| LearnError::Other(format!("{what}: {e}")))
}
