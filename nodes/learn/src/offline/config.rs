//! Every offline hyperparameter in one struct, with the paper's (Table I, docs/learning.md "Learning") names and
//! values, and the three presets. A YAML or JSON file overrides any subset (`trainer train --algo-config FILE`).

use crate::nets::TimestepInput;
use crate::LearnError;
use serde::{Deserialize, Serialize};

/// Which positions of a training window are action targets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WindowTargets {
    /// Every slot of the window (the Decision Transformer reference): K targets per window.
    #[default]
    All,
    /// The window's last slot only, the one a deployed actor acts on: 1 target per window.
    Last,
}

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
    /// How the slot index enters the tokens: `learned` (DT's embedding) or `none`.
    pub timestep: TimestepInput,
    /// Whether past slots' observations keep their previous-action and previous-reward features (the
    /// deployed actor applies the same rule, it is part of the architecture).
    pub past_feedback: bool,
    /// Which window positions are action targets (`all`: DT; `last`: the slot the actor acts on).
    pub targets: WindowTargets,
    /// Training only: the probability that each past slot of a window is hidden from attention, as if
    /// padding (history dropout, a remedy for copying the history instead of reading the present).
    pub history_dropout: f64,
    /// Training only: std of Gaussian noise added to past slots' standardized observations.
    pub history_noise: f64,
}

impl Default for TransformerSize {
    fn default() -> Self {
        // Table I: context 50, hidden 256, 6 layers, 8 heads.
        TransformerSize {
            context: 50,
            d_model: 256,
            layers: 6,
            heads: 8,
            dropout: 0.1,
            past_actions: true,
            timestep: TimestepInput::Learned,
            past_feedback: true,
            targets: WindowTargets::All,
            history_dropout: 0.0,
            history_noise: 0.0,
        }
    }
}

impl TransformerSize {
    /// Action targets one window of this actor carries.
    pub fn targets_per_window(&self) -> usize {
        match self.targets {
            WindowTargets::All => self.context,
            WindowTargets::Last => 1,
        }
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

/// Which ranker STAR-CRDT's candidate search uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RankerKind {
    /// The centralized IQL critic (the paper's).
    #[default]
    Iql,
    /// r̂(s, a) + γ·V(s′), one learned reward model with twin heads.
    RewardModel,
    /// r̂(s, a) + γ·V(s′), an ensemble of reward models scored as a lower confidence bound.
    RewardEnsemble,
    /// The world model's exact slot reward at the logged end-of-slot positions + γ·V(s′).
    SlotReward,
}

impl RankerKind {
    pub const ALL: [RankerKind; 4] =
        [RankerKind::Iql, RankerKind::RewardModel, RankerKind::RewardEnsemble, RankerKind::SlotReward];

    /// Whether the ranker prices movement (its score can see where a UAV ends up).
    pub fn ranks_movement(self) -> bool {
        self == RankerKind::Iql
    }

    pub fn label(self) -> &'static str {
        match self {
            RankerKind::Iql => "IQL critic Q̄(s, a)",
            RankerKind::RewardModel => "reward model r̂(s, a) + γV(s')",
            RankerKind::RewardEnsemble => "reward ensemble LCB r̂(s, a) + γV(s')",
            RankerKind::SlotReward => "world-model slot reward r(s', a) + γV(s')",
        }
    }
}

/// Where STAR-CRDT's teacher takes a_i* from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TeacherSource {
    /// The paper's candidate search, scored by the ranker at every step (`ranker`, `n_r`, `sigma_pi`,
    /// `sigma_beta`).
    #[default]
    Search,
    /// The log's beam labels (`aeris_learn::labels`): every slot's best beams for its logged movement at its
    /// logged end-of-slot geometry, computed once by the world model's exact slot reward. The teacher then
    /// corrects the beam dimensions only, at every target position of a window, and those dimensions leave
    /// the cloning term.
    Labels,
}

