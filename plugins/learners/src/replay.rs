//! The off-policy learners' replay buffer of vector-reward transitions. It stores the reward
//! *vector*, so its transitions stay valid under any weight: a child task (another weight) can
//! reuse its parent's experience (`inherit_replay`).

use mecbench_sdk::rand::Rng;
use mecbench_sdk::SimRng;

/// A replay buffer of transitions (obs, action, reward vector, next obs, done) with a fixed
/// capacity: once full, the oldest transition is overwritten. Storage grows as it fills.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct ReplayBuffer {
    obs_dim: usize,
    act_dim: usize,
    m: usize,
    capacity: usize,
    obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    next_obs: Vec<f32>,
    done: Vec<f32>,
    len: usize,
    /// Where the next transition goes.
    pos: usize,
}

impl ReplayBuffer {
    /// An empty buffer for transitions of the given sizes.
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize, m: usize) -> Self {
        ReplayBuffer {
            obs_dim,
            act_dim,
            m,
            capacity: capacity.max(1),
            obs: Vec::new(),
            act: Vec::new(),
            rew: Vec::new(),
            next_obs: Vec::new(),
            done: Vec::new(),
            len: 0,
            pos: 0,
        }
    }

    /// Transitions stored.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Stores one transition, overwriting the oldest once full.
    pub fn push(&mut self, obs: &[f32], act: &[f32], rew: &[f64], next_obs: &[f32], done: bool) {
        let (od, ad, m) = (self.obs_dim, self.act_dim, self.m);
        let d = if done { 1.0 } else { 0.0 };
        if self.len < self.capacity {
            self.obs.extend_from_slice(&obs[..od]);
            self.act.extend_from_slice(&act[..ad]);
            self.rew.extend(rew[..m].iter().map(|&r| r as f32));
            self.next_obs.extend_from_slice(&next_obs[..od]);
            self.done.push(d);
            self.len += 1;
        } else {
            let i = self.pos;
            self.obs[i * od..(i + 1) * od].copy_from_slice(&obs[..od]);
            self.act[i * ad..(i + 1) * ad].copy_from_slice(&act[..ad]);
            for (dst, &r) in self.rew[i * m..(i + 1) * m].iter_mut().zip(&rew[..m]) {
                *dst = r as f32;
            }
            self.next_obs[i * od..(i + 1) * od].copy_from_slice(&next_obs[..od]);
            self.done[i] = d;
        }
        self.pos = (self.pos + 1) % self.capacity;
    }

    /// `n` indices drawn uniformly, with replacement, from the stored transitions.
    pub fn sample_indices(&self, rng: &mut SimRng, n: usize) -> Vec<usize> {
        (0..n).map(|_| rng.random_range(0..self.len)).collect()
    }

    /// The transitions at `idx` into `out`'s buffers (reused).
    pub fn gather_raw(&self, idx: &[usize], out: &mut RawBatch) {
        let (od, ad, m) = (self.obs_dim, self.act_dim, self.m);
        for v in [
            &mut out.obs,
            &mut out.act,
            &mut out.rew,
            &mut out.next_obs,
            &mut out.done,
        ] {
            v.clear();
        }
        for &i in idx {
            out.obs.extend_from_slice(&self.obs[i * od..(i + 1) * od]);
            out.act.extend_from_slice(&self.act[i * ad..(i + 1) * ad]);
            out.rew.extend_from_slice(&self.rew[i * m..(i + 1) * m]);
            out.next_obs
                .extend_from_slice(&self.next_obs[i * od..(i + 1) * od]);
            out.done.push(self.done[i]);
        }
        out.len = idx.len();
    }
}

/// A sampled minibatch as plain row-major buffers.
#[derive(Clone, Debug, Default)]
pub(crate) struct RawBatch {
    /// `B x obs_dim`.
    pub obs: Vec<f32>,
    /// `B x act_dim`.
    pub act: Vec<f32>,
    /// `B x m`.
    pub rew: Vec<f32>,
    /// `B x obs_dim`.
    pub next_obs: Vec<f32>,
    /// `B`, 1.0 where the episode ended.
    pub done: Vec<f32>,
    /// B.
    pub len: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn replay_buffer_wraps_around() {
        let mut b = ReplayBuffer::new(3, 1, 1, 2);
        for k in 0..5 {
            let x = k as f32;
            b.push(
                &[x],
                &[-x],
                &[x as f64, 10.0 * x as f64],
                &[x + 0.5],
                k == 4,
            );
        }
        assert_eq!(b.len(), 3);
        // Slots 0 and 1 now hold transitions 3 and 4; slot 2 still holds transition 2.
        assert_eq!(b.obs, vec![3.0, 4.0, 2.0]);
        assert_eq!(b.act, vec![-3.0, -4.0, -2.0]);
        assert_eq!(b.rew, vec![3.0, 30.0, 4.0, 40.0, 2.0, 20.0]);
        assert_eq!(b.next_obs, vec![3.5, 4.5, 2.5]);
        assert_eq!(b.done, vec![0.0, 1.0, 0.0]);
        let mut batch = RawBatch::default();
        b.gather_raw(&[1, 2], &mut batch);
        assert_eq!(batch.rew, vec![4.0, 40.0, 2.0, 20.0]);
        assert_eq!(batch.done, vec![1.0, 0.0]);
        assert_eq!((batch.obs.len(), batch.len), (2, 2));
        // The next push overwrites slot 2 (the oldest).
        b.push(&[9.0], &[0.0], &[0.0, 0.0], &[0.0], false);
        assert_eq!(b.obs, vec![3.0, 4.0, 9.0]);
    }

    #[test]
    fn replay_sampling_is_reproducible() {
        let mut b = ReplayBuffer::new(100, 2, 1, 1);
        for k in 0..50 {
            b.push(&[k as f32, 0.0], &[0.0], &[k as f64], &[0.0, 0.0], false);
        }
        let draw = |seed| b.sample_indices(&mut SimRng::seed_from_u64(seed), 64);
        let i1 = draw(7);
        assert_eq!(i1, draw(7));
        assert_ne!(i1, draw(8));
        assert!(i1.iter().all(|&i| i < 50));
        // Not all the same index: uniform over the 50 stored transitions.
        let distinct: std::collections::BTreeSet<_> = i1.iter().collect();
        assert!(distinct.len() > 20);
        let mut batch = RawBatch::default();
        b.gather_raw(&i1, &mut batch);
        assert_eq!(batch.rew, i1.iter().map(|&i| i as f32).collect::<Vec<_>>());
    }
}
