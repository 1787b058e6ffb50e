//! On-policy experience: collecting a rollout of T steps on a [`VecEnv`] into a [`Rollout`]
//! (actions a = mu(s) + y sigma with y from the agent's [`mecbench_sdk::SimRng`], normalisers
//! updated as it goes), and the epoch's shuffled minibatches.

use crate::normalise::{rms_update_f64, OBS_CLIP, REWARD_CLIP};
use crate::onpolicy::Core;
use crate::policy::Dims;
use mecbench_nn::nn as snn;
use mecbench_sdk::{SimRng, VecEnv};
use rand::seq::SliceRandom;

/// What a rollout of T steps on n env copies collected.
pub(crate) struct Rollout {
    /// Env copies.
    pub n: usize,
    /// Normalised observations, (T n) x od.
    pub obs: Vec<f32>,
    /// Sampled (unclipped) actions a = mu + y sigma, (T n) x ad.
    pub actions: Vec<f32>,
    /// The standard normal draws y, (T n) x ad.
    pub noise: Vec<f32>,
    /// Which components of each action decided anything (1 or 0,
    /// [`mecbench_sdk::MoEnv::decided`]; all ones where the env does not say), (T n) x ad.
    pub decided: Vec<f32>,
    /// Scaled rewards, (T n) x m; where an episode was truncated by a time limit
    /// ([`mecbench_sdk::MoEnv::truncated`]), plus gamma V(s_final), so that GAE and the
    /// discounted returns, which stop at every episode end, bootstrap there (SB3's timeout
    /// handling).
    pub rewards: Vec<f64>,
    /// Episode ends, T n.
    pub dones: Vec<bool>,
    /// Normalised observations after the last step, n x od.
    pub last_obs: Vec<f32>,
}

impl Rollout {
    /// Samples collected (T n).
    pub(crate) fn len(&self) -> usize {
        self.dones.len()
    }
}

impl Core {
    /// Collects `steps` steps on every copy of `envs`, sampling a = mu(s) + y sigma with y from
    /// the agent's RNG and stepping the env with a clipped to [-1, 1].
    pub(crate) fn collect(
        &mut self,
        envs: &mut VecEnv,
        steps: usize,
        sigma: &[f32],
        gamma: f64,
    ) -> Rollout {
        let n = envs.len();
        let Dims { od, ad, m } = self.dims;
        let total = steps * n;
        let mut ro = Rollout {
            n,
            obs: vec![0.0; total * od],
            actions: vec![0.0; total * ad],
            noise: vec![0.0; total * ad],
            decided: vec![0.0; total * ad],
            rewards: vec![0.0; total * m],
            dones: vec![false; total],
            last_obs: vec![0.0; n * od],
        };
        if self.ret_acc.len() != n * m {
            self.ret_acc = vec![0.0; n * m];
        }
        let mut rewards = vec![0.0; n * m];
        let mut dones = vec![false; n];
        let mut clipped = vec![0f32; n * ad];
        let mut mean = Vec::new();
        let (mut trunc_rows, mut trunc_obs) = (Vec::new(), Vec::new());
        for t in 0..steps {
            let o = &mut ro.obs[t * n * od..(t + 1) * n * od];
            o.copy_from_slice(envs.obs());
            self.norm.obs.update(o);
            if let Some(l) = &self.set {
                crate::onpolicy::tie_rows(&mut self.norm.obs, l);
            }
            self.norm.obs.normalise(o, OBS_CLIP);
            self.actor_means(o, n, &mut mean);
            let base = t * n * ad;
            for j in 0..n * ad {
                let y = snn::normal(&mut self.rng) as f32;
                let a = mean[j] + sigma[j % ad] * y;
                ro.noise[base + j] = y;
                ro.actions[base + j] = a;
                clipped[j] = a.clamp(-1.0, 1.0);
            }
            envs.step_into(&clipped, &mut rewards, &mut dones);
            ro.decided[base..base + n * ad].copy_from_slice(envs.decided());
            for (acc, r) in self.ret_acc.iter_mut().zip(&rewards) {
                *acc = *acc * gamma + r;
            }
            rms_update_f64(&mut self.norm.ret, &self.ret_acc, m);
            let scale = self.norm.ret_scale();
            for e in 0..n {
                for k in 0..m {
                    let r = rewards[e * m + k] / scale[k];
                    ro.rewards[(t * n + e) * m + k] = r.clamp(-REWARD_CLIP, REWARD_CLIP);
                }
                ro.dones[t * n + e] = dones[e];
                if dones[e] && envs.truncated()[e] {
                    let start = trunc_obs.len();
                    trunc_obs.extend_from_slice(&envs.final_obs()[e * od..(e + 1) * od]);
                    self.norm.obs.normalise(&mut trunc_obs[start..], OBS_CLIP);
                    trunc_rows.push(t * n + e);
                }
                if dones[e] {
                    self.ret_acc[e * m..(e + 1) * m]
                        .iter_mut()
                        .for_each(|r| *r = 0.0);
                }
            }
        }
        ro.last_obs.copy_from_slice(envs.obs());
        self.norm.obs.normalise(&mut ro.last_obs, OBS_CLIP);
        self.bootstrap_truncated(&mut ro, &trunc_rows, &trunc_obs, gamma);
        ro
    }

