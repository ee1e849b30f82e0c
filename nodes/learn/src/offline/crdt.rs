//! CRDT, the paper's sequence-model ablation: the same local Decision-Transformer actor, centralized IQL
//! critics and backbone as STAR-CRDT, regularized by the centralized critic only,
//!   L_actor = L_base − λ_Q·R_Q,
//! with no candidate search, no trust gate and no teacher. Comparing it with STAR-CRDT isolates what
//! trust-gated local rectification adds; the shared code lives in [`super::star_crdt`].

use super::config::OfflineConfig;
use super::data::OfflineData;
use super::star_crdt::{StarCrdt, Variant};
use crate::LearnError;
use tch::Device;

pub fn new(cfg: &OfflineConfig, data: &OfflineData, device: Device) -> Result<StarCrdt, LearnError> {
    StarCrdt::new(cfg, data, device, Variant::Crdt)
}
