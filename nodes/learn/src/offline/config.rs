//! Every offline hyperparameter in one struct, with the paper's (Table I, SPEC §4) names and values, and
//! the three presets. A YAML or JSON file overrides any subset (`trainer train --algo-config FILE`).

use crate::LearnError;
use serde::{Deserialize, Serialize};

/// Size of the shared Transformer actor (DT, CRDT and STAR-CRDT use the same one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TransformerSize {
    /// K, slots of local history.
    pub context: usize,
    pub d_model: usize,
    pub layers: usize,
    pub heads: usize,
    pub dropout: f64,
    /// Whether each slot of the window carries its action as a token (the paper's (R̂, o, a) triples).
    /// Without, the actor reads returns-to-go and observations only, so it cannot learn to lean on logged
    /// past actions that it will not have when it flies (see `trainer actor-probe`).
    pub past_actions: bool,
}

impl Default for TransformerSize {
    fn default() -> Self {
        // Table I: context 50, hidden 256, 6 layers, 8 heads.
        TransformerSize { context: 50, d_model: 256, layers: 6, heads: 8, dropout: 0.1, past_actions: true }
    }
}

/// Optimization of the Transformer actors, as the Decision Transformer reference does it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DtConfig {
    pub learning_rate: f64,
    pub weight_decay: f64,
    pub warmup_steps: usize,
    pub grad_clip: f64,
}

impl Default for DtConfig {
    fn default() -> Self {
        DtConfig { learning_rate: 1e-4, weight_decay: 1e-4, warmup_steps: 10_000, grad_clip: 0.25 }
    }
}

/// Implicit Q-learning constants (STAR-CRDT's critic and backbone, the validation critic).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IqlConfig {
    /// κ of the expectile value loss (Table I: 0.8).
    pub expectile: f64,
    /// β_IQL of the advantage weight w = min(exp(β·\[A\]₊), w_max).
    pub beta: f64,
    /// w_max^IQL.
    pub w_max: f64,
}

impl Default for IqlConfig {
    fn default() -> Self {
        IqlConfig { expectile: 0.8, beta: 3.0, w_max: 100.0 }
    }
}

/// STAR-CRDT (paper §IV-B). The paper leaves β_τ, m_τ, σ_τ, the anchor, Q_floor, the backbone mix and the λ
/// schedules open; the values chosen here and why are in the field docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StarCrdtConfig {
    /// λ_Q, weight of the centralized Q-regularizer R_Q (Table I: 0.18).
    pub lambda_q: f64,
    /// λ_Q and λ_T ramp linearly from 0 over this fraction of the budget: the critic ranks nothing useful
    /// before it has been fitted for a while.
    pub lambda_warmup: f64,
    /// λ_T, weight of the teacher distillation loss L_T (1: the teacher is a supervised target like BC's).
    pub lambda_t: f64,
    /// N_r, perturbations per anchor (Table I: 4).
    pub n_r: usize,
    /// σ_π, perturbation std around the actor's action (Table I: 0.18).
    pub sigma_pi: f64,
    /// σ_β, perturbation std around the logged action (Table I: 0.06).
    pub sigma_beta: f64,
    /// τ_max rises linearly from `tau_max_start` to `tau_max_end` over training (Table I: trust 0.35→0.45).
    pub tau_max_start: f64,
    pub tau_max_end: f64,
    /// β_τ, how fast trust saturates with the gain; ΔQ is first divided by the batch's mean |Q_floor| so the
    /// constants do not depend on the reward scale. 200: trust reaches 63% of τ_max at 0.5% relative gain.
    pub beta_tau: f64,
    /// m_τ, the margin (relative gain) below which a correction earns no trust: 0.2% of |Q|, about the
    /// critic's noise between neighbouring actions.
    pub m_tau: f64,
    /// σ_τ, distance scale of the trust (‖a* − a_anc‖² in action units): 0.5, so a typical σ_π move over
    /// 6 dimensions (‖·‖² ≈ 0.19) keeps about 70% of the trust and a move across half the box keeps ~0.
    pub sigma_tau: f64,
    /// η in L_base = (1 − η)·BC + η·AWBC (paper: "mixes plain and advantage-weighted behavior cloning").
    pub awbc_mix: f64,
    /// κ of the uncertainty gate (ours, not in the paper): a correction earns trust only where its ΔQ
    /// exceeds κ times the twin critics' disagreement |Q̄₁ − Q̄₂| at a*; 0 turns the gate off. Chosen on
    /// the critic probe of the cpu log (log data only) by the rule fixed beforehand — the κ of
    /// {0, 0.5, 1, 2, 4} with the most realized gain per case for the IQL critic at the cpu budget — which
    /// picked 0: the gate lifts the pick precision from 0.50 to 0.57 but shuts 86% of the corrections, and
    /// the realized gain per case falls from 0.023 to 0.020 (docs/learning.md "Critic probe").
    pub uncertainty_kappa: f64,
}

