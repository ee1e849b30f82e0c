//! The policy interface every controller implements (heuristic here, learned ones in `learn`), and the
//! heuristic controller.

use crate::action::Action;
use crate::config::WorldConfig;
use aeris_msgs::layout::ObservationLayout;

#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("observation has {got} features, the policy expects {expected}")]
    ObservationSize { got: usize, expected: usize },
    #[error("policy failed: {0}")]
    Failed(String),
}

/// A controller of one UAV that sees only that UAV's local observations. It keeps whatever history it
/// needs itself, so the same object drives a UAV in-process and inside an actor node.
pub trait Policy: Send {
    fn name(&self) -> &str;
    /// A new episode starts: forget the history.
    fn reset(&mut self);
    /// The action for the current slot, from this slot's local observation.
    fn act(&mut self, observation: &[f32]) -> Result<Action, PolicyError>;
}

/// Many UAVs' controllers at once, one history per row (row e·M + i is UAV i of episode e): what batched
/// evaluation steps, so a network runs once per slot on every row instead of once per row. Each row sees
/// only its own local observations, exactly as a [`Policy`] per UAV would.
pub trait BatchPolicy {
    fn name(&self) -> &str;
    /// `rows` new episodes' histories start.
    fn reset_rows(&mut self, rows: usize);
    /// One action per row from its observation (`observations` holds the rows back to back).
    fn act_rows(&mut self, observations: &[f32], actions: &mut [Action]) -> Result<(), PolicyError>;
}

/// A [`BatchPolicy`] of independent [`Policy`] instances, one per row: for controllers with nothing to
/// batch (the heuristic) and as the reference the batched networks are tested against.
pub struct PerRow {
    make: Box<dyn Fn() -> Box<dyn Policy>>,
    rows: Vec<Box<dyn Policy>>,
    name: String,
}

impl PerRow {
    pub fn new(make: Box<dyn Fn() -> Box<dyn Policy>>) -> PerRow {
        let name = make().name().to_string();
        PerRow { make, rows: Vec::new(), name }
    }
}

impl BatchPolicy for PerRow {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset_rows(&mut self, rows: usize) {
        self.rows.resize_with(rows, || (self.make)());
        for p in &mut self.rows {
            p.reset();
        }
    }

    fn act_rows(&mut self, observations: &[f32], actions: &mut [Action]) -> Result<(), PolicyError> {
        let n = observations.len() / self.rows.len().max(1);
        for ((p, obs), a) in self.rows.iter_mut().zip(observations.chunks(n.max(1))).zip(actions.iter_mut()) {
            *a = p.act(obs)?;
        }
        Ok(())
    }
}

/// Flies toward the centroid of its users and targets at altitude, steers the beams straight at the users and splits
/// power evenly. Calibrates the world model (docs/world-model.md "World model") and is the baseline a learned policy
/// should beat. Serializable, so a checkpoint that learned a correction to it carries the controller it corrects.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeuristicPolicy {
    layout: ObservationLayout,
    /// Metres per unit of the observation's relative coordinates (Lx).
    scale: f64,
    max_displacement: f64,
}

impl HeuristicPolicy {
    pub fn new(cfg: &WorldConfig) -> Self {
        HeuristicPolicy {
            layout: cfg.observation_layout(),
            scale: cfg.area_x,
            max_displacement: cfg.uav_max_displacement,
        }
    }

    /// Features of the observations it reads.
    pub fn observation_len(&self) -> usize {
        self.layout.len()
    }

    /// Its action on one observation; it keeps no state, so this is [`Policy::act`] without `&mut`.
    pub fn action(&self, observation: &[f32]) -> Result<Action, PolicyError> {
        let l = self.layout;
        if observation.len() != l.len() {
            return Err(PolicyError::ObservationSize { got: observation.len(), expected: l.len() });
        }
        let (mut sx, mut sy, mut n) = (0.0f64, 0.0f64, 0.0f64);
        let users = (0..l.user_slots).map(|s| (l.user(s), 5));
        let targets = (0..l.target_slots).map(|s| (l.target(s), 4));
        for (start, present) in users.chain(targets) {
            if observation[start + present] > 0.5 {
                sx += observation[start] as f64;
                sy += observation[start + 1] as f64;
                n += 1.0;
            }
        }
        let mut action = [0.0; 6];
        if n > 0.0 {
            let (dx, dy) = (sx / n * self.scale, sy / n * self.scale);
            let distance = (dx * dx + dy * dy).sqrt();
            // Full speed while far, then exactly onto the centroid.
            let reach = (distance / self.max_displacement).min(1.0);
            if distance > 0.0 {
                action[0] = (dx / distance * reach) as f32;
                action[1] = (dy / distance * reach) as f32;
            }
        }
        Ok(action)
    }
}

impl Policy for HeuristicPolicy {
    fn name(&self) -> &str {
        "heuristic"
    }

    fn reset(&mut self) {}

    fn act(&mut self, observation: &[f32]) -> Result<Action, PolicyError> {
        self.action(observation)
    }
}

/// Another policy plus Gaussian action noise N(0, σ²), clipped to the action box: the exploration of the
/// behavior controller when it builds the flight log. Seeded, so the same observations give the same
/// noisy actions in-process and in an actor node.
pub struct NoisyPolicy {
    inner: Box<dyn Policy>,
    sigma: f64,
    rng: rand_chacha::ChaCha8Rng,
    name: String,
}

impl NoisyPolicy {
    pub fn new(inner: Box<dyn Policy>, sigma: f64, seed: u64) -> Self {
        use rand::SeedableRng;
        let name = format!("{} + N(0, {sigma}²)", inner.name());
        NoisyPolicy { inner, sigma, rng: rand_chacha::ChaCha8Rng::seed_from_u64(seed), name }
    }
}

impl Policy for NoisyPolicy {
    fn name(&self) -> &str {
        &self.name
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    fn act(&mut self, observation: &[f32]) -> Result<Action, PolicyError> {
        use rand_distr::Distribution;
        let mut a = self.inner.act(observation)?;
        if self.sigma > 0.0 {
            let normal = rand_distr::Normal::new(0.0, self.sigma).map_err(|e| PolicyError::Failed(e.to_string()))?;
            for v in a.iter_mut() {
                *v = (*v as f64 + normal.sample(&mut self.rng)).clamp(-1.0, 1.0) as f32;
            }
        }
        Ok(a)
    }
}
