//! The experiment plan of each preset, in one place: which methods are trained on which seeds, how many
//! log and evaluation episodes each stage draws, which protocols are evaluated and where their results
//! live, which checkpoint every method deploys and which seed's becomes the embedded default. The shell
//! executors (`pipeline.sh`, `collect.sh`) read it from `trainer plan`; the report reads the same layout.

use crate::offline::registry::{self, ALGORITHMS};
use crate::seeds::{EVALUATION_RUN_SEED, LOG_RUN_SEED, TD3_TRAINING_RUN_SEED};
use crate::LearnError;
use std::fmt::Write as _;

/// The pre-registered selection rule (results/PROTOCOL.md): every method deploys its
/// last checkpoint; `best` (the log-only score's pick) is kept as a diagnostic only.
pub const DEPLOYED_CHECKPOINT: &str = "last";
/// The method whose checkpoint is the embedded default (demo.sh's fleet) and whose rollout is drawn.
pub const DEPLOYED_METHOD: &str = "star_crdt";
/// The evaluation folder of the paper's main table: random mobility, M = 3.
pub const RANDOM_PROTOCOL: &str = "random_m3";
/// The fleet size the log is flown and the actors are trained at.
pub const TRAINED_UAVS: usize = 3;
/// The road scene of the drawn rollout (the paper's Fig. 8), the densest of the shipped ones.
pub const TRAJECTORY_SCENE: &str = "helsinki_grid";

/// What one preset's pipeline runs.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentPlan {
    pub preset: &'static str,
    /// Offline training seeds (`trainer train --seed`).
    pub seeds: Vec<u64>,
    /// Whose STAR-CRDT checkpoint `pipeline.sh --export-default` copies to launch_scripts/models/.
    pub embedded_seed: u64,
    /// Episodes of the frozen log (run seed [`LOG_RUN_SEED`]).
    pub log_episodes: u64,
    /// Held-out episodes of the main table, and of every scale and road point.
    pub episodes: u64,
    pub scale_episodes: u64,
    pub scale_uavs: Vec<usize>,
    /// Shipped OpenStreetMap scenes (launch_scripts/scenes/NAME.yaml) and the fleet sizes flown on them.
    pub road_scenes: Vec<&'static str>,
    pub road_uavs: Vec<usize>,
}

/// One evaluation protocol: a folder under `RESULTS/eval` and what its evaluations vary.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Protocol {
    /// Random mobility at the trained fleet size, with the log's support test.
    Random,
    /// Random mobility with `M` UAVs, the trained actors unchanged.
    Scale(usize),
    /// A road scene with `uavs` UAVs.
    Road { scene: String, uavs: usize },
}

impl Protocol {
    /// Its folder name under `RESULTS/eval`.
    pub fn folder(&self) -> String {
        match self {
            Protocol::Random => RANDOM_PROTOCOL.to_string(),
            Protocol::Scale(m) => format!("scale_m{m}"),
            Protocol::Road { scene, uavs } => format!("road_{scene}_m{uavs}"),
        }
    }

    /// The protocol whose folder is `name`.
    pub fn parse(name: &str) -> Option<Protocol> {
        if name == RANDOM_PROTOCOL {
            return Some(Protocol::Random);
        }
        if let Some(m) = name.strip_prefix("scale_m") {
            return m.parse().ok().map(Protocol::Scale);
        }
        let (scene, m) = name.strip_prefix("road_")?.rsplit_once("_m")?;
        Some(Protocol::Road { scene: scene.to_string(), uavs: m.parse().ok()? })
    }
}

/// The file of one evaluation in a protocol folder: `<method>_seed<k>.json` for a trained method,
/// `<method>.json` for a reference (TD3, the heuristic).
pub fn evaluation_file(method: &str, seed: Option<u64>) -> String {
    match seed {
        Some(k) => format!("{method}_seed{k}.json"),
        None => format!("{method}.json"),
    }
}

/// The method and seed of an evaluation file's stem (the inverse of [`evaluation_file`]).
pub fn parse_evaluation_stem(stem: &str) -> (String, Option<u64>) {
    match stem.rsplit_once("_seed").and_then(|(m, s)| Some((m, s.parse().ok()?))) {
        Some((method, seed)) => (method.to_string(), Some(seed)),
        None => (stem.to_string(), None),
    }
}

/// The reference controllers of the beam headroom, evaluated on the main table's protocol beside TD3 and
/// the heuristic and never ranked with the learners: (method, policy prefix, base), the base being `td3`
/// (the behavior controller) or `heuristic`. `local-beams:` is deployable (each UAV's beams from its own
/// observation), `oracle-beams:` reads the global state (an upper reference, evaluation only).
pub const BEAM_REFERENCES: [(&str, &str, &str); 3] = [
    ("td3_local_beams", crate::LOCAL_BEAMS, "td3"),
    ("heuristic_local_beams", crate::LOCAL_BEAMS, "heuristic"),
    ("td3_oracle_beams", crate::ORACLE_BEAMS, "td3"),
];

/// Whether a report row is a reference (the heuristic, a beam reference) rather than a compared method.
pub fn is_reference(method: &str) -> bool {
    method == "heuristic" || BEAM_REFERENCES.iter().any(|(name, _, _)| *name == method)
}

