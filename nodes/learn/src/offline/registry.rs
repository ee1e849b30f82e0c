//! Every offline method of the comparison, one entry each, in the report's order: its name, the name
//! tables give it, the section of [`OfflineConfig`] with its own hyperparameters, and its builder. Adding
//! a method is its own file (an [`OfflineAlgorithm`]) plus one entry here.

use super::algorithm::OfflineAlgorithm;
use super::config::OfflineConfig;
use super::data::OfflineData;
use super::{bc, crdt, crr, dt, omar, omiga, star_crdt, td3_bc};
use crate::LearnError;
use tch::Device;

/// Builds a method from the config it runs with ([`Algorithm::config`]).
pub type Builder = fn(&OfflineConfig, &OfflineData, Device) -> Result<Box<dyn OfflineAlgorithm>, LearnError>;

/// One offline method.
#[derive(Debug)]
pub struct Algorithm {
    /// Its `trainer train --algo` name: the stem of its run folders and evaluation files.
    pub name: &'static str,
    /// The name the report's tables give it.
    pub display_name: &'static str,
    /// The key of [`OfflineConfig`] holding its own hyperparameters, beside the shared ones.
    pub config_section: Option<&'static str>,
    pub build: Builder,
    /// The config it runs with, from the one a run was given: that one, except for an ablation that
    /// fixes part of it. Training saves this one, so a run's `config.json` says what it ran.
    pub config: fn(&OfflineConfig) -> OfflineConfig,
    /// Whether, with that config, it trains on the log's beam labels (`aeris_learn::labels`), which the
    /// caller must then attach to the data.
    pub needs_labels: fn(&OfflineConfig) -> bool,
    /// Whether its run folder holds an IQL critic of its own besides the validation critic every run fits.
    pub owns_iql_critic: bool,
}

const fn method(
    name: &'static str,
    display_name: &'static str,
    config_section: Option<&'static str>,
    build: Builder,
) -> Algorithm {
    Algorithm {
        name,
        display_name,
        config_section,
        build,
        config: OfflineConfig::clone,
        needs_labels: |_| false,
        owns_iql_critic: false,
    }
}

/// `star_crdt_iql` is the ablation: STAR-CRDT ranking with the paper's centralized IQL critic whatever the
/// preset chose. `bc_labels` is BC on the log's beam labels, STAR-CRDT's companion: what the labels give
/// without the rest.
pub const REGISTRY: [Algorithm; 10] = [
    Algorithm {
        needs_labels: star_crdt::reads_labels,
        owns_iql_critic: true,
        ..method("star_crdt", "STAR-CRDT", Some("star_crdt"), |c, d, dev| {
            Ok(Box::new(star_crdt::StarCrdt::new(c, d, dev, star_crdt::Variant::StarCrdt)?))
        })
    },
    Algorithm {
        config: star_crdt::iql_ablation_config,
        needs_labels: star_crdt::reads_labels,
        owns_iql_critic: true,
        ..method("star_crdt_iql", "STAR-CRDT (IQL critic)", Some("star_crdt"), |c, d, dev| {
            Ok(Box::new(star_crdt::StarCrdt::new(c, d, dev, star_crdt::Variant::StarCrdtIql)?))
        })
    },
    Algorithm {
        owns_iql_critic: true,
        ..method("crdt", "CRDT", Some("star_crdt"), |c, d, dev| Ok(Box::new(crdt::new(c, d, dev)?)))
    },
    method("dt", "DT", Some("dt"), |c, d, dev| Ok(Box::new(dt::Dt::new(c, d, dev)?))),
    method("bc", "BC", None, |c, d, dev| Ok(Box::new(bc::Bc::new(c, d, dev)?))),
    Algorithm {
        needs_labels: |_| true,
        ..method("bc_labels", "BC on beam labels", None, |c, d, dev| Ok(Box::new(bc::Bc::on_labels(c, d, dev)?)))
    },
    method("td3_bc", "TD3+BC", Some("td3_bc"), |c, d, dev| Ok(Box::new(td3_bc::Td3Bc::new(c, d, dev)?))),
    method("crr", "CRR", Some("crr"), |c, d, dev| Ok(Box::new(crr::Crr::new(c, d, dev)?))),
    method("omiga", "OMIGA", Some("omiga"), |c, d, dev| Ok(Box::new(omiga::Omiga::new(c, d, dev)?))),
    method("omar", "OMAR", Some("omar"), |c, d, dev| Ok(Box::new(omar::Omar::new(c, d, dev)?))),
];

/// Every method's name, in the report's order.
pub const ALGORITHMS: [&str; REGISTRY.len()] = {
    let mut names = [""; REGISTRY.len()];
    let mut i = 0;
    while i < REGISTRY.len() {
        names[i] = REGISTRY[i].name;
        i += 1;
    }
    names
};

/// The entry of method `name`.
pub fn algorithm(name: &str) -> Result<&'static Algorithm, LearnError> {
    REGISTRY.iter().find(|a| a.name == name).ok_or_else(|| {
        LearnError::InvalidConfig(format!("unknown algorithm `{name}` (one of {})", ALGORITHMS.join(", ")))
    })
}

/// Builds method `name` with the config it runs with.
pub fn build(
    name: &str,
    cfg: &OfflineConfig,
    data: &OfflineData,
    device: Device,
) -> Result<Box<dyn OfflineAlgorithm>, LearnError> {
    let algorithm = algorithm(name)?;
    (algorithm.build)(&(algorithm.config)(cfg), data, device)
}

/// The config method `name` runs with (see [`Algorithm::config`]); an unknown name runs with `cfg`.
pub fn algorithm_config(name: &str, cfg: &OfflineConfig) -> OfflineConfig {
    algorithm(name).map_or_else(|_| cfg.clone(), |a| (a.config)(cfg))
}

/// Whether method `name` with `cfg` trains on the log's beam labels.
pub fn needs_labels(name: &str, cfg: &OfflineConfig) -> bool {
    algorithm(name).is_ok_and(|a| (a.needs_labels)(&(a.config)(cfg)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    #[test]
    fn names_are_unique_and_every_config_section_is_a_section_of_the_config() {
        let names: BTreeSet<_> = REGISTRY.iter().map(|a| a.name).collect();
        let displays: BTreeSet<_> = REGISTRY.iter().map(|a| a.display_name).collect();
        assert_eq!((names.len(), displays.len()), (REGISTRY.len(), REGISTRY.len()));
        let config = serde_json::to_value(OfflineConfig::default()).unwrap();
        for section in REGISTRY.iter().filter_map(|a| a.config_section) {
            assert!(config[section].is_object(), "`{section}` is not a section of OfflineConfig");
        }
        assert!(algorithm("no_such_method").unwrap_err().to_string().contains("star_crdt, star_crdt_iql"));
    }

    #[test]
    fn only_the_ablation_changes_the_config_and_only_label_teachers_need_labels() {
        // The cpu preset's STAR-CRDT teaches with the beam labels, which the ablation sets back to the search.
        let cpu = OfflineConfig::preset("cpu").unwrap();
        for a in &REGISTRY {
            assert_eq!((a.config)(&cpu) == cpu, a.name != "star_crdt_iql", "{}", a.name);
        }
        let needing: Vec<_> = ALGORITHMS.into_iter().filter(|a| needs_labels(a, &cpu)).collect();
        assert_eq!(needing, ["star_crdt", "bc_labels"]);
    }
}