impl Default for StarCrdtConfig {
    fn default() -> Self {
        StarCrdtConfig {
            lambda_q: 0.18,
            lambda_warmup: 0.2,
            lambda_t: 1.0,
            n_r: 4,
            sigma_pi: 0.18,
            sigma_beta: 0.06,
            tau_max_start: 0.35,
            tau_max_end: 0.45,
            beta_tau: 200.0,
            m_tau: 0.002,
            sigma_tau: 0.5,
            awbc_mix: 0.5,
            uncertainty_kappa: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3BcConfig {
    /// α in λ = α / mean|Q| (reference: 2.5).
    pub alpha: f64,
    pub policy_delay: usize,
    pub target_noise: f64,
    pub noise_clip: f64,
}

impl Default for Td3BcConfig {
    fn default() -> Self {
        Td3BcConfig { alpha: 2.5, policy_delay: 2, target_noise: 0.2, noise_clip: 0.5 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CrrAdvantage {
    /// f = min(exp(A/β), f_max)
    Exp,
    /// f = 1\[A > 0\]
    Binary,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrrConfig {
    pub beta: f64,
    /// Policy samples a_j for the mean-Q baseline.
    pub samples: usize,
    pub advantage: CrrAdvantage,
    pub f_max: f64,
}

impl Default for CrrConfig {
    fn default() -> Self {
        CrrConfig { beta: 1.0, samples: 4, advantage: CrrAdvantage::Exp, f_max: 20.0 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OmigaConfig {
    /// α of the global-to-local value regularization (reference: 10).
    pub alpha: f64,
}

impl Default for OmigaConfig {
    fn default() -> Self {
        OmigaConfig { alpha: 10.0 }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OmarConfig {
    /// Weight of the CQL term.
    pub cql_alpha: f64,
    /// Uniform actions in the CQL logsumexp.
    pub cql_samples: usize,
    /// Sampling search: iterations × samples from N(mean, std), refit to the best `elites`.
    pub iterations: usize,
    pub samples: usize,
    pub elites: usize,
    pub init_mean: f64,
    pub init_std: f64,
    /// c in c·MSE(π, a*) − (1 − c)·Q(π).
    pub coef: f64,
    pub grad_clip: f64,
}

impl Default for OmarConfig {
    fn default() -> Self {
        OmarConfig {
            cql_alpha: 1.0,
            cql_samples: 10,
            iterations: 3,
            samples: 10,
            elites: 3,
            init_mean: 0.0,
            init_std: 2.0,
            coef: 0.7,
            grad_clip: 0.5,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OfflineConfig {
    /// The gradient-step budget, the same for every method.
    pub gradient_steps: usize,
    /// Transitions per batch (MLP actors and every critic).
    pub batch_size: usize,
    /// Windows per Transformer batch; each sampled slot gives one window per UAV, so slots = this / M.
    pub window_batch: usize,
    /// Validate (and write a curve row) every this many steps.
    pub validate_every: usize,
    /// Save the resumable state every this many steps.
    pub checkpoint_every: usize,
    /// Episodes held out of training for the validation criterion.
    pub validation_fraction: f64,
    /// Validation slots scored per validation.
    pub validation_slots: usize,
    /// Gradient steps of the validation critic, fitted once before training.
    pub validation_critic_steps: usize,
    /// γ
    pub gamma: f64,
    /// Polyak rate of every target network.
    pub polyak_tau: f64,
    pub critic_hidden: Vec<usize>,
    pub critic_learning_rate: f64,
    /// Hidden layers of the MLP actors (BC, TD3+BC, CRR, OMIGA, OMAR).
    pub actor_hidden: Vec<usize>,
    pub actor_learning_rate: f64,
    pub transformer: TransformerSize,
    pub dt: DtConfig,
    pub iql: IqlConfig,
    pub star_crdt: StarCrdtConfig,
    pub td3_bc: Td3BcConfig,
    pub crr: CrrConfig,
    pub omiga: OmigaConfig,
    pub omar: OmarConfig,
    pub seed: u64,
}

impl Default for OfflineConfig {
    fn default() -> Self {
        OfflineConfig {
            gradient_steps: 100_000,
            batch_size: 256,
            window_batch: 64,
            validate_every: 2_000,
            checkpoint_every: 10_000,
            validation_fraction: 0.1,
            validation_slots: 512,
            validation_critic_steps: 20_000,
            gamma: 0.99,
            polyak_tau: 0.005,
            critic_hidden: vec![512, 512],
            critic_learning_rate: 3e-4,
            actor_hidden: vec![256, 256],
            actor_learning_rate: 3e-4,
            transformer: TransformerSize::default(),
            dt: DtConfig::default(),
            iql: IqlConfig::default(),
            star_crdt: StarCrdtConfig::default(),
            td3_bc: Td3BcConfig::default(),
            crr: CrrConfig::default(),
            omiga: OmigaConfig::default(),
            omar: OmarConfig::default(),
            seed: 1,
        }
    }
}

impl OfflineConfig {
    /// `paper`: Table I sizes (for a GPU). `cpu`: the eight-method comparison for one seed in about 20
    /// minutes on 2 cores — Transformer 128 wide, 3 layers, 4 heads, context 1 without action tokens (the
    /// validation pilots: every longer local history flew worse, see README "Experiment protocol and results");
    /// critics 256-256; 48 windows per batch; 2,500 steps. `smoke`: seconds, for tests.
    pub fn preset(name: &str) -> Result<Self, LearnError> {
        let paper = OfflineConfig::default();
        Ok(match name {
            "paper" => paper,
            "cpu" => OfflineConfig {
                gradient_steps: 2_500,
                window_batch: 48,
                validate_every: 250,
                checkpoint_every: 500,
                validation_slots: 256,
                validation_critic_steps: 2_000,
                critic_hidden: vec![256, 256],
                // Context 1 and no action tokens: chosen on TD3's validation episodes (README).
                transformer: TransformerSize {
                    context: 1,
                    d_model: 128,
                    layers: 3,
                    heads: 4,
                    past_actions: false,
                    ..TransformerSize::default()
                },
                dt: DtConfig { warmup_steps: 250, ..DtConfig::default() },
                ..paper
            },
            "smoke" => OfflineConfig {
                gradient_steps: 60,
                batch_size: 64,
                window_batch: 12,
                validate_every: 20,
                checkpoint_every: 30,
                validation_slots: 64,
                validation_critic_steps: 40,
                critic_hidden: vec![64, 64],
                actor_hidden: vec![64, 64],
                transformer: TransformerSize {
                    context: 8,
                    d_model: 32,
                    layers: 1,
                    heads: 2,
                    ..TransformerSize::default()
                },
                dt: DtConfig { learning_rate: 1e-3, warmup_steps: 5, ..DtConfig::default() },
                ..paper
            },
            other => return Err(LearnError::Other(format!("unknown preset `{other}` (smoke, cpu, paper)"))),
        })
    }

    /// The preset with a YAML/JSON file's keys laid over it (unknown keys are errors naming them).
    pub fn preset_with_overlay(name: &str, overlay: Option<&str>) -> Result<Self, LearnError> {
        let base = Self::preset(name)?;
        let Some(text) = overlay else { return Ok(base) };
        let cfg: OfflineConfig = crate::overlay(&base, text, "algorithm config")?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Rejects settings a run divides or samples by, naming the key.
    pub fn validate(&self) -> Result<(), LearnError> {
        let positive = [
            ("gradient_steps", self.gradient_steps),
            ("batch_size", self.batch_size),
            ("window_batch", self.window_batch),
            ("validate_every", self.validate_every),
            ("checkpoint_every", self.checkpoint_every),
            ("validation_slots", self.validation_slots),
            ("transformer.context", self.transformer.context),
            ("transformer.d_model", self.transformer.d_model),
            ("transformer.heads", self.transformer.heads),
            ("td3_bc.policy_delay", self.td3_bc.policy_delay),
            ("crr.samples", self.crr.samples),
            ("omar.cql_samples", self.omar.cql_samples),
            ("omar.samples", self.omar.samples),
            ("omar.elites", self.omar.elites),
        ];
        for (key, v) in positive {
            if v == 0 {
                return Err(LearnError::Other(format!("offline config: `{key}` must be at least 1")));
            }
        }
        if !self.transformer.d_model.is_multiple_of(self.transformer.heads) {
            return Err(LearnError::Other(format!(
                "offline config: transformer.d_model ({}) must be a multiple of transformer.heads ({})",
                self.transformer.d_model, self.transformer.heads
            )));
        }
        if self.omar.elites > self.omar.samples {
            return Err(LearnError::Other("offline config: omar.elites must not exceed omar.samples".into()));
        }
        let unit = [
            ("gamma", self.gamma),
            ("polyak_tau", self.polyak_tau),
            ("iql.expectile", self.iql.expectile),
            ("star_crdt.awbc_mix", self.star_crdt.awbc_mix),
            ("omar.coef", self.omar.coef),
        ];
        for (key, v) in unit {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(LearnError::Other(format!("offline config: `{key}` must be in [0, 1], got {v}")));
            }
        }
        let s = &self.star_crdt;
        if !(0.0 <= s.tau_max_start && s.tau_max_start <= 1.0 && 0.0 <= s.tau_max_end && s.tau_max_end <= 1.0) {
            return Err(LearnError::Other(
                "offline config: star_crdt.tau_max_start/end must be in [0, 1] (the teacher lies on the segment)"
                    .into(),
            ));
        }
        let positive_reals = [
            ("critic_learning_rate", self.critic_learning_rate),
            ("actor_learning_rate", self.actor_learning_rate),
            ("dt.learning_rate", self.dt.learning_rate),
            ("dt.grad_clip", self.dt.grad_clip),
            ("iql.beta", self.iql.beta),
            ("iql.w_max", self.iql.w_max),
            ("star_crdt.sigma_tau", s.sigma_tau),
            ("star_crdt.beta_tau", s.beta_tau),
            ("crr.beta", self.crr.beta),
            ("omiga.alpha", self.omiga.alpha),
            ("omar.init_std", self.omar.init_std),
        ];
        for (key, v) in positive_reals {
            if !(v.is_finite() && v > 0.0) {
                return Err(LearnError::Other(format!("offline config: `{key}` must be positive and finite, got {v}")));
            }
        }
        if !(s.uncertainty_kappa.is_finite() && s.uncertainty_kappa >= 0.0) {
            return Err(LearnError::Other(format!(
                "offline config: `star_crdt.uncertainty_kappa` must be finite and ≥ 0 (0: no gate), got {}",
                s.uncertainty_kappa
            )));
        }
        if !(0.0..1.0).contains(&self.validation_fraction) {
            return Err(LearnError::Other(format!(
                "offline config: `validation_fraction` must be in [0, 1), got {}",
                self.validation_fraction
            )));
        }
        Ok(())
    }

    /// Slots per Transformer batch for a fleet of `m`.
    pub fn window_slots(&self, m: usize) -> usize {
        (self.window_batch / m.max(1)).max(1)
    }
}
