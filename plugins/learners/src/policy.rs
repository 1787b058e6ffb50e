//! The on-policy learners' networks: the actor (the diagonal Gaussian's mean mu(s); the
//! state-independent sigma is the learner's) and the vector critic V(s) in R^m as one
//! [`ActorCritic`], and [`CpuMlp`], a plain CPU copy of the actor for the per-step forward.
//!
//! The rollout evaluates the actor's mean on the CPU from a plain copy of its weights: one tiny
//! forward per step costs microseconds there, against tens for a libtorch call. Everything the
//! update needs (old means, values, log-densities) is then recomputed in one batched libtorch
//! call, so the update sees exactly the network it trains.

use mecbench_nn::nn::{self as snn, Activation, StackedMlp};
use mecbench_sdk::PluginError;
use tch::nn::VarStore;
use tch::Tensor;

/// Dimensions of an agent's problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Dims {
    /// Observation length.
    pub od: usize,
    /// Action length.
    pub ad: usize,
    /// Number of objectives.
    pub m: usize,
}

/// A plain CPU copy of an [`Mlp`]'s weights, for the per-step forward of rollouts and `act`.
#[derive(Clone, Debug)]
pub(crate) struct CpuMlp {
    /// (weight out x in row-major, bias, in, out) per layer.
    layers: Vec<(Vec<f32>, Vec<f32>, usize, usize)>,
    act: Activation,
    /// The fused path's arithmetic (dot products in 8 lanes, [`mecbench_nn::cpu::tanh`]), where
    /// the agent trains by the CPU kernels (`backend: cpu`, both modes); with `backend: torch`
    /// (and so on CUDA) one running sum per output and libm's `tanhf`.
    fast: bool,
}

impl CpuMlp {
    /// Copies member `member` of the stacked layers `{prefix}.l0 .. l{depth-1}` (weights
    /// `[k, in, out]`, biases `[k, 1, out]`, see [`ActorCritic`]) out of `vs`, keeping the
    /// first `outputs` outputs of the last layer; `fast`: by the fused path's arithmetic (the
    /// agent trains by the CPU kernels).
    pub(crate) fn from_stacked(
        vs: &VarStore,
        prefix: &str,
        member: i64,
        depth: usize,
        outputs: usize,
        act: Activation,
        fast: bool,
    ) -> Result<Self, PluginError> {
        let vars = vs.variables();
        let mut layers = Vec::with_capacity(depth);
        for i in 0..depth {
            let get = |what: &str| {
                vars.get(&format!("{prefix}.l{i}.{what}")).ok_or_else(|| {
                    PluginError::Training(format!("missing variable {prefix}.l{i}.{what}"))
                })
            };
            // [in, out] of the member, as [out, in] row-major.
            let mut w = get("weight")?.select(0, member).transpose(0, 1);
            let mut b = get("bias")?.select(0, member).view(-1);
            if i + 1 == depth {
                w = w.narrow(0, 0, outputs as i64);
                b = b.narrow(0, 0, outputs as i64);
            }
            let size = w.size();
            layers.push((
                snn::to_vec(&w),
                snn::to_vec(&b),
                size[1] as usize,
                size[0] as usize,
            ));
        }
        Ok(CpuMlp { layers, act, fast })
    }

    /// Forward of `rows` inputs (row-major) into `out` (rows x output).
    pub(crate) fn forward(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        if self.fast {
            return self.forward_fast(x, rows, out);
        }
        let mut cur: Vec<f32> = x.to_vec();
        let last = self.layers.len() - 1;
        for (li, (w, b, inp, outp)) in self.layers.iter().enumerate() {
            let mut next = vec![0f32; rows * outp];
            for r in 0..rows {
                let xi = &cur[r * inp..(r + 1) * inp];
                for o in 0..*outp {
                    let wr = &w[o * inp..(o + 1) * inp];
                    let mut s = b[o];
                    for (a, c) in wr.iter().zip(xi) {
                        s += a * c;
                    }
                    next[r * outp + o] = if li < last {
                        match self.act {
                            Activation::Tanh => s.tanh(),
                            Activation::Relu => s.max(0.0),
                        }
                    } else {
                        s
                    };
                }
            }
            cur = next;
        }
        *out = cur;
    }
}

