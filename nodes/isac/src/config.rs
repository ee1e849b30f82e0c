//! World configuration: every constant of docs/world-model.md "World model" with its default, loadable from YAML.

use serde::{Deserialize, Serialize};
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config {path}: {source}")]
    Read {
        path: String,
        // In the message, not the chain: `{:#}` would print it twice.
        source: std::io::Error,
    },
    #[error("bad world config: {0}")]
    Parse(#[from] serde_yaml::Error),
    #[error("bad world config: `{key}` {reason}")]
    Invalid { key: &'static str, reason: String },
    #[error(transparent)]
    Road(#[from] crate::roads::RoadError),
}

/// How ground users and targets move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Mobility {
    /// Bounded Brownian walk over the whole area, reflecting at the walls.
    #[default]
    Random,
    /// Along the roads of `road_scene` (docs/world-model.md "World model"): scalar speed on the same bounded walk,
    /// random turns.
    Road,
}

/// Reward weights (docs/world-model.md "World model": r = λ_r U_comm + λ_p P_pass + λ_m M_sen − ζ N_vio − c_col
/// N_col).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardWeights {
    /// λ_r, on the sum rate U_comm.
    pub rate: f64,
    /// λ_p, on the number of passing target links.
    pub pass: f64,
    /// λ_m, on the sum of normalized sensing margins.
    pub margin: f64,
    /// ζ, the cost of one failing target link.
    pub violation: f64,
    /// c_col, the cost of one UAV pair closer than d_min.
    pub collision: f64,
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights { rate: 1.0, pass: 0.5, margin: 0.5, violation: 1.0, collision: 10.0 }
    }
}

/// The world model's constants. Defaults are the paper's Table I, or ours where the paper is silent
/// (docs/world-model.md).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldConfig {
    /// Lx, metres.
    pub area_x: f64,
    /// Ly, metres.
    pub area_y: f64,
    /// T, control slots per episode.
    pub horizon: usize,
    /// Simulation seconds per slot (header stamps and /clock).
    pub slot_seconds: f64,
    /// M.
    pub num_uavs: usize,
    /// K; `null` means 2 per UAV. Must be a multiple of M: each UAV serves K / M users.
    pub num_users: Option<usize>,
    /// L; `null` means 1 per UAV. Must be a multiple of M: each UAV senses L / M targets.
    pub num_targets: Option<usize>,
    /// Lowest UAV altitude z_min, metres.
    pub altitude_min: f64,
    /// Highest UAV altitude z_max, metres.
    pub altitude_max: f64,
    /// V_max, UAV displacement per slot (3-D norm), metres.
    pub uav_max_displacement: f64,
    /// v_max, ground speed per slot, metres.
    pub ground_max_speed: f64,
    /// σ_v, standard deviation of the ground velocity's random increment per slot.
    pub ground_speed_sigma: f64,
    /// d_min, safety distance between UAVs, metres.
    pub safety_distance: f64,
    /// N_t, half-wavelength ULA elements along the world x axis.
    pub antennas: usize,
    /// P_max, transmit power per UAV (normalized W; 0.1 = 20 dBm).
    pub max_power: f64,
    /// σ², noise power.
    pub noise_power: f64,
    /// B, bandwidth.
    pub bandwidth: f64,
    /// Γ0, sensing threshold coefficient: Γ = Γ0 · d².
    pub sensing_threshold_coeff: f64,
    /// β0, reference power gain at 1 m, dB.
    pub reference_gain_db: f64,
    /// a of the Al-Hourani LoS probability.
    pub los_a: f64,
    /// b of the Al-Hourani LoS probability.
    pub los_b: f64,
    /// η_LoS, excess loss on line of sight, dB.
    pub eta_los_db: f64,
    /// η_NLoS, excess loss without line of sight, dB.
    pub eta_nlos_db: f64,
    /// Rician K-factor in dB for small-scale fading; `null` (the default) means none.
    pub rician_k_db: Option<f64>,
    /// How far a beam residual δ = ±1 moves the steering direction u.
    pub beam_residual_scale: f64,
    /// ε in the normalized margin tanh(Δ / max(Γ, ε)).
    pub margin_epsilon: f64,
    pub mobility: Mobility,
    /// The road scene file (`isac::roads::RoadScene` YAML) that `mobility: road` walks on; relative paths
    /// are taken from the working directory.
    pub road_scene: Option<std::path::PathBuf>,
    pub reward: RewardWeights,
    /// The most memory one world may need, MiB: a config whose sizes need more (`World::estimated_bytes`)
    /// is refused before anything is allocated, naming the size that drives it. Raise it like any key.
    pub memory_limit_mb: f64,
}

