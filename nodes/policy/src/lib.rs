//! What a deployed actor needs from learning, and no more: the actor networks (MLP and return-conditioned
//! Transformer), self-describing checkpoints (safetensors weights + JSON sidecar) and the learned-policy
//! adapter behind `isac::Policy`. The offline algorithms and the bag stack are in `aeris-learn`, which
//! builds on this crate; the `actor` node links only this one.

pub mod checkpoint;
pub mod nets;

pub use checkpoint::{LearnedPolicy, Sidecar};

/// Why a checkpoint could not be loaded or run, and (in `aeris-learn`) why learning failed.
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
    #[error("libtorch: {}", torch_message(.0))]
    Torch(#[from] tch::TchError),
    // The cause is in the message and not also the error's source, so that a report printing the chain
    // (anyhow's `{:#}`) names it once.
    #[error("{}: {cause}", .path.display())]
    Io { path: std::path::PathBuf, cause: std::io::Error },
    #[error("{}: {cause}", .path.display())]
    Json { path: std::path::PathBuf, cause: serde_json::Error },
    #[error(transparent)]
    Rollout(#[from] isac::RolloutError),
    #[error(transparent)]
    Policy(#[from] isac::PolicyError),
    #[error(transparent)]
    Overlay(#[from] aeris_overlay::OverlayError),
    /// A hyperparameter out of its range, or a combination that cannot train.
    #[error("{0}")]
    InvalidConfig(String),
    #[error("unknown preset `{0}` (smoke, cpu, paper)")]
    UnknownPreset(String),
    #[error("{0}")]
    UnknownPolicy(String),
    /// A log (or a slice of it) that cannot be trained on or tested against, and why.
    #[error("{0}")]
    Data(String),
    /// A loss that became NaN or infinite.
    #[error("{algorithm}: {loss} became {value} at step {step} (try a lower learning rate)")]
    Diverged { algorithm: String, loss: String, value: f64, step: usize },
    /// A run folder that cannot be resumed.
    #[error("{0}")]
    Resume(String),
}

/// Set to 1 to keep libtorch's C++ backtrace in error messages (docs/ros2.md, the logging paragraph).
pub const TORCH_BACKTRACE_ENV: &str = "AERIS_TORCH_BACKTRACE";

/// A libtorch error as one line a user can act on: its message without the C++ backtrace that follows
/// it, unless `AERIS_TORCH_BACKTRACE=1` asks for the whole text.
pub fn torch_message(error: &tch::TchError) -> String {
    let text = error.to_string();
    if std::env::var(TORCH_BACKTRACE_ENV).is_ok_and(|v| v == "1") {
        return text;
    }
    let first = text.split("Exception raised from").next().unwrap_or_default();
    let line = first.lines().map(str::trim).find(|l| !l.is_empty()).unwrap_or_default();
    let line = line.trim_start_matches("Internal torch error:").trim();
    if line.is_empty() { "unknown libtorch error" } else { line }.to_string()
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

/// The prefix of the deployable reference controller: `local-beams:BASE` flies BASE's movement with each
/// UAV's beams optimized from its own observation (`isac::beams::LocalBeams`).
pub const LOCAL_BEAMS: &str = "local-beams:";

/// The prefix of the global-state oracle: `oracle-beams:BASE` flies BASE's movement with the joint optimum
/// of every UAV's beams at the geometry the slot ends in. It reads every position, so only evaluation runs
/// it (`aeris_learn::evaluation`); a UAV cannot.
pub const ORACLE_BEAMS: &str = "oracle-beams:";

/// The policy a `policy` setting names: `heuristic`, the path of a checkpoint (`.safetensors` with its
/// `.json` sidecar), or `local-beams:` before either. One object per UAV; learned ones run libtorch on the
/// calling thread. `oracle-beams:` is refused: a UAV does not know the global state it needs.
pub fn policy_from_spec(spec: &str, world: &isac::WorldConfig) -> Result<Box<dyn isac::Policy>, LearnError> {
    if let Some(base) = spec.strip_prefix(LOCAL_BEAMS) {
        let base = policy_from_spec(base, world)?;
        return Ok(Box::new(isac::LocalBeams::new(base, world, isac::BeamSearch::default())?));
    }
    refuse_oracle(spec)?;
    match spec {
        "heuristic" => Ok(Box::new(isac::HeuristicPolicy::new(world))),
        path => Ok(Box::new(load_checkpoint_spec(path, world)?)),
    }
}

fn refuse_oracle(spec: &str) -> Result<(), LearnError> {
    if spec.starts_with(ORACLE_BEAMS) {
        return Err(LearnError::UnknownPolicy(format!(
            "`{spec}`: the global-state oracle reads every UAV's and user's position, which no UAV has; it \
             runs in evaluation only (`trainer evaluate --policy {spec}`); `{LOCAL_BEAMS}...` is the deployable \
             beam optimizer"
        )));
    }
    Ok(())
}

fn load_checkpoint_spec(spec: &str, world: &isac::WorldConfig) -> Result<LearnedPolicy, LearnError> {
    let p = std::path::Path::new(spec);
    let (weights, _) = checkpoint::checkpoint_paths(p);
    if !weights.exists() {
        return Err(LearnError::UnknownPolicy(format!(
            "unknown policy `{spec}`: not `heuristic`, `{LOCAL_BEAMS}BASE` or `{ORACLE_BEAMS}BASE`, and no \
             checkpoint {} exists",
            weights.display()
        )));
    }
    LearnedPolicy::load(p, world.observation_layout().len())
}

/// [`policy_from_spec`] for many rows at once (batched evaluation): a checkpoint acts on every row in one
/// network call per slot; the heuristic runs one instance per row. `oracle-beams:` is refused here too
/// (`aeris_learn::evaluation` runs it with the world in hand).
pub fn batch_policy_from_spec(spec: &str, world: &isac::WorldConfig) -> Result<Box<dyn isac::BatchPolicy>, LearnError> {
    if let Some(base) = spec.strip_prefix(LOCAL_BEAMS) {
        let base = batch_policy_from_spec(base, world)?;
        return Ok(Box::new(isac::LocalBeamsBatch::batch(base, world, isac::BeamSearch::default())?));
    }
    refuse_oracle(spec)?;
    match spec {
        "heuristic" => {
            let world = world.clone();
            Ok(Box::new(isac::PerRow::new(Box::new(move || Box::new(isac::HeuristicPolicy::new(&world))))))
        }
        path => Ok(Box::new(load_checkpoint_spec(path, world)?)),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_uav_gets_the_local_beam_optimizer_but_not_the_oracle() {
        let world = isac::WorldConfig::default();
        let local = super::policy_from_spec("local-beams:heuristic", &world).unwrap();
        assert_eq!(local.name(), "local-beams:heuristic");
        for spec in ["oracle-beams:heuristic", "local-beams:oracle-beams:heuristic"] {
            let err = super::policy_from_spec(spec, &world).err().expect("refused").to_string();
            assert!(err.contains("evaluation only"), "{spec}: {err}");
            assert!(super::batch_policy_from_spec(spec, &world).is_err(), "{spec}");
        }
        let err =
            super::policy_from_spec("local-beams:/no/such.safetensors", &world).err().expect("missing").to_string();
        assert!(err.contains("no checkpoint /no/such.safetensors exists"), "{err}");
    }

    #[test]
    fn a_libtorch_error_is_its_first_line_without_the_backtrace() {
        let raw = "shape '[24, 35]' is invalid for input of size 560\nException raised from infer_size_impl at \
                   aten/src/ATen/InferSize.h:94 (most recent call first):\nframe #0: c10::Error::Error(...)";
        let error = tch::TchError::Torch(raw.into());
        if std::env::var(super::TORCH_BACKTRACE_ENV).is_err() {
            assert_eq!(super::torch_message(&error), "shape '[24, 35]' is invalid for input of size 560");
        }
        assert_eq!(super::torch_message(&tch::TchError::Torch(String::new())), "unknown libtorch error");
    }
}