impl CpuMlp {
    /// [`CpuMlp::forward`] by the fused path's arithmetic.
    fn forward_fast(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        use mecbench_nn::cpu;
        let mut cur: Vec<f32> = x.to_vec();
        let mut next = Vec::new();
        let last = self.layers.len() - 1;
        for (li, (w, b, inp, outp)) in self.layers.iter().enumerate() {
            next.clear();
            next.resize(rows * outp, 0.0);
            cpu::dense(w, b, &cur, rows, *inp, &mut next);
            if li < last {
                match self.act {
                    Activation::Tanh => cpu::tanh_slice(&mut next),
                    Activation::Relu => next.iter_mut().for_each(|v| *v = v.max(0.0)),
                }
            }
            std::mem::swap(&mut cur, &mut next);
        }
        *out = cur;
    }
}

/// The actor (the Gaussian's mean, `ad` outputs) and the vector critic (`m` outputs) as one
/// [`StackedMlp`] of two members under `ac`: member 0 is the actor, member 1 the critic, both
/// `od -> hidden -> max(ad, m)`; the columns past a member's own outputs are never used (their
/// gradients are zero). They are still two separate networks, with the same layers and
/// initialisation as two `Mlp`s, but one batched product per layer evaluates both: about half
/// the libtorch calls forward and backward, which is what a small network's update costs on a
/// CPU (docs/design.md, "Speed floor").
pub(crate) struct ActorCritic {
    net: StackedMlp,
    ad: i64,
    m: i64,
    out: i64,
}

impl ActorCritic {
    /// The variable prefix.
    pub(crate) const PREFIX: &'static str = "ac";

    /// The two members under [`ActorCritic::PREFIX`] of `vs`, with PyTorch's creation values.
    pub(crate) fn new(vs: &VarStore, dims: Dims, hidden: &[usize], act: Activation) -> Self {
        let out = dims.ad.max(dims.m);
        let net = StackedMlp::new(&(vs.root() / Self::PREFIX), 2, dims.od, hidden, out, act);
        ActorCritic {
            net,
            ad: dims.ad as i64,
            m: dims.m as i64,
            out: out as i64,
        }
    }

    /// Means `[B, ad]` and values `[B, m]` of observations `[B, od]`.
    pub(crate) fn forward(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let y = self.net.forward(obs);
        let take = |k: i64, w: i64| {
            let t = y.select(0, k);
            if w == self.out {
                t
            } else {
                t.narrow(1, 0, w)
            }
        };
        (take(0, self.ad), take(1, self.m))
    }

    /// The values alone.
    pub(crate) fn values(&self, obs: &Tensor) -> Tensor {
        self.forward(obs).1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mecbench_sdk::SimRng;
    use rand::SeedableRng;
    use tch::Device;

    /// The CPU copy computes the actor member of the stacked network; the critic member is a
    /// network of its own (its outputs differ), and an actor with more outputs than the critic
    /// (ad 3 > m 2) keeps exactly its own.
    #[test]
    fn cpu_forward_matches_libtorch() {
        let vs = VarStore::new(Device::Cpu);
        let dims = Dims { od: 3, ad: 3, m: 2 };
        let ac = ActorCritic::new(&vs, dims, &[5, 4], Activation::Tanh);
        snn::seeded_init(&vs, &mut SimRng::seed_from_u64(1), &[], 1.0);
        let cpu = CpuMlp::from_stacked(&vs, ActorCritic::PREFIX, 0, 3, 3, Activation::Tanh, true)
            .unwrap();
        let x = [0.1f32, -0.5, 2.0, 1.0, 0.0, -1.0];
        let mut out = Vec::new();
        cpu.forward(&x, 2, &mut out);
        let (mean, values) = ac.forward(&snn::matrix(&x, 2, 3, Device::Cpu));
        assert_eq!((mean.size(), values.size()), (vec![2, 3], vec![2, 2]));
        let t = snn::to_vec(&mean);
        assert_eq!(out.len(), 6);
        for (a, b) in out.iter().zip(&t) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        let critic =
            CpuMlp::from_stacked(&vs, ActorCritic::PREFIX, 1, 3, 2, Activation::Tanh, true)
                .unwrap();
        critic.forward(&x, 2, &mut out);
        let v = snn::to_vec(&values);
        for (a, b) in out.iter().zip(&v) {
            assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        }
        assert_ne!(&t[..2], &v[..2]);
    }
}
