//! A uniform replay buffer of centralized transitions (s, a_joint, r, s', done) in flat f32 storage.

use crate::LearnError;
use rand::Rng;
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::HashMap;
use std::path::Path;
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

    /// Writes the filled part of the buffer and its write position to `path` (safetensors, atomically):
    /// what a resumed TD3 run samples from.
    pub fn save(&self, path: &Path) -> Result<(), LearnError> {
        let bad = |reason: String| LearnError::Checkpoint { path: path.display().to_string(), reason };
        let (n, s, a) = (self.len, self.state_len, self.action_len);
        let bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let columns = [
            ("states", bytes(&self.states[..n * s]), vec![n, s]),
            ("next_states", bytes(&self.next_states[..n * s]), vec![n, s]),
            ("actions", bytes(&self.actions[..n * a]), vec![n, a]),
            ("rewards", bytes(&self.rewards[..n]), vec![n]),
            ("dones", bytes(&self.dones[..n]), vec![n]),
        ];
        let mut tensors = Vec::new();
        for (name, data, shape) in &columns {
            tensors.push((*name, TensorView::new(Dtype::F32, shape.clone(), data).map_err(|e| bad(format!("{e:?}")))?));
        }
        let metadata = HashMap::from([("next".to_string(), self.next.to_string())]);
        let tmp = path.with_extension("tmp");
        safetensors::tensor::serialize_to_file(tensors, &Some(metadata), &tmp).map_err(|e| bad(format!("{e:?}")))?;
        std::fs::rename(&tmp, path).map_err(|cause| LearnError::Io { path: path.into(), cause })
    }

    /// The buffer [`Replay::save`] wrote, into a new buffer of `capacity` transitions of these sizes; a file
    /// of other sizes is an error naming it.
    pub fn load(path: &Path, capacity: usize, state_len: usize, action_len: usize) -> Result<Self, LearnError> {
        let bad = |reason: String| LearnError::Checkpoint { path: path.display().to_string(), reason };
        let buffer = std::fs::read(path).map_err(|cause| LearnError::Io { path: path.into(), cause })?;
        let (_, metadata) = SafeTensors::read_metadata(&buffer).map_err(|e| bad(format!("unreadable: {e:?}")))?;
        let file = SafeTensors::deserialize(&buffer).map_err(|e| bad(format!("unreadable: {e:?}")))?;
        let next: Option<usize> = metadata.metadata().as_ref().and_then(|m| m.get("next")?.parse().ok());
        let mut replay = Replay::new(capacity, state_len, action_len);
        let n = file.tensor("rewards").map_err(|e| bad(format!("{e:?}")))?.shape()[0];
        if n > capacity || next.is_none_or(|next| next >= capacity.max(1) || (n < capacity && next != n)) {
            return Err(bad(format!("a replay of {n} transitions does not fit a buffer of {capacity}")));
        }
        replay.len = n;
        replay.next = next.unwrap_or_default();
        let columns: [(&str, &mut Vec<f32>, usize); 5] = [
            ("states", &mut replay.states, state_len),
            ("next_states", &mut replay.next_states, state_len),
            ("actions", &mut replay.actions, action_len),
            ("rewards", &mut replay.rewards, 1),
            ("dones", &mut replay.dones, 1),
        ];
        for (name, column, width) in columns {
            let view = file.tensor(name).map_err(|e| bad(format!("{name}: {e:?}")))?;
            if view.dtype() != Dtype::F32 || view.data().len() != n * width * 4 {
                return Err(bad(format!(
                    "`{name}` holds {:?} of shape {:?}, not {n} × {width} f32",
                    view.dtype(),
                    view.shape()
                )));
            }
            for (out, b) in column.iter_mut().zip(view.data().chunks_exact(4)) {
                *out = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
            }
        }
        Ok(replay)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn a_saved_replay_loads_back_equal_and_other_sizes_are_refused() {
        let mut replay = Replay::new(5, 3, 2);
        for i in 0..7 {
            let v = i as f32;
            replay.push(&[v, v + 0.5, -v], &[0.1 * v, -0.2], v * 2.0, &[v + 1.0; 3], i % 3 == 0);
        }
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("replay.safetensors");
        replay.save(&path).unwrap();
        let back = Replay::load(&path, 5, 3, 2).unwrap();
        assert_eq!((back.len, back.next), (replay.len, replay.next));
        assert_eq!(
            (&back.states, &back.next_states, &back.actions),
            (&replay.states, &replay.next_states, &replay.actions)
        );
        assert_eq!((&back.rewards, &back.dones), (&replay.rewards, &replay.dones));
        let draw = |r: &Replay| r.sample(&mut rand_chacha::ChaCha8Rng::seed_from_u64(3), 4).reward;
        assert!(draw(&back).equal(&draw(&replay)));
        let err = Replay::load(&path, 5, 4, 2).err().unwrap().to_string();
        assert!(err.contains("replay.safetensors") && err.contains("`states`"), "{err}");
        assert!(Replay::load(&path, 4, 3, 2).is_err(), "a smaller buffer");
    }
}
