//! The networks: MLP actor and critics, and the return-conditioned causal Transformer actor over one UAV's
//! local history (return-to-go, observation and action tokens; learned timestep embedding; tanh head).

use serde::{Deserialize, Serialize};
use tch::{nn, nn::Module, Kind, Tensor};

/// Fully connected layers with ReLU between them.
#[derive(Debug)]
pub struct Mlp {
    layers: Vec<nn::Linear>,
}

impl Mlp {
    pub fn new(p: &nn::Path, input: usize, hidden: &[usize], output: usize) -> Mlp {
        let mut sizes = vec![input as i64];
        sizes.extend(hidden.iter().map(|&h| h as i64));
        sizes.push(output as i64);
        let layers = sizes
            .windows(2)
            .enumerate()
            .map(|(i, w)| nn::linear(p / format!("l{i}"), w[0], w[1], Default::default()))
            .collect();
        Mlp { layers }
    }

    pub fn forward(&self, x: &Tensor) -> Tensor {
        let mut h = x.shallow_clone();
        for (i, layer) in self.layers.iter().enumerate() {
            h = layer.forward(&h);
            if i + 1 < self.layers.len() {
                h = h.relu();
            }
        }
        h
    }

    /// Multiplies the output layer's weights and biases by `factor` (a residual actor starts near zero).
    pub fn scale_output(&mut self, factor: f64) {
        if let Some(last) = self.layers.last_mut() {
            tch::no_grad(|| {
                let _ = last.ws.f_mul_(&Tensor::from(factor));
                if let Some(bs) = last.bs.as_mut() {
                    let _ = bs.f_mul_(&Tensor::from(factor));
                }
            });
        }
    }
}

/// A correction to a base controller's action, added in the pre-image of tanh: the sum stays inside
/// (−1, 1), and the gradient does not vanish where the base sits at a bound, as it would under a clamp of
/// base + correction. A zero correction gives the base (to within the 1e-6 that keeps atanh finite).
pub fn residual_action(correction_pre_tanh: &Tensor, base: &Tensor) -> Tensor {
    (correction_pre_tanh + base.clamp(-1.0 + 1e-6, 1.0 - 1e-6).atanh()).tanh()
}

/// Architecture of an MLP actor, as the checkpoint sidecar records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpConfig {
    pub observation_len: usize,
    pub action_size: usize,
    pub hidden: Vec<usize>,
}

/// Deterministic tanh actor on one UAV's (normalized) observation.
#[derive(Debug)]
pub struct MlpActor {
    pub config: MlpConfig,
    mlp: Mlp,
}

impl MlpActor {
    pub fn new(p: &nn::Path, config: MlpConfig) -> Self {
        let mlp = Mlp::new(&(p / "actor"), config.observation_len, &config.hidden, config.action_size);
        MlpActor { config, mlp }
    }

    /// `[B, obs]` → `[B, act]` in (−1, 1).
    pub fn forward(&self, obs: &Tensor) -> Tensor {
        self.mlp.forward(obs).tanh()
    }

    /// [`forward`](Self::forward) as a correction to a base controller's actions `[B, act]`
    /// ([`residual_action`]), or the plain actor without a base.
    pub fn forward_on(&self, obs: &Tensor, base: Option<&Tensor>) -> Tensor {
        match base {
            Some(base) => residual_action(&self.mlp.forward(obs), base),
            None => self.forward(obs),
        }
    }

    /// Shrinks the output layer so the first actions are the base's (a residual actor's initialization).
    pub fn start_near_zero(&mut self) {
        self.mlp.scale_output(0.01);
    }
}

/// Twin Q networks Q_j(s, a) on a state and an action vector (the centralized critics of docs/learning.md "Learning"
/// take the global state and the joint action).
#[derive(Debug)]
pub struct TwinCritic {
    q1: Mlp,
    q2: Mlp,
    /// (mean, scale) the action is standardized with before it meets the (already standardized) state, so
    /// neither input dominates the first layer by its units alone; none: the raw action.
    action_scale: Option<(Tensor, Tensor)>,
}

impl TwinCritic {
    pub fn new(p: &nn::Path, state_len: usize, action_len: usize, hidden: &[usize]) -> Self {
        TwinCritic {
            q1: Mlp::new(&(p / "q1"), state_len + action_len, hidden, 1),
            q2: Mlp::new(&(p / "q2"), state_len + action_len, hidden, 1),
            action_scale: None,
        }
    }

    /// The critic with its action input standardized as (a − mean) / scale (constants, not parameters:
    /// they come from the log and are not saved with the weights).
    pub fn scaling_actions(mut self, mean: &[f32], scale: &[f32], device: tch::Device) -> Self {
        let t = |v: &[f32]| Tensor::from_slice(v).to_device(device);
        self.action_scale = Some((t(mean), t(scale)));
        self
    }