/// STAR-CRDT (paper §IV-B). The paper leaves β_τ, m_τ, σ_τ, the anchor, Q_floor, the backbone mix, the λ
/// schedules and the ranker's form open; the values chosen here and why are in the field docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StarCrdtConfig {
    /// λ_Q, weight of the centralized Q-regularizer R_Q (Table I: 0.18).
    pub lambda_q: f64,
    /// λ_Q and λ_T ramp linearly from 0 over this fraction of the budget.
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
    /// What ranks the candidates (the paper: the centralized IQL critic).
    pub ranker: RankerKind,
    /// Members of the `reward_ensemble` ranker.
    pub ensemble: usize,
    /// Whether corrections may change the movement dimensions (dx, dy, dz) as well as the beams (δ₁, δ₂,
    /// ρ). Only a ranker that prices movement may (the IQL critic); the slot-reward rankers hold the next
    /// state as logged, so they rank beams only. Off by default: no probe has shown any ranker to rank
    /// movement corrections (the critic probe measures beam corrections, whose true effect the log holds).
    pub correct_movement: bool,
    /// The trust gate in the ranker's own noise units: with g the ranker's twin gap |Q₁ − Q₂| at the pick
    /// (at least `noise_floor`), τ = τ_max·(1 − exp(−[ΔQ − κ·g]₊ / g))·exp(−‖a* − a^anc‖²/σ_τ): no trust
    /// until the claimed gain clears κ noise units, then rising with the gain counted in noise units. κ:
    pub trust_margin: f64,
    /// The least noise g the gate assumes, in scaled reward units (an exact ranker has none).
    pub noise_floor: f64,
    /// σ_τ, distance scale of the trust (‖a* − a_anc‖² in action units): 0.5, so a typical σ_π move over
    /// 6 dimensions (‖·‖² ≈ 0.19) keeps about 70% of the trust and a move across half the box keeps ~0.
    pub sigma_tau: f64,
    /// η in L_base = (1 − η)·BC + η·AWBC (paper: "mixes plain and advantage-weighted behavior cloning").
    pub awbc_mix: f64,
    /// Where a_i* comes from: the paper's candidate search, or the log's beam labels.
    pub teacher: TeacherSource,
    /// Whether trust decays with the pick's distance from the anchor (the exp(−‖a* − a_anc‖²/σ_τ) factor).
    /// Off, the teacher is not held near the logged action: for an exact ranker, whose pick is right however
    /// far it lies.
    pub anchor_trust: bool,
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
            ranker: RankerKind::Iql,
            ensemble: 5,
            correct_movement: false,
            trust_margin: 0.0,
            noise_floor: 1e-4,
            sigma_tau: 0.5,
            awbc_mix: 0.5,
            teacher: TeacherSource::Search,
            anchor_trust: true,
        }
    }
}

impl StarCrdtConfig {
    /// The teacher of the cpu and smoke presets (results/PROTOCOL.md, amendment of 2026-12-24): a_i* from
    /// the log's beam labels, which the world model's exact slot reward computed, so the trust gate counts
    /// the label's gain in the noise of an exact ranker (none: τ = 1 for any real gain) and does not decay
    /// with the distance from the logged beams. The slot-reward ranker stays the search's ranker for a
    /// config that switches the teacher back (the ranker rule of 2026-12-17).
    pub fn with_exact_labels() -> Self {
        StarCrdtConfig {
            ranker: RankerKind::SlotReward,
            teacher: TeacherSource::Labels,
            tau_max_start: 1.0,
            tau_max_end: 1.0,
            anchor_trust: false,
            ..StarCrdtConfig::default()
        }
    }
}