/// The default `memory_limit_mb`: far above any fleet of the paper (M = 6 needs under 1 MiB), far below
/// what would take a workstation down.
pub const DEFAULT_MEMORY_LIMIT_MB: f64 = 4096.0;

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig {
            area_x: 500.0,
            area_y: 500.0,
            horizon: 200,
            slot_seconds: 1.0,
            num_uavs: 3,
            num_users: None,
            num_targets: None,
            altitude_min: 100.0,
            altitude_max: 150.0,
            uav_max_displacement: 5.0,
            ground_max_speed: 0.5,
            ground_speed_sigma: 0.2,
            safety_distance: 30.0,
            antennas: 4,
            max_power: 0.1,
            noise_power: 1e-4,
            bandwidth: 1.0,
            sensing_threshold_coeff: 2e-6,
            reference_gain_db: 10.0,
            los_a: 9.61,
            los_b: 0.16,
            eta_los_db: 1.0,
            eta_nlos_db: 20.0,
            rician_k_db: None,
            beam_residual_scale: 0.5,
            margin_epsilon: 1e-12,
            mobility: Mobility::Random,
            road_scene: None,
            reward: RewardWeights::default(),
            memory_limit_mb: DEFAULT_MEMORY_LIMIT_MB,
        }
    }
}

impl WorldConfig {
    /// The default world with `num_uavs` UAVs (and 2 users, 1 target each).
    pub fn with_uavs(num_uavs: usize) -> Self {
        WorldConfig { num_uavs, ..Default::default() }
    }

    pub fn from_yaml_str(text: &str) -> Result<Self, ConfigError> {
        let cfg: WorldConfig =
            if text.trim().is_empty() { WorldConfig::default() } else { serde_yaml::from_str(text)? };
        cfg.validate()?;
        Ok(cfg)
    }

    /// The road graph `mobility: road` walks on, read from `road_scene` and checked against the area;
    /// `None` for random mobility.
    pub fn load_roads(&self) -> Result<Option<crate::roads::RoadGraph>, ConfigError> {
        let (Mobility::Road, Some(path)) = (self.mobility, &self.road_scene) else {
            return Ok(None);
        };
        let scene = crate::roads::RoadScene::from_yaml_file(path)?;
        if (scene.area_x - self.area_x).abs() > 1e-9 || (scene.area_y - self.area_y).abs() > 1e-9 {
            return Err(ConfigError::Invalid {
                key: "road_scene",
                reason: format!(
                    "{} covers {} m × {} m but the world's area is {} m × {} m",
                    path.display(),
                    scene.area_x,
                    scene.area_y,
                    self.area_x,
                    self.area_y
                ),
            });
        }
        Ok(Some(scene.graph))
    }

    pub fn from_yaml_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| ConfigError::Read { path: path.display().to_string(), source })?;
        Self::from_yaml_str(&text)
    }

    pub fn num_users(&self) -> usize {
        self.num_users.unwrap_or(2 * self.num_uavs)
    }

    pub fn num_targets(&self) -> usize {
        self.num_targets.unwrap_or(self.num_uavs)
    }

    /// Users one UAV serves at most (the association cap).
    pub fn users_per_uav(&self) -> usize {
        self.num_users() / self.num_uavs.max(1)
    }

    /// Targets one UAV senses at most.
    pub fn targets_per_uav(&self) -> usize {
        self.num_targets() / self.num_uavs.max(1)
    }

    pub fn observation_layout(&self) -> aeris_msgs::layout::ObservationLayout {
        aeris_msgs::layout::ObservationLayout { user_slots: self.users_per_uav(), target_slots: self.targets_per_uav() }
    }

    /// Checks every constant; the error names the offending key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.validate_reals()?;
        self.validate_counts()?;
        self.validate_memory()
    }

    /// Every length, power and weight finite and in its range.
    fn validate_reals(&self) -> Result<(), ConfigError> {
        let positive = [
            ("area_x", self.area_x),
            ("area_y", self.area_y),
            ("slot_seconds", self.slot_seconds),
            ("uav_max_displacement", self.uav_max_displacement),
            ("safety_distance", self.safety_distance),
            ("max_power", self.max_power),
            ("noise_power", self.noise_power),
            ("bandwidth", self.bandwidth),
            ("margin_epsilon", self.margin_epsilon),
            ("memory_limit_mb", self.memory_limit_mb),
        ];
        if let Some((key, value)) = positive.into_iter().find(|(_, v)| !(v.is_finite() && *v > 0.0)) {
            return invalid(key, format!("must be a positive finite number, got {value}"));
        }
        let non_negative = [
            ("ground_max_speed", self.ground_max_speed),
            ("ground_speed_sigma", self.ground_speed_sigma),
            ("sensing_threshold_coeff", self.sensing_threshold_coeff),
            ("beam_residual_scale", self.beam_residual_scale),
            ("los_a", self.los_a),
            ("los_b", self.los_b),
            ("eta_los_db", self.eta_los_db),
            ("eta_nlos_db", self.eta_nlos_db),
            ("reward.rate", self.reward.rate),
            ("reward.pass", self.reward.pass),
            ("reward.margin", self.reward.margin),
            ("reward.violation", self.reward.violation),
            ("reward.collision", self.reward.collision),
        ];
        if let Some((key, value)) = non_negative.into_iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
            return invalid(key, format!("must be a non-negative finite number, got {value}"));
        }
        if !self.reference_gain_db.is_finite() {
            return invalid("reference_gain_db", "must be finite");
        }
        if self.rician_k_db.is_some_and(|k| !k.is_finite()) {
            return invalid("rician_k_db", "must be finite or null");
        }
        if !(self.altitude_min.is_finite() && self.altitude_min > 0.0) {
            return invalid("altitude_min", format!("must be a positive height in metres, got {}", self.altitude_min));
        }
        if !(self.altitude_max.is_finite() && self.altitude_max > self.altitude_min) {
            let (min, max) = (self.altitude_min, self.altitude_max);
            return invalid("altitude_max", format!("must be above altitude_min ({min}), got {max}"));
        }
        Ok(())
    }

    /// The counts at least 1, users and targets shared evenly between the UAVs, a road scene for road
    /// mobility.
    fn validate_counts(&self) -> Result<(), ConfigError> {
        let counts = [
            ("horizon", self.horizon, "must be at least 1 slot"),
            ("num_uavs", self.num_uavs, "must be at least 1"),
            ("antennas", self.antennas, "must be at least 1"),
        ];
        if let Some((key, _, reason)) = counts.into_iter().find(|(_, n, _)| *n == 0) {
            return invalid(key, reason);
        }
        let (users, targets, m) = (self.num_users(), self.num_targets(), self.num_uavs);
        if !users.is_multiple_of(m) {
            return invalid(
                "num_users",
                format!("({users}) must be a multiple of num_uavs ({m}): each UAV serves num_users / num_uavs users"),
            );
        }
        if self.mobility == Mobility::Road && self.road_scene.is_none() {
            return invalid("road_scene", "must name a road scene file when mobility is road");
        }
        if !targets.is_multiple_of(m) || targets == 0 {
            return invalid(
                "num_targets",
                format!(
                    "({targets}) must be a positive multiple of num_uavs ({m}): each UAV senses num_targets / \
                     num_uavs targets"
                ),
            );
        }
        Ok(())
    }

    /// One world's estimated memory within `memory_limit_mb`.
    fn validate_memory(&self) -> Result<(), ConfigError> {
        let (bytes, key) = self.estimated_bytes();
        let limit = self.memory_limit_bytes();
        if bytes as f64 <= limit {
            return Ok(());
        }
        invalid(
            key,
            format!(
                "sizes one world at about {:.1} GiB (M = {} UAVs, K = {} users, L = {} targets, {} antennas), \
                 above memory_limit_mb = {} ({:.1} GiB); raise memory_limit_mb if that is meant",
                bytes as f64 / (1024.0 * MIB),
                self.num_uavs,
                self.num_users(),
                self.num_targets(),
                self.antennas,
                self.memory_limit_mb,
                limit / (1024.0 * MIB)
            ),
        )
    }
}