    /// (Q1, Q2), each `[B]`.
    pub fn forward(&self, state: &Tensor, action: &Tensor) -> (Tensor, Tensor) {
        let x = self.input(state, action);
        (self.q1.forward(&x).squeeze_dim(1), self.q2.forward(&x).squeeze_dim(1))
    }

    /// Q1 alone, `[B]`: what an actor's loss or a search reads (TD3's reference), without paying for Q2.
    pub fn q1(&self, state: &Tensor, action: &Tensor) -> Tensor {
        self.q1.forward(&self.input(state, action)).squeeze_dim(1)
    }

    fn input(&self, state: &Tensor, action: &Tensor) -> Tensor {
        let action = match &self.action_scale {
            Some((mean, scale)) => (action - mean) / scale,
            None => action.shallow_clone(),
        };
        Tensor::cat(&[state, &action], 1)
    }

    pub fn min_q(&self, state: &Tensor, action: &Tensor) -> Tensor {
        let (a, b) = self.forward(state, action);
        a.minimum(&b)
    }
}

/// V(s).
#[derive(Debug)]
pub struct ValueNet {
    v: Mlp,
}

impl ValueNet {
    pub fn new(p: &nn::Path, state_len: usize, hidden: &[usize]) -> Self {
        ValueNet { v: Mlp::new(&(p / "v"), state_len, hidden, 1) }
    }

    pub fn forward(&self, state: &Tensor) -> Tensor {
        self.v.forward(state).squeeze_dim(1)
    }
}

/// Architecture of the Transformer actor (paper Table I: context 50, hidden 256, 6 layers, 8 heads).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TransformerConfig {
    pub observation_len: usize,
    pub action_size: usize,
    /// K: slots of history the actor sees.
    pub context: usize,
    pub d_model: usize,
    pub layers: usize,
    pub heads: usize,
    /// Largest timestep the embedding knows (the episode horizon).
    pub max_timestep: usize,
    pub dropout: f64,
    /// Action tokens in the window (checkpoints from before this field had them).
    #[serde(default = "yes")]
    pub past_actions: bool,
    /// How the slot index enters the tokens (checkpoints from before this field had DT's embedding).
    #[serde(default)]
    pub timestep: TimestepInput,
    /// Whether the observations of past slots keep their feedback features — the previous own action and
    /// the previous local reward, the last 7 of every layout. Without, only the current slot's observation
    /// carries them, so the window offers no chain of past actions to copy.
    #[serde(default = "yes")]
    pub past_feedback: bool,
}

fn yes() -> bool {
    true
}

/// How a Transformer actor's tokens learn which slot of the episode they are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TimestepInput {
    /// A learned embedding per slot index added to every token (the Decision Transformer reference).
    #[default]
    Learned,
    /// No slot index: the order of the window's tokens only (the MLP actors see no time either).
    None,
}

/// The feedback features of an observation: the previous own action and the previous local reward, the
/// last `ACTION_SIZE + 1` values of every layout (aeris_msgs::layout).
fn feedback_features(observation_len: usize, action_size: usize) -> std::ops::Range<usize> {
    observation_len.saturating_sub(action_size + 1)..observation_len
}

#[derive(Debug)]
struct Block {
    ln1: nn::LayerNorm,
    qkv: nn::Linear,
    proj: nn::Linear,
    ln2: nn::LayerNorm,
    fc: nn::Linear,
    out: nn::Linear,
}

/// Return-conditioned causal Transformer: tokens (R̂_t, o_t, a_t) per slot, 3K tokens (or (R̂_t, o_t), 2K,
/// without past actions), action read from the observation token so that a_t depends on o_t and everything
/// before it, never on what follows.
#[derive(Debug)]
pub struct TransformerActor {
    pub config: TransformerConfig,
    embed_rtg: nn::Linear,
    embed_obs: nn::Linear,
    embed_act: nn::Linear,
    /// None with [`TimestepInput::None`].
    embed_time: Option<nn::Embedding>,
    ln_embed: nn::LayerNorm,
    blocks: Vec<Block>,
    ln_out: nn::LayerNorm,
    head: nn::Linear,
}

impl TransformerActor {
    pub fn new(p: &nn::Path, config: TransformerConfig) -> Self {
        let d = config.d_model as i64;
        let p = p / "dt";
        let blocks = (0..config.layers)
            .map(|i| {
                let b = &p / format!("block{i}");
                Block {
                    ln1: nn::layer_norm(&b / "ln1", vec![d], Default::default()),
                    qkv: nn::linear(&b / "qkv", d, 3 * d, Default::default()),
                    proj: nn::linear(&b / "proj", d, d, Default::default()),
                    ln2: nn::layer_norm(&b / "ln2", vec![d], Default::default()),
                    fc: nn::linear(&b / "fc", d, 4 * d, Default::default()),
                    out: nn::linear(&b / "out", 4 * d, d, Default::default()),
                }
            })
            .collect();
        TransformerActor {
            embed_rtg: nn::linear(&p / "embed_rtg", 1, d, Default::default()),
            embed_obs: nn::linear(&p / "embed_obs", config.observation_len as i64, d, Default::default()),
            embed_act: nn::linear(&p / "embed_act", config.action_size as i64, d, Default::default()),
            embed_time: (config.timestep == TimestepInput::Learned)
                .then(|| nn::embedding(&p / "embed_time", config.max_timestep as i64 + 1, d, Default::default())),
            ln_embed: nn::layer_norm(&p / "ln_embed", vec![d], Default::default()),
            blocks,
            ln_out: nn::layer_norm(&p / "ln_out", vec![d], Default::default()),
            head: nn::linear(&p / "head", d, config.action_size as i64, Default::default()),
            config,
        }
    }