    /// Adds gamma V(s_final) to the scaled reward of every row `rows` whose episode was cut by
    /// a time limit; `obs` holds their normalised final observations. The critic is the one
    /// that evaluates the rollout (no update happens in between).
    fn bootstrap_truncated(&self, ro: &mut Rollout, rows: &[usize], obs: &[f32], gamma: f64) {
        if rows.is_empty() {
            return;
        }
        let Dims { od, m, .. } = self.dims;
        let v = tch::no_grad(|| match &self.set {
            None => {
                let x = snn::matrix(obs, rows.len(), od, self.device);
                snn::to_vec(&self.ac.values(&x))
            }
            Some(l) => {
                let mut ex = Vec::new();
                l.expand(obs, rows.len(), &mut ex);
                let k = rows.len() * l.gds;
                let x = snn::matrix(&ex, k, l.input(), self.device);
                l.values(&snn::to_vec(&self.ac.values(&x)), rows.len(), m)
            }
        });
        for (j, &row) in rows.iter().enumerate() {
            for k in 0..m {
                ro.rewards[row * m + k] += gamma * f64::from(v[j * m + k]);
            }
        }
    }
}

/// One epoch's minibatches: a shuffle of `0..n` by `rng`, cut into `n / size` chunks of
/// `size` indices (the remainder dropped, as PyTorch's `BatchSampler(drop_last=True)`; when
/// `size >= n`, one chunk of all `n`).
pub(crate) fn minibatches(n: usize, size: usize, rng: &mut SimRng) -> Vec<Vec<i64>> {
    let mut idx: Vec<i64> = (0..n as i64).collect();
    idx.shuffle(rng);
    if size >= n {
        return vec![idx];
    }
    idx.chunks_exact(size.max(1)).map(<[i64]>::to_vec).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil;
    use mecbench_nn::nn::Activation;
    use rand::SeedableRng;
    use tch::Device;

    #[test]
    fn minibatches_cover_a_permutation() {
        let mut rng = SimRng::seed_from_u64(3);
        let mb = minibatches(10, 3, &mut rng);
        assert_eq!(mb.len(), 3);
        let mut all: Vec<i64> = mb.concat();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), 9);
        let again = minibatches(10, 3, &mut SimRng::seed_from_u64(3));
        assert_eq!(mb, again);
        assert_eq!(minibatches(4, 8, &mut rng)[0].len(), 4);
    }

    #[test]
    fn truncated_rows_bootstrap_from_the_final_observation() {
        // Two rollouts of 3 steps on a clock that ends after 3: one ends by truncation, one by
        // a terminal. Same agent seed, same statistics, same critic: the rewards differ only
        // at row 2, by gamma V(normalised final observation t = 3).
        let ctx = crate::testutil::bandit_ctx([0.5, 0.5], 4);
        let gamma = 0.9;
        let run = |truncates: bool| {
            let mut core = Core::new(
                "test",
                &ctx,
                &[8],
                Activation::Tanh,
                Some(0.0),
                mecbench_sdk::Backend::Auto,
                false,
            )
            .unwrap();
            let mut envs = VecEnv::new(&testutil::clock(3, truncates), 1, 1);
            let ro = core.collect(&mut envs, 3, &[0.5], gamma);
            (core, ro)
        };
        let (core, cut) = run(true);
        let (_, end) = run(false);
        assert_eq!(cut.dones, vec![false, false, true]);
        assert_eq!(cut.dones, end.dones);
        let mut x = [3.0f32];
        core.norm.obs.normalise(&mut x, OBS_CLIP);
        let v = snn::to_vec(&core.ac.values(&snn::matrix(&x, 1, 1, Device::Cpu)));
        for row in 0..3 {
            for (k, &vk) in v.iter().enumerate() {
                let d = cut.rewards[row * 2 + k] - end.rewards[row * 2 + k];
                let want = if row == 2 { gamma * f64::from(vk) } else { 0.0 };
                assert!(
                    (d - want).abs() < 1e-6,
                    "row {row} objective {k}: {d} vs {want}"
                );
            }
        }
        assert!(
            v.iter().all(|x| x.abs() > 1e-4),
            "a zero critic would prove nothing: {v:?}"
        );
    }
}