impl StarCrdtConfig {
    /// The trust schedule stays in [0, 1], the gate's scales are positive, and the ranker can do what is
    /// asked of it.
    fn validate(&self) -> Result<(), LearnError> {
        if ![self.tau_max_start, self.tau_max_end].iter().all(|tau| (0.0..=1.0).contains(tau)) {
            return Err(invalid(
                "star_crdt.tau_max_start/end must be in [0, 1] (the teacher lies on the segment)".into(),
            ));
        }
        let scales = [("star_crdt.sigma_tau", self.sigma_tau), ("star_crdt.noise_floor", self.noise_floor)];
        check_reals(&scales, |v| v > 0.0, "positive and finite")?;
        check_reals(&[("star_crdt.trust_margin", self.trust_margin)], |v| v >= 0.0, "finite and ≥ 0 (noise units)")?;
        if self.correct_movement && !self.ranker.ranks_movement() {
            let ranker = serde_json::to_value(self.ranker).ok().and_then(|v| v.as_str().map(String::from));
            return Err(invalid(format!(
                "`star_crdt.correct_movement` needs a ranker that prices movement; `{}` holds the next state as \
                 logged and ranks beams only",
                ranker.unwrap_or_default()
            )));
        }
        if self.ranker == RankerKind::RewardEnsemble && self.ensemble < 2 {
            return Err(invalid("`star_crdt.ensemble` must be at least 2".into()));
        }
        Ok(())
    }
}

fn invalid(reason: String) -> LearnError {
    LearnError::InvalidConfig(format!("offline config: {reason}"))
}