    /// `rtg [B,K,1]`, `obs [B,K,n]`, `act [B,K,6]`, `timesteps [B,K]` (int64), `valid [B,K]` (bool, false for
    /// left padding) → predicted actions `[B,K,6]` in (−1, 1).
    pub fn forward(
        &self,
        rtg: &Tensor,
        obs: &Tensor,
        act: &Tensor,
        timesteps: &Tensor,
        valid: &Tensor,
        train: bool,
    ) -> Tensor {
        self.forward_seeing(rtg, obs, act, timesteps, valid, valid, train)
    }

    /// [`forward`](Self::forward) where attention may read only the slots `visible [B,K]` marks (a subset
    /// of `valid`): history dropout in training hides past slots as if they were padding, while every slot
    /// still predicts its own action from itself.
    #[allow(clippy::too_many_arguments)]
    pub fn forward_seeing(
        &self,
        rtg: &Tensor,
        obs: &Tensor,
        act: &Tensor,
        timesteps: &Tensor,
        valid: &Tensor,
        visible: &Tensor,
        train: bool,
    ) -> Tensor {
        let (b, k, n) = obs.size3().expect("obs is [B, K, n]");
        let d = self.config.d_model as i64;
        let obs = if self.config.past_feedback || k == 1 {
            obs.shallow_clone()
        } else {
            // Standardized observations: 0 is the log's mean, so a hidden feature reads as "typical".
            let keep = Tensor::ones([k, n], (Kind::Float, obs.device()));
            let _ = keep
                .narrow(0, 0, k - 1)
                .narrow(
                    1,
                    feedback_features(n as usize, self.config.action_size).start as i64,
                    self.config.action_size as i64 + 1,
                )
                .fill_(0.0);
            obs * keep.view([1, k, n])
        };
        let time = self.embed_time.as_ref().map(|e| e.forward(&timesteps.clamp(0, self.config.max_timestep as i64)));
        let with_time = |x: Tensor| match &time {
            Some(t) => x + t,
            None => x,
        };
        let mut per_slot = vec![with_time(self.embed_rtg.forward(rtg)), with_time(self.embed_obs.forward(&obs))];
        if self.config.past_actions {
            per_slot.push(with_time(self.embed_act.forward(act)));
        }
        let width = per_slot.len() as i64;
        let tokens = Tensor::stack(&per_slot, 2).reshape([b, width * k, d]);
        let mut x = self.ln_embed.forward(&tokens).dropout(self.config.dropout, train);
        // Attention may look at earlier tokens only, and never at padding. Every token may always see
        // itself, so a padding query still has one key and stays finite (it never reaches a real token).
        let t = width * k;
        let device = x.device();
        let causal = Tensor::ones([t, t], (Kind::Bool, device)).tril(0).view([1, 1, t, t]);
        let real_keys = visible.logical_and(valid).repeat_interleave_self_int(width, Some(1), None).view([b, 1, 1, t]);
        let itself = Tensor::eye(t, (Kind::Bool, device)).view([1, 1, t, t]);
        let allowed = causal.logical_and(&real_keys).logical_or(&itself);
        let h = self.config.heads as i64;
        let p = if train { self.config.dropout } else { 0.0 };
        for blk in &self.blocks {
            let qkv = blk.qkv.forward(&blk.ln1.forward(&x)).view([b, t, 3, h, d / h]).permute([2, 0, 3, 1, 4]);
            let attended = Tensor::scaled_dot_product_attention(
                &qkv.get(0),
                &qkv.get(1),
                &qkv.get(2),
                Some(&allowed),
                p,
                false,
                None,
                false,
            )
            .permute([0, 2, 1, 3])
            .reshape([b, t, d]);
            x = &x + blk.proj.forward(&attended).dropout(self.config.dropout, train);
            let mlp = blk.out.forward(&blk.fc.forward(&blk.ln2.forward(&x)).gelu("none"));
            x = &x + mlp.dropout(self.config.dropout, train);
        }
        let x = self.ln_out.forward(&x).view([b, k, width, d]);
        // The observation token of each slot (index 1 of the triple) predicts that slot's action.
        self.head.forward(&x.select(2, 1)).tanh()
    }
}
