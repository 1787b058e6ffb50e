//! The off-policy learners' twin vector critics Q1, Q2: (s, a) -> R^m, their variables in the
//! agent's store. Their arithmetic in training is the backends' ([`mecbench_backend::OffPolicyNets`])
//! and the heads' ([`mecbench_backend::heads`]); the libtorch forms here of the weighted value
//! w . Q, the twin minimum, the Bellman target and the regression loss are the tests' oracle.
//!
//! Twin minimum for vector critics: per sample, the twin whose weighted value w . Q is smaller
//! gives the whole vector (for targets) or the scalar (for SAC's actor).

use crate::offpolicy::Settings;
use mecbench_nn::nn::{Mlp, StackedMlp};
use tch::nn;
#[cfg(test)]
use tch::{nn::Module, Kind, Tensor};

/// Hidden layers up to this width run the twin critics as one [`StackedMlp`]; wider ones as two
/// [`Mlp`]s. Measured on one core (N = 10 UAV-MEC, batch 256): stacking gains 10-14% steps/s
/// with 64-64 networks, where libtorch's per-call overhead dominates, and loses about 20% with
/// 256-256, where the batched product is slower than two plain matrix products.
const STACK_MAX_WIDTH: usize = 128;

/// Twin vector critics Q1, Q2: (s, a) -> R^m; narrow ones as one [`StackedMlp`] of two networks
/// under `q` (variables `q.l*`), wide ones as two [`Mlp`]s under `q1` and `q2`.
#[derive(Debug)]
// The networks own the variables; their forward passes are the tests' (the backends read the
// variables from the store).
#[cfg_attr(not(test), allow(dead_code))]
pub(crate) enum TwinCritic {
    /// Both networks in one batched call.
    Stacked(StackedMlp),
    /// Two separate networks.
    Pair(Mlp, Mlp),
}

impl TwinCritic {
    /// Builds both networks under `root`.
    pub fn new(root: &nn::Path<'_>, ctx_dims: (usize, usize, usize), s: &Settings) -> Self {
        let (od, ad, m) = ctx_dims;
        if s.hidden.iter().all(|&h| h <= STACK_MAX_WIDTH) {
            TwinCritic::Stacked(StackedMlp::new(
                &(root / "q"),
                2,
                od + ad,
                &s.hidden,
                m,
                s.activation,
            ))
        } else {
            TwinCritic::Pair(
                Mlp::new(&(root / "q1"), od + ad, &s.hidden, m, s.activation),
                Mlp::new(&(root / "q2"), od + ad, &s.hidden, m, s.activation),
            )
        }
    }

    /// (Q1(s, a), Q2(s, a)), each `[B, m]`.
    #[cfg(test)]
    pub fn forward(&self, obs: &Tensor, act: &Tensor) -> (Tensor, Tensor) {
        let x = Tensor::cat(&[obs, act], 1);
        match self {
            TwinCritic::Stacked(q) => {
                let q = q.forward(&x);
                (q.select(0, 0), q.select(0, 1))
            }
            TwinCritic::Pair(q1, q2) => (q1.forward(&x), q2.forward(&x)),
        }
    }

    /// Q1(s, a), `[B, m]`.
    #[cfg(test)]
    pub fn forward_q1(&self, obs: &Tensor, act: &Tensor) -> Tensor {
        match self {
            // One batched call costs what one network does.
            TwinCritic::Stacked(_) => self.forward(obs, act).0,
            TwinCritic::Pair(q1, _) => q1.forward(&Tensor::cat(&[obs, act], 1)),
        }
    }
}

/// The weighted value w . Q: `[B, m]` x `[m]` -> `[B]`.
#[cfg(test)]
pub(crate) fn weighted(q: &Tensor, w: &Tensor) -> Tensor {
    q.mv(w)
}

/// Per sample, the twin whose weighted value is smaller (Q1 on ties): `[B, m]`.
#[cfg(test)]
pub(crate) fn twin_min(q1: &Tensor, q2: &Tensor, w: &Tensor) -> Tensor {
    let pick1 = weighted(q1, w).le_tensor(&weighted(q2, w)).unsqueeze(1);
    q1.where_self(&pick1, q2)
}

/// Bellman target per objective: r + gamma (1 - done) Q'(s', a'); `rew`, `next_q` `[B, m]`,
/// `done` `[B, 1]`.
#[cfg(test)]
pub(crate) fn bellman_target(rew: &Tensor, done: &Tensor, next_q: &Tensor, gamma: f64) -> Tensor {
    rew + (1.0 - done) * next_q * gamma
}

