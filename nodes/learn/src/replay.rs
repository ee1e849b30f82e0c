//! A uniform replay buffer of centralized transitions (s, a_joint, r, s', done) in flat f32 storage.

use rand::Rng;
use tch::Tensor;

pub struct Replay {
    capacity: usize,
    state_len: usize,
    action_len: usize,
    states: Vec<f32>,
    next_states: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<f32>,
    len: usize,
    next: usize,
}

/// One sampled batch as tensors: s `[B, S]`, a `[B, A]`, r `[B]`, s' `[B, S]`, done `[B]`.
pub struct Batch {
    pub state: Tensor,
    pub action: Tensor,
    pub reward: Tensor,
    pub next_state: Tensor,
    pub done: Tensor,
}

impl Replay {
    /// Bytes a buffer of these sizes allocates (saturating, so absurd sizes read as huge).
    pub fn estimated_bytes(capacity: usize, state_len: usize, action_len: usize) -> u128 {
        let per_transition = 2 * state_len as u128 + action_len as u128 + 2;
        (capacity as u128).saturating_mul(per_transition * std::mem::size_of::<f32>() as u128)
    }

    pub fn new(capacity: usize, state_len: usize, action_len: usize) -> Self {
        Replay {
            capacity,
            state_len,
            action_len,
            states: vec![0.0; capacity * state_len],
            next_states: vec![0.0; capacity * state_len],
            actions: vec![0.0; capacity * action_len],
            rewards: vec![0.0; capacity],
            dones: vec![0.0; capacity],
            len: 0,
            next: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn push(&mut self, state: &[f32], action: &[f32], reward: f32, next_state: &[f32], done: bool) {
        let i = self.next;
        self.states[i * self.state_len..(i + 1) * self.state_len].copy_from_slice(state);
        self.next_states[i * self.state_len..(i + 1) * self.state_len].copy_from_slice(next_state);
        self.actions[i * self.action_len..(i + 1) * self.action_len].copy_from_slice(action);
        self.rewards[i] = reward;
        self.dones[i] = done as u8 as f32;
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    pub fn sample<R: Rng>(&self, rng: &mut R, batch: usize) -> Batch {
        let (s, a) = (self.state_len, self.action_len);
        let mut bs = Vec::with_capacity(batch * s);
        let mut bn = Vec::with_capacity(batch * s);
        let mut ba = Vec::with_capacity(batch * a);
        let mut br = Vec::with_capacity(batch);
        let mut bd = Vec::with_capacity(batch);
        for _ in 0..batch {
            let i = rng.random_range(0..self.len);
            bs.extend_from_slice(&self.states[i * s..(i + 1) * s]);
            bn.extend_from_slice(&self.next_states[i * s..(i + 1) * s]);
            ba.extend_from_slice(&self.actions[i * a..(i + 1) * a]);
            br.push(self.rewards[i]);
            bd.push(self.dones[i]);
        }
        let b = batch as i64;
        Batch {
            state: Tensor::from_slice(&bs).view([b, s as i64]),
            action: Tensor::from_slice(&ba).view([b, a as i64]),
            reward: Tensor::from_slice(&br),
            next_state: Tensor::from_slice(&bn).view([b, s as i64]),
            done: Tensor::from_slice(&bd),
        }
    }
}
