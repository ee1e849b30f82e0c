//! Learning on libtorch through `tch`: the online TD3 behavior controller, the offline algorithms, replay and
//! evaluation. No ROS in here. The networks, checkpoints and the learned-policy adapter a deployed actor
//! needs live in `aeris-policy` (re-exported here), so the actor links none of this crate.

pub use aeris_policy::{
    batch_policy_from_spec, checkpoint, device, nets, policy_from_spec, set_threads, LearnError, LearnedPolicy,
    Sidecar, LOCAL_BEAMS, ORACLE_BEAMS,
};

pub mod evaluation;
pub mod headroom;
pub mod labels;
pub mod offline;
pub mod plan;
pub mod replay;
pub mod seeds;
pub mod stats;
pub mod td3;

/// The budget presets every offline algorithm and TD3 share (`OfflineConfig::preset`, `Td3Config::preset`).
pub const PRESETS: [&str; 3] = ["smoke", "cpu", "paper"];

/// The preset every subcommand takes when none is named: the one that finishes in minutes.
pub const DEFAULT_PRESET: &str = PRESETS[0];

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

/// A target network: a fresh store built like `source` and holding a copy of its values.
pub fn target_of<T>(
    source: &tch::nn::VarStore,
    build: impl FnOnce(&tch::nn::Path) -> T,
) -> Result<(tch::nn::VarStore, T), LearnError> {
    let mut vs = tch::nn::VarStore::new(source.device());
    let net = build(&vs.root());
    vs.copy(source)?;
    Ok((vs, net))
}

/// `base` with the keys of a YAML (or JSON) document laid over it ([`aeris_overlay::overlay`], the one
/// layering rule); unknown keys are errors naming them (the config structs deny them).
pub fn overlay<T: serde::Serialize + serde::de::DeserializeOwned>(
    base: &T,
    text: &str,
    what: &str,
) -> Result<T, LearnError> {
    Ok(aeris_overlay::overlay(base, text, what)?)
}

/// Saves each named store as `DIR/{prefix}{name}.safetensors` (a run's resumable networks).
pub(crate) fn save_stores(
    dir: &std::path::Path,
    prefix: &str,
    stores: Vec<(&'static str, &tch::nn::VarStore)>,
) -> Result<(), LearnError> {
    for (name, vs) in stores {
        let path = dir.join(format!("{prefix}{name}.safetensors"));
        vs.save(&path)
            .map_err(|e| LearnError::Checkpoint { path: path.display().to_string(), reason: e.to_string() })?;
    }
    Ok(())
}

/// Loads what [`save_stores`] wrote into the stores of the same names.
pub(crate) fn load_stores(
    dir: &std::path::Path,
    prefix: &str,
    stores: Vec<(&'static str, &mut tch::nn::VarStore)>,
) -> Result<(), LearnError> {
    for (name, vs) in stores {
        let path = dir.join(format!("{prefix}{name}.safetensors"));
        vs.load(&path).map_err(|e| LearnError::Checkpoint {
            path: path.display().to_string(),
            reason: format!("cannot resume: {e}"),
        })?;
    }
    Ok(())
}

/// Writes `text` to `path` through a temporary file and a rename: a reader sees the old or the new file.
pub(crate) fn write_atomically(path: &std::path::Path, text: &str) -> Result<(), LearnError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| LearnError::Checkpoint { path: path.display().to_string(), reason: e.to_string() })
}