/// Twin critic regression loss: 0.5 (L1 + L2) with L = mean over the batch of the squared error
/// summed over objectives (SB3's loss for m = 1).
#[cfg(test)]
pub(crate) fn critic_loss(q1: &Tensor, q2: &Tensor, y: &Tensor) -> Tensor {
    let l = |q: &Tensor| {
        (q - y)
            .square()
            .sum_dim_intlist(-1, false, Kind::Float)
            .mean(Kind::Float)
    };
    (l(q1) + l(q2)) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use mecbench_nn::nn::Activation;
    use tch::Device;

    fn t(v: &[f32], rows: i64, cols: i64) -> Tensor {
        Tensor::from_slice(v).view([rows, cols])
    }

    #[test]
    fn twin_critics_stack_when_narrow() {
        let settings = |hidden: Vec<usize>| Settings {
            buffer_size: 10,
            learning_starts: 0,
            batch_size: 2,
            gamma: 0.99,
            tau: 0.005,
            learning_rate: 1e-3,
            hidden,
            activation: Activation::Relu,
            steps_per_iter: 1,
            num_envs: 1,
            train_freq: 1,
            gradient_steps: -1,
            inherit_replay: false,
            backend: mecbench_sdk::Backend::Auto,
        };
        for (hidden, stacked) in [(vec![64, 64], true), (vec![256, 256], false)] {
            let vs = nn::VarStore::new(Device::Cpu);
            let c = TwinCritic::new(&vs.root(), (3, 1, 2), &settings(hidden));
            assert_eq!(matches!(c, TwinCritic::Stacked(_)), stacked);
            let obs = t(&[0.1, 0.2, 0.3, -0.1, 0.0, 0.5], 2, 3);
            let act = t(&[0.5, -0.5], 2, 1);
            let (q1, q2) = c.forward(&obs, &act);
            assert_eq!(q1.size(), vec![2, 2]);
            assert!(q1.equal(&c.forward_q1(&obs, &act)));
            // Two networks, two initialisations: the twins differ.
            assert!(!q1.equal(&q2));
        }
    }

    #[test]
    fn bellman_target_by_hand_two_objectives() {
        // r = [[1, 2], [3, 4]], done = [0, 1], Q' = [[10, 20], [30, 40]], gamma = 0.5:
        // y = [[1 + 5, 2 + 10], [3, 4]] (the terminal row keeps only its reward).
        let rew = t(&[1.0, 2.0, 3.0, 4.0], 2, 2);
        let done = t(&[0.0, 1.0], 2, 1);
        let next_q = t(&[10.0, 20.0, 30.0, 40.0], 2, 2);
        let y = bellman_target(&rew, &done, &next_q, 0.5);
        assert_eq!(mecbench_nn::nn::to_vec(&y), vec![6.0, 12.0, 3.0, 4.0]);
    }

    #[test]
    fn weighted_q_and_twin_min_by_hand() {
        // w = (0.25, 0.75). Row 0: Q1 = (4, 0) -> 1, Q2 = (0, 4) -> 3: Q1 is smaller.
        // Row 1: Q1 = (0, 2) -> 1.5, Q2 = (2, 0) -> 0.5: Q2 is smaller.
        let w = Tensor::from_slice(&[0.25f32, 0.75]);
        let q1 = t(&[4.0, 0.0, 0.0, 2.0], 2, 2);
        let q2 = t(&[0.0, 4.0, 2.0, 0.0], 2, 2);
        assert_eq!(mecbench_nn::nn::to_vec(&weighted(&q1, &w)), vec![1.0, 1.5]);
        assert_eq!(mecbench_nn::nn::to_vec(&weighted(&q2, &w)), vec![3.0, 0.5]);
        let q = twin_min(&q1, &q2, &w);
        assert_eq!(mecbench_nn::nn::to_vec(&q), vec![4.0, 0.0, 2.0, 0.0]);
    }

    #[test]
    fn critic_loss_by_hand() {
        // y = 0: Q1 = [[1, 2]] -> 5, Q2 = [[0, 1]] -> 1; loss = 0.5 (5 + 1) = 3.
        let y = t(&[0.0, 0.0], 1, 2);
        let l = critic_loss(&t(&[1.0, 2.0], 1, 2), &t(&[0.0, 1.0], 1, 2), &y);
        assert_eq!(l.double_value(&[]), 3.0);
    }
}
