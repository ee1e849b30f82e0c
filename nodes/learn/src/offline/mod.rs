//! Offline policy improvement from a frozen log (docs/learning.md "Learning"): STAR-CRDT and the seven
//! baselines, one file each behind [`OfflineAlgorithm`] ([`algorithm`]), one entry each in the
//! [`registry`], every hyperparameter in [`OfflineConfig`] with the paper's names, and one driver
//! ([`training`]) that runs any of them the same way.

pub mod actor_probe;
pub mod actors;
pub mod algorithm;
pub mod bc;
pub mod config;
pub mod crdt;
pub mod critic;
pub mod crr;
pub mod data;
pub mod dt;
pub mod omar;
pub mod omiga;
pub mod probe;
pub mod ranker;
pub mod registry;
pub mod star_crdt;
pub mod td3_bc;
pub mod training;

pub use algorithm::{Losses, OfflineAlgorithm};
pub use config::OfflineConfig;
pub use data::OfflineData;
pub use registry::{algorithm_config, build, needs_labels, Algorithm, ALGORITHMS, REGISTRY};
pub use training::{read_run, run_critics, train, CurvePoint, OfflineOutcome, Progress, Validator, VALIDATION_CRITIC};