const MIB: f64 = 1024.0 * 1024.0;

impl WorldConfig {
    /// `memory_limit_mb` in bytes: what a world, a batch of worlds or a replay buffer may need at most.
    pub fn memory_limit_bytes(&self) -> f64 {
        self.memory_limit_mb * MIB
    }
}

fn invalid(key: &'static str, reason: impl Into<String>) -> Result<(), ConfigError> {
    Err(ConfigError::Invalid { key, reason: reason.into() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error_of(yaml: &str) -> String {
        WorldConfig::from_yaml_str(yaml).unwrap_err().to_string()
    }

    #[test]
    fn empty_config_is_the_default() {
        assert_eq!(WorldConfig::from_yaml_str("").unwrap(), WorldConfig::default());
        let cfg = WorldConfig::from_yaml_str("num_uavs: 6\nreward:\n  collision: 5\n").unwrap();
        assert_eq!(cfg.num_users(), 12);
        assert_eq!(cfg.reward.collision, 5.0);
        assert_eq!(cfg.reward.rate, 1.0);
    }

    #[test]
    fn shipped_config_file_is_the_default() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../launch_scripts/config/world.yaml");
        assert_eq!(WorldConfig::from_yaml_file(Path::new(path)).unwrap(), WorldConfig::default());
    }

    #[test]
    fn bad_configs_name_the_key() {
        assert!(error_of("num_uavz: 3").contains("num_uavz"), "{}", error_of("num_uavz: 3"));
        assert!(error_of("reward:\n  colision: 1").contains("colision"));
        assert!(error_of("num_uavs: 0").contains("`num_uavs`"));
        assert!(error_of("num_uavs: -3").contains("num_uavs"), "{}", error_of("num_uavs: -3"));
        assert!(error_of("area_x: -5").contains("`area_x`"));
        assert!(error_of("num_users: 7").contains("`num_users` (7) must be a multiple of num_uavs (3)"));
        assert!(error_of("num_targets: 4").contains("`num_targets`"));
        assert!(error_of("altitude_max: 90").contains("`altitude_max`"));
        assert!(error_of("horizon: 0").contains("`horizon`"));
        assert!(error_of("noise_power: .nan").contains("`noise_power`"));
        assert!(error_of("mobility: teleport").contains("teleport"));
        assert!(error_of("mobility: road").contains("`road_scene` must name a road scene file"));
    }
}
