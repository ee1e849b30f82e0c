//! Layout of `UavObservation.features`, version 1.
//!
//! The vector has a fixed length for a given number of user and target slots per UAV, whatever the fleet
//! size, so a shared actor trained at M = 3 deploys unchanged at M = 6. In order:
//!
//! | block | count | values |
//! |---|---|---|
//! | own position | 3 | x / Lx, y / Ly, (z − z_min) / (z_max − z_min) |
//! | each user slot (nearest first) | 6 | (p − q) / Lx as x, y, z; channel gain (dB + 60) / 20; last rate; present |
//! | each target slot | 5 | (p − q) / Lx as x, y, z; last normalized margin; present |
//! | 2 nearest other UAVs | 4 | (q_n − q) / 100 as x, y, z; min(distance / d_min, 10) |
//! | previous own action | 6 | as applied by the world |
//! | previous local reward | 1 | this UAV's share of the last team reward |
//!
//! An empty slot (fewer users than the cap, or fewer than two other UAVs) is all zeros, except that an
//! absent neighbour reads as far away (distance feature 10).

pub const LAYOUT_VERSION: u32 = 1;
pub const ACTION_SIZE: usize = 6;
pub const OWN_FEATURES: usize = 3;
pub const USER_FEATURES: usize = 6;
pub const TARGET_FEATURES: usize = 5;
pub const NEIGHBOURS: usize = 2;
pub const NEIGHBOUR_FEATURES: usize = 4;
/// Distance feature of an absent neighbour, and the cap of every present one.
pub const FAR_NEIGHBOUR: f32 = 10.0;

/// Where each block of the observation vector starts, for a given number of user and target slots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ObservationLayout {
    pub user_slots: usize,
    pub target_slots: usize,
}

impl Default for ObservationLayout {
    /// The paper's setting: 2 users and 1 target per UAV (35 features).
    fn default() -> Self {
        ObservationLayout { user_slots: 2, target_slots: 1 }
    }
}

impl ObservationLayout {
    pub const fn len(&self) -> usize {
        self.previous_reward() + 1
    }

    pub const fn is_empty(&self) -> bool {
        false
    }

    pub const fn own_position(&self) -> usize {
        0
    }

    pub const fn user(&self, slot: usize) -> usize {
        OWN_FEATURES + slot * USER_FEATURES
    }

    pub const fn target(&self, slot: usize) -> usize {
        self.user(self.user_slots) + slot * TARGET_FEATURES
    }

    pub const fn neighbour(&self, slot: usize) -> usize {
        self.target(self.target_slots) + slot * NEIGHBOUR_FEATURES
    }

    pub const fn previous_action(&self) -> usize {
        self.neighbour(NEIGHBOURS)
    }

    pub const fn previous_reward(&self) -> usize {
        self.previous_action() + ACTION_SIZE
    }

    /// A name for every feature, in order (for docs, `inspect` output and plots).
    pub fn feature_names(&self) -> Vec<String> {
        let mut names: Vec<String> = ["own_x", "own_y", "own_z"].map(String::from).into();
        for u in 0..self.user_slots {
            for f in ["dx", "dy", "dz", "gain_db", "last_rate", "present"] {
                names.push(format!("user{u}_{f}"));
            }
        }
        for t in 0..self.target_slots {
            for f in ["dx", "dy", "dz", "last_margin", "present"] {
                names.push(format!("target{t}_{f}"));
            }
        }
        for n in 0..NEIGHBOURS {
            for f in ["dx", "dy", "dz", "distance"] {
                names.push(format!("neighbour{n}_{f}"));
            }
        }
        for a in ["dx", "dy", "dz", "delta1", "delta2", "rho"] {
            names.push(format!("prev_action_{a}"));
        }
        names.push("prev_local_reward".into());
        names
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_layout_has_35_features_with_a_name_each() {
        let layout = ObservationLayout::default();
        assert_eq!(layout.len(), 35);
        assert_eq!(layout.feature_names().len(), 35);
        assert_eq!(layout.target(0), 15);
        assert_eq!(layout.neighbour(0), 20);
        assert_eq!(layout.previous_action(), 28);
        assert_eq!(layout.feature_names()[layout.previous_reward()], "prev_local_reward");
    }
}