/// The name a table gives a method (an offline algorithm, `td3`, a beam reference or `heuristic`).
pub fn display_name(method: &str) -> &str {
    if let Ok(algorithm) = registry::algorithm(method) {
        return algorithm.display_name;
    }
    match method {
        "td3" => "TD3 (behavior)",
        "td3_local_beams" => "TD3 + local beam optimizer (reference)",
        "heuristic_local_beams" => "Heuristic + local beam optimizer (reference)",
        "td3_oracle_beams" => "TD3 + global-state beam oracle (reference)",
        "heuristic" => "Heuristic (reference)",
        other => other,
    }
}

/// Every method a report has a row for, in table order: the offline algorithms, TD3 (the behavior
/// controller), then the references (the beam references and the heuristic).
pub fn reported_methods() -> Vec<(&'static str, &'static str)> {
    let references = BEAM_REFERENCES.iter().map(|(name, _, _)| *name);
    ALGORITHMS
        .iter()
        .copied()
        .chain(["td3"])
        .chain(references)
        .chain(["heuristic"])
        .map(|m| (m, display_name(m)))
        .collect()
}

impl ExperimentPlan {
    pub fn preset(name: &str) -> Result<ExperimentPlan, LearnError> {
        let (preset, seeds, log_episodes, episodes, scale_episodes) = match name {
            "smoke" => ("smoke", vec![1, 2], 3, 5, 2),
            "cpu" => ("cpu", vec![1, 2, 3, 4, 5], 1_000, 50, 10),
            "paper" => ("paper", vec![1, 2, 3, 4, 5], 1_000, 50, 50),
            other => return Err(LearnError::UnknownPreset(other.to_string())),
        };
        Ok(ExperimentPlan {
            preset,
            embedded_seed: seeds[0],
            seeds,
            log_episodes,
            episodes,
            scale_episodes,
            scale_uavs: vec![3, 4, 5, 6, 8],
            road_scenes: vec![TRAJECTORY_SCENE, "kotka_corridor", "kotka_sparse"],
            road_uavs: vec![3, 6],
        })
    }

    /// Every protocol with its episode count, main table first.
    pub fn protocols(&self) -> Vec<(Protocol, u64)> {
        let scale = self.scale_uavs.iter().map(|&m| (Protocol::Scale(m), self.scale_episodes));
        let roads = self.road_scenes.iter().flat_map(|scene| {
            self.road_uavs.iter().map(|&uavs| (Protocol::Road { scene: scene.to_string(), uavs }, self.scale_episodes))
        });
        std::iter::once((Protocol::Random, self.episodes)).chain(scale).chain(roads).collect()
    }

    /// The plan as shell assignments for `eval` (bash), one per line; `protocol_lines` holds one line
    /// per protocol: `FOLDER SUPPORT EPISODES UAVS SCENE` (SUPPORT `yes` where the log's support test
    /// applies, SCENE `-` off the roads).
    pub fn to_shell(&self) -> String {
        let words = |v: &[String]| v.join(" ");
        let seeds: Vec<String> = self.seeds.iter().map(u64::to_string).collect();
        let mut out = String::new();
        let _ = writeln!(out, "methods='{}'", ALGORITHMS.join(" "));
        let _ = writeln!(out, "seeds='{}'", words(&seeds));
        let _ = writeln!(out, "embedded_seed={}", self.embedded_seed);
        let _ = writeln!(out, "checkpoint={DEPLOYED_CHECKPOINT}");
        let _ = writeln!(out, "deployed_method={DEPLOYED_METHOD}");
        let _ = writeln!(out, "td3_seed={TD3_TRAINING_RUN_SEED}");
        let _ = writeln!(out, "log_run_seed={LOG_RUN_SEED}");
        let _ = writeln!(out, "log_episodes={}", self.log_episodes);
        let _ = writeln!(out, "log_uavs={TRAINED_UAVS}");
        let _ = writeln!(out, "evaluation_run_seed={EVALUATION_RUN_SEED}");
        let _ = writeln!(out, "episodes={}", self.episodes);
        let _ = writeln!(out, "scale_episodes={}", self.scale_episodes);
        let _ = writeln!(out, "random_protocol={RANDOM_PROTOCOL}");
        let _ = writeln!(out, "trajectory_scene={TRAJECTORY_SCENE}");
        let references: Vec<String> =
            BEAM_REFERENCES.iter().map(|(n, prefix, base)| format!("{n}={prefix}{base}")).collect();
        let _ = writeln!(out, "beam_references='{}'", references.join(" "));
        let lines: Vec<String> = self
            .protocols()
            .iter()
            .map(|(protocol, episodes)| {
                let (support, uavs, scene) = match protocol {
                    Protocol::Random => ("yes", TRAINED_UAVS, "-".to_string()),
                    Protocol::Scale(m) => ("no", *m, "-".to_string()),
                    Protocol::Road { scene, uavs } => ("no", *uavs, scene.clone()),
                };
                format!("{} {support} {episodes} {uavs} {scene}", protocol.folder())
            })
            .collect();
        let _ = writeln!(out, "protocol_lines='{}'", lines.join("\n"));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn protocol_folders_parse_back() {
        let plan = ExperimentPlan::preset("cpu").unwrap();
        for (protocol, _) in plan.protocols() {
            assert_eq!(Protocol::parse(&protocol.folder()), Some(protocol));
        }
        assert_eq!(Protocol::parse("scale_mx"), None);
        assert_eq!(parse_evaluation_stem("td3_bc_seed3"), ("td3_bc".into(), Some(3)));
        assert_eq!(parse_evaluation_stem("heuristic"), ("heuristic".into(), None));
        assert!(ExperimentPlan::preset("huge").is_err());
    }
}