/// The first of `rows` (key, value) that is not finite or fails `holds`, as an error saying it must be `what`.
fn check_reals(rows: &[(&str, f64)], holds: impl Fn(f64) -> bool, what: &str) -> Result<(), LearnError> {
    match rows.iter().find(|(_, v)| !(v.is_finite() && holds(*v))) {
        Some((key, v)) => Err(invalid(format!("`{key}` must be {what}, got {v}"))),
        None => Ok(()),
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3BcConfig {
    /// α in λ = α / max(mean|Q|, Q_floor) (reference: 2.5, without the floor).
    pub alpha: f64,
    /// Q_floor as a fraction of the log's mean |discounted return| (the size a converged critic's Q takes
    /// here): the reference's normalization assumes |Q| far from zero, and an unconverged critic whose Q
    /// crosses zero made λ grow past 10 and drove the actor to the box's edges. 0: the reference.
    pub q_floor_fraction: f64,
    /// Critic updates per actor update (the reference's policy frequency): a step of this algorithm is
    /// one actor update, like every other actor's.
    pub policy_delay: usize,
    pub target_noise: f64,
    pub noise_clip: f64,
}

impl Default for Td3BcConfig {
    fn default() -> Self {
        Td3BcConfig { alpha: 2.5, q_floor_fraction: 1.0, policy_delay: 2, target_noise: 0.2, noise_clip: 0.5 }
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
    /// TD3 target policy smoothing of its critics' targets (OMAR builds on MATD3).
    pub target_noise: f64,
    pub noise_clip: f64,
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
            target_noise: 0.2,
            noise_clip: 0.5,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OfflineConfig {
    /// The actor's gradient-step budget, the same for every method.
    pub gradient_steps: usize,
    /// The fairness rule: every actor's step regresses the logged actions of `batch_size` slots of every
    /// UAV (batch_size × M action targets). An MLP actor samples `batch_size` slots; a Transformer samples
    /// `batch_size / targets_per_window` windows per UAV ([`OfflineConfig::window_slots`]). Critics sample
    /// `batch_size` transitions per update.
    pub batch_size: usize,
    /// Validate (and write a curve row) every this many steps.
    pub validate_every: usize,
    /// Save the resumable state every this many steps.
    pub checkpoint_every: usize,
    /// Episodes held out of training for the validation criterion.
    pub validation_fraction: f64,
    /// Validation slots scored per validation.
    pub validation_slots: usize,
    /// The critics' budget before any actor step: the log-only validation critic is fitted for this many
    /// steps, and every algorithm's critics are pre-fitted for as many on targets that do not involve its
    /// actor (IQL's V, or Q of the log's own next action), so no actor follows an untrained critic.
    pub critic_pretrain_steps: usize,
    /// γ
    pub gamma: f64,
    /// Polyak rate of every target network.
    pub polyak_tau: f64,
    pub critic_hidden: Vec<usize>,
    pub critic_learning_rate: f64,
    /// Whether critics standardize their action input with the log's action statistics, as the state is
    /// standardized (false: the raw action in [−1, 1]).
    pub critic_action_scaling: bool,
    /// The least scale an action dimension is divided by: (a − mean)/max(std, floor). At 0.5 (about the
    /// std of a uniform action on [−1, 1]) the scaling at most doubles a dimension the log varies little,
    /// so the off-log actions a critic is asked about stay near its data (at 0.05 OMAR's CQL critic
    /// diverged on the sample log, whose beam dimensions barely vary).
    pub critic_action_std_floor: f64,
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
            // 250 = 5 windows of Table I's 50 slots per UAV (the fairness rule needs a multiple of K).
            batch_size: 250,
            validate_every: 2_000,
            checkpoint_every: 10_000,
            validation_fraction: 0.1,
            validation_slots: 512,
            critic_pretrain_steps: 20_000,
            gamma: 0.99,
            polyak_tau: 0.005,
            critic_hidden: vec![512, 512],
            critic_learning_rate: 3e-4,
            critic_action_scaling: true,
            critic_action_std_floor: 0.5,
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
    /// `paper`: Table I sizes (for a GPU). `cpu`: Transformer 128 wide, 3 layers, 4 heads, context 4 without
    /// action tokens and without past slots' feedback features (the local-history runs on TD3's validation
    /// episodes, results/PROTOCOL.md); critics 256-256; 256 slots per step for every actor; 2,500 steps; the Transformer optimizer
    /// chosen by the pre-registered rule on the log's validation split (docs/learning.md).
    /// `smoke`: seconds, for tests.
    pub fn preset(name: &str) -> Result<Self, LearnError> {
        let paper = OfflineConfig::default();
        Ok(match name {
            "paper" => paper,
            "cpu" => OfflineConfig {
                gradient_steps: 2_500,
                batch_size: 256,
                validate_every: 250,
                checkpoint_every: 500,
                validation_slots: 256,
                critic_pretrain_steps: 2_000,
                critic_hidden: vec![256, 256],
                // Context 4 without action tokens, past slots without their previous-action and
                // previous-reward features: the local-history rule's choice on TD3's validation episodes
                // (results/PROTOCOL.md, docs/learning.md "A local history that helps").
                transformer: TransformerSize {
                    context: 4,
                    past_feedback: false,
                    d_model: 128,
                    layers: 3,
                    heads: 4,
                    past_actions: false,
                    dropout: 0.0,
                    timestep: TimestepInput::None,
                    ..TransformerSize::default()
                },
                // lr 1e-3, dropout 0, no timestep input: the settings rule's choice (actor probe, seed 1,
                // docs/learning.md).
                dt: DtConfig { learning_rate: 1e-3, warmup_steps: 250, ..DtConfig::default() },
                star_crdt: StarCrdtConfig::with_exact_labels(),
                ..paper
            },
            "smoke" => OfflineConfig {
                gradient_steps: 60,
                batch_size: 64,
                validate_every: 20,
                checkpoint_every: 30,
                validation_slots: 64,
                critic_pretrain_steps: 40,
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
                // As the cpu preset, whose protocol this preset runs in minutes.
                star_crdt: StarCrdtConfig::with_exact_labels(),
                ..paper
            },
            other => return Err(LearnError::UnknownPreset(other.to_string())),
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
        self.validate_ranges()?;
        self.validate_shapes()?;
        self.star_crdt.validate()?;
        if self.omar.elites > self.omar.samples {
            return Err(invalid("omar.elites must not exceed omar.samples".into()));
        }
        if !(0.0..1.0).contains(&self.validation_fraction) {
            let got = self.validation_fraction;
            return Err(invalid(format!("`validation_fraction` must be in [0, 1), got {got}")));
        }
        Ok(())
    }

    /// Every count at least 1, every rate and weight in its range.
    fn validate_ranges(&self) -> Result<(), LearnError> {
        let (t, omar) = (&self.transformer, &self.omar);
        let counts = [
            ("gradient_steps", self.gradient_steps),
            ("batch_size", self.batch_size),
            ("validate_every", self.validate_every),
            ("checkpoint_every", self.checkpoint_every),
            ("validation_slots", self.validation_slots),
            ("transformer.context", t.context),
            ("transformer.d_model", t.d_model),
            ("transformer.heads", t.heads),
            ("td3_bc.policy_delay", self.td3_bc.policy_delay),
            ("crr.samples", self.crr.samples),
            ("omar.cql_samples", omar.cql_samples),
            ("omar.samples", omar.samples),
            ("omar.elites", omar.elites),
        ];
        if let Some((key, _)) = counts.iter().find(|(_, v)| *v == 0) {
            return Err(invalid(format!("`{key}` must be at least 1")));
        }
        check_reals(
            &[
                ("gamma", self.gamma),
                ("polyak_tau", self.polyak_tau),
                ("iql.expectile", self.iql.expectile),
                ("star_crdt.awbc_mix", self.star_crdt.awbc_mix),
                ("omar.coef", omar.coef),
                ("transformer.history_dropout", t.history_dropout),
                ("transformer.dropout", t.dropout),
            ],
            |v| (0.0..=1.0).contains(&v),
            "in [0, 1]",
        )?;
        check_reals(
            &[
                ("critic_action_std_floor", self.critic_action_std_floor),
                ("critic_learning_rate", self.critic_learning_rate),
                ("actor_learning_rate", self.actor_learning_rate),
                ("dt.learning_rate", self.dt.learning_rate),
                ("dt.grad_clip", self.dt.grad_clip),
                ("iql.beta", self.iql.beta),
                ("iql.w_max", self.iql.w_max),
                ("crr.beta", self.crr.beta),
                ("omiga.alpha", self.omiga.alpha),
                ("omar.init_std", omar.init_std),
            ],
            |v| v > 0.0,
            "positive and finite",
        )?;
        check_reals(
            &[
                ("transformer.history_noise", t.history_noise),
                ("td3_bc.q_floor_fraction", self.td3_bc.q_floor_fraction),
                ("td3_bc.target_noise", self.td3_bc.target_noise),
                ("omar.target_noise", omar.target_noise),
            ],
            |v| v >= 0.0,
            "finite and ≥ 0",
        )
    }

    /// The Transformer's heads divide its width, and a batch is whole windows.
    fn validate_shapes(&self) -> Result<(), LearnError> {
        let t = &self.transformer;
        if !t.d_model.is_multiple_of(t.heads) {
            let (d_model, heads) = (t.d_model, t.heads);
            return Err(invalid(format!(
                "transformer.d_model ({d_model}) must be a multiple of transformer.heads ({heads})"
            )));
        }
        let per_window = t.targets_per_window();
        if !self.batch_size.is_multiple_of(per_window) {
            return Err(invalid(format!(
                "batch_size ({}) must be a multiple of the action targets per Transformer window \
                ({per_window}: transformer.context with targets `all`, 1 with `last`), so every actor regresses \
                batch_size slots per UAV and step",
                self.batch_size
            )));
        }
        Ok(())
    }

    /// Slots a Transformer step samples, each giving one window per UAV: `batch_size` action targets per
    /// UAV at any context (the fairness rule, see `batch_size`).
    pub fn window_slots(&self) -> usize {
        (self.batch_size / self.transformer.targets_per_window()).max(1)
    }
}
