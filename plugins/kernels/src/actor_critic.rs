//! The CPU backend of [`mecbench_backend::ActorCritics`]: one agent's actor and critic, the two
//! members of a stacked MLP whose parameters lie in one flat buffer ([`crate::cpu::LayerAt`]),
//! with its Adam state ([`AdamState`]), forward and backward by [`CpuNet`]. A population of
//! several agents is several of these, trained side by side on the thread pool: each agent's
//! step is its own computation, so it ends bit for bit as it would alone.
//!
//! The learners take an agent's parameters out of libtorch's layout ([`CpuActorCritic::new`]);
//! a crate without libtorch (a plugin's learner) lays out a fresh agent with
//! [`stacked_layout`], draws its parameters in that order, and builds it with
//! [`CpuActorCritic::fresh`].

use crate::cpu::{AdamState, CpuNet, LayerAt};
use crate::Activation;
use mecbench_backend::{AcDims, AcGrads, AcOutputs, ActorCritics, AdamStep};
use std::ops::Range;

/// The member of the stacked MLP that is the actor (the policy's means).
pub const ACTOR: usize = 0;
/// The member of the stacked MLP that is the critic (the values).
pub const CRITIC: usize = 1;

/// Where a fresh agent's parameters lie in its flat buffer ([`stacked_layout`]): the stacked
/// MLP's layers, input to output, the log-std's place, and the buffer's length.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StackedLayout {
    /// The networks' dimensions.
    pub dims: AcDims,
    /// The layers, input to output, two members each ([`ACTOR`], [`CRITIC`]).
    pub layers: Vec<LayerAt>,
    /// Where the log-std's `ad` values start, if the agent has one.
    pub log_std_at: Option<usize>,
    /// The parameters in all.
    pub len: usize,
}

impl StackedLayout {
    /// The weights of `member` in layer `layer`: `inp x out`, row-major (input by input).
    pub fn weights(&self, layer: usize, member: usize) -> Range<usize> {
        let at = self.layers[layer];
        let n = at.inp * at.out;
        at.w + member * n..at.w + (member + 1) * n
    }

    /// The biases of `member` in layer `layer`: `out` values.
    pub fn biases(&self, layer: usize, member: usize) -> Range<usize> {
        let at = self.layers[layer];
        at.b + member * at.out..at.b + (member + 1) * at.out
    }
}

/// The layout of an actor-critic of dimensions `dims` whose actor and critic are the two members
/// of a stacked MLP `od -> hidden.. -> max(ad, m)` (the actor's means are its member's first
/// `ad` outputs, the critic's values its first `m`; the rest are never read and get no
/// gradient), in one flat buffer: layer by layer, input to output, the weights `[2, in, out]`
/// then the biases `[2, 1, out]` (member-major, row-major within a member), then, with
/// `log_std`, the log-std's `ad` values. This is the order [`CpuActorCritic::fresh`] takes the
/// parameters in; any order of [`LayerAt`]s works with [`CpuActorCritic::new`].
pub fn stacked_layout(dims: AcDims, hidden: &[usize], log_std: bool) -> StackedLayout {
    let mut widths = vec![dims.od];
    widths.extend_from_slice(hidden);
    widths.push(dims.ad.max(dims.m));
    let mut len = 0;
    let layers = widths
        .windows(2)
        .map(|io| {
            let (inp, out) = (io[0], io[1]);
            let w = len;
            let b = w + 2 * inp * out;
            len = b + 2 * out;
            LayerAt { w, b, inp, out }
        })
        .collect();
    let log_std_at = log_std.then_some(len);
    if log_std {
        len += dims.ad;
    }
    StackedLayout {
        dims,
        layers,
        log_std_at,
        len,
    }
}

/// One agent's actor (member 0) and critic (member 1) over one [`AdamState`] (see the module
/// documentation).
#[derive(Clone, Debug)]
pub struct CpuActorCritic {
    actor: CpuNet,
    critic: CpuNet,
    /// Parameters, gradients and moments, in the agent's flat order.
    pub st: AdamState,
    /// Outputs of the stacked networks' last layer (max(ad, m)).
    out: usize,
    /// Where the log-std lies in the flat buffer, for an agent that has one.
    log_std_at: Option<usize>,
    dims: AcDims,
    /// Adam's beta1, beta2 and epsilon.
    betas: (f64, f64, f64),
    /// The output gradients of a step, rows x out each.
    dy: [Vec<f32>; 2],
}

impl CpuActorCritic {
    /// An agent over `layers` (the stacked layers, input to output, two members each) with
    /// hidden activation `act`, its Adam state `st` and Adam's `(beta1, beta2, eps)`; the
    /// log-std at `log_std_at` in the flat buffer, if it has one.
    pub fn new(
        layers: Vec<LayerAt>,
        act: Activation,
        st: AdamState,
        log_std_at: Option<usize>,
        dims: AcDims,
        betas: (f64, f64, f64),
    ) -> CpuActorCritic {
        CpuActorCritic {
            out: layers.last().map_or(0, |l| l.out),
            actor: CpuNet::new(layers.clone(), act),
            critic: CpuNet::new(layers, act),
            st,
            log_std_at,
            dims,
            betas,
            dy: [Vec::new(), Vec::new()],
        }
    }

    /// A fresh agent: the networks of `layout` ([`stacked_layout`]) with hidden activation
    /// `act`, its parameters `params` (in the layout's order), Adam's moments zero and no step
    /// taken, Adam's `(beta1, beta2, eps)` as given (PyTorch's defaults: `(0.9, 0.999, 1e-8)`).
    ///
    /// # Panics
    ///
    /// If `params` does not hold `layout.len` values.
    pub fn fresh(
        layout: StackedLayout,
        act: Activation,
        params: Vec<f32>,
        betas: (f64, f64, f64),
    ) -> CpuActorCritic {
        assert_eq!(
            params.len(),
            layout.len,
            "CpuActorCritic::fresh: {} parameters for a layout of {}",
            params.len(),
            layout.len
        );
        let st = AdamState::fresh(params);
        CpuActorCritic::new(
            layout.layers,
            act,
            st,
            layout.log_std_at,
            layout.dims,
            betas,
        )
    }

    /// The first `w` columns of each row of a last-layer output.
    fn columns(y: &[f32], out: usize, w: usize) -> Vec<f32> {
        y.chunks_exact(out)
            .flat_map(move |r| r[..w].iter().copied())
            .collect()
    }

    /// The means and values of `rows` rows `x`.
    fn run(&mut self, x: &[f32], rows: usize, actor: bool, critic: bool) -> AcOutputs {
        let AcDims { ad, m, .. } = self.dims;
        let out = self.out;
        let mut o = AcOutputs::default();
        if actor {
            let y = self.actor.forward(&self.st.params, 0, x, rows);
            o.means.push(Self::columns(y, out, ad));
        }
        if critic {
            let y = self.critic.forward(&self.st.params, 1, x, rows);
            o.values.push(Self::columns(y, out, m));
        }
        o
    }

    /// `g` (rows x w) as a last-layer output gradient (rows x out, zero past w) in `dy`.
    fn pad(g: &[f32], rows: usize, w: usize, out: usize, dy: &mut Vec<f32>) {
        dy.clear();
        dy.resize(rows * out, 0.0);
        for r in 0..rows {
            dy[r * out..r * out + w].copy_from_slice(&g[r * w..(r + 1) * w]);
        }
    }
}

impl ActorCritics for CpuActorCritic {
    fn agents(&self) -> usize {
        1
    }

    fn dims(&self) -> AcDims {
        self.dims
    }

    fn evaluate(&mut self, x: &[&[f32]], rows: usize, actor: bool, critic: bool) -> AcOutputs {
        self.run(x[0], rows, actor, critic)
    }

    fn forward(&mut self, x: &[&[f32]], rows: usize, critic: bool) -> AcOutputs {
        self.run(x[0], rows, true, critic)
    }

    fn log_std(&self) -> Option<Vec<Vec<f32>>> {
        self.log_std_at
            .map(|at| vec![self.st.params[at..at + self.dims.ad].to_vec()])
    }

    fn step(&mut self, x: &[&[f32]], rows: usize, grads: &AcGrads<'_>, step: &AdamStep<'_>) {
        let AcDims { ad, m, .. } = self.dims;
        let out = self.out;
        self.st.zero_grad();
        let [dy_actor, dy_critic] = &mut self.dy;
        Self::pad(&grads.dmean[0], rows, ad, out, dy_actor);
        let st = &mut self.st;
        self.actor
            .backward(&st.params, 0, x[0], rows, dy_actor, &mut st.grads);
        if let Some(dv) = grads.dvalue {
            Self::pad(&dv[0], rows, m, out, dy_critic);
            self.critic
                .backward(&st.params, 1, x[0], rows, dy_critic, &mut st.grads);
        }
        if let (Some(at), Some(dls)) = (self.log_std_at, grads.dlog_std) {
            self.st.grads[at..at + ad].copy_from_slice(&dls[0]);
        }
        if let Some(max) = step.max_grad_norm {
            self.st.clip_grad_norm(max);
        }
        let (b1, b2, eps) = self.betas;
        self.st.step(step.lr[0], b1, b2, eps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cpu::tanh;
    use mecbench_backend::heads::squared_error;

    const DIMS: AcDims = AcDims { od: 3, ad: 2, m: 1 };

    /// Parameters `0.1 sin(k)`, k the index: every one different.
    fn params(n: usize) -> Vec<f32> {
        (0..n).map(|k| 0.1 * (k as f32).sin()).collect()
    }

    #[test]
    fn the_stacked_layout_tiles_the_buffer_layer_by_layer() {
        let l = stacked_layout(DIMS, &[4, 5], true);
        let shapes: Vec<(usize, usize)> = l.layers.iter().map(|a| (a.inp, a.out)).collect();
        assert_eq!(shapes, [(3, 4), (4, 5), (5, 2)]);
        // Weights then biases per layer, actor then critic, then the log-std.
        let mut ranges = Vec::new();
        for k in 0..3 {
            ranges.push(l.weights(k, ACTOR));
            ranges.push(l.weights(k, CRITIC));
            ranges.push(l.biases(k, ACTOR));
            ranges.push(l.biases(k, CRITIC));
        }
        ranges.push(l.log_std_at.unwrap()..l.log_std_at.unwrap() + DIMS.ad);
        let mut next = 0;
        for r in &ranges {
            assert_eq!(r.start, next, "{ranges:?}");
            next = r.end;
        }
        assert_eq!(next, l.len);
        assert_eq!(l.len, 2 * (3 * 4 + 4 + 4 * 5 + 5 + 5 * 2 + 2) + 2);
        // Without a log-std, and a critic wider than the actor: the last layer is m wide.
        let l = stacked_layout(AcDims { od: 2, ad: 1, m: 3 }, &[], false);
        assert_eq!(
            l.layers,
            [LayerAt {
                w: 0,
                b: 12,
                inp: 2,
                out: 3
            }]
        );
        assert_eq!((l.log_std_at, l.len), (None, 18));
    }

    /// Member `member` of the stacked tanh MLP in `p` (laid out as `l`) on one row `x`, by
    /// hand.
    fn by_hand(l: &StackedLayout, p: &[f32], member: usize, x: &[f32]) -> Vec<f32> {
        let mut h = x.to_vec();
        for (k, at) in l.layers.iter().enumerate() {
            let (w, b) = (&p[l.weights(k, member)], &p[l.biases(k, member)]);
            let mut y: Vec<f32> = (0..at.out)
                .map(|o| b[o] + (0..at.inp).map(|i| h[i] * w[i * at.out + o]).sum::<f32>())
                .collect();
            if k + 1 < l.layers.len() {
                y.iter_mut().for_each(|v| *v = tanh(*v));
            }
            h = y;
        }
        h
    }

    #[test]
    fn a_fresh_agent_runs_its_layout_with_a_zero_adam_state() {
        let l = stacked_layout(DIMS, &[4, 5], true);
        let p = params(l.len);
        let mut ac =
            CpuActorCritic::fresh(l.clone(), Activation::Tanh, p.clone(), (0.9, 0.999, 1e-8));
        assert_eq!(ac.st.params, p);
        assert_eq!(
            (ac.st.steps, ac.st.m.len(), ac.st.v.len()),
            (0, l.len, l.len)
        );
        assert!(ac.st.m.iter().chain(&ac.st.v).all(|&v| v == 0.0));
        assert_eq!((ac.agents(), ac.dims()), (1, DIMS));
        let at = l.log_std_at.unwrap();
        assert_eq!(ac.log_std(), Some(vec![p[at..at + 2].to_vec()]));
        let x = [0.5f32, -1.0, 2.0, 0.1, 0.2, -0.3];
        let out = ac.evaluate(&[&x], 2, true, true);
        for r in 0..2 {
            let row = &x[r * 3..(r + 1) * 3];
            let (mean, value) = (by_hand(&l, &p, ACTOR, row), by_hand(&l, &p, CRITIC, row));
            for (j, want) in mean[..2].iter().enumerate() {
                assert!((out.means[0][r * 2 + j] - want).abs() < 1e-6, "{out:?}");
            }
            assert!((out.values[0][r] - value[0]).abs() < 1e-6, "{out:?}");
        }
    }

    #[test]
    #[should_panic(expected = "10 parameters for a layout of")]
    fn fresh_refuses_parameters_of_another_length() {
        let l = stacked_layout(DIMS, &[4], false);
        CpuActorCritic::fresh(l, Activation::Tanh, vec![0.0; 10], (0.9, 0.999, 1e-8));
    }

    /// Mean squared errors of the means and values of `ac` on `x` (2 rows) against `t`.
    fn errors(ac: &mut CpuActorCritic, x: &[f32], t: &[f32]) -> (f32, f32) {
        let out = ac.evaluate(&[x], 2, true, true);
        let se = |y: &[f32], t: &[f32]| y.iter().zip(t).map(|(a, b)| (a - b).powi(2)).sum::<f32>();
        (se(&out.means[0], &t[..4]), se(&out.values[0], &t[4..]))
    }

    #[test]
    fn steps_fit_both_networks_and_without_a_value_gradient_the_critic_stays() {
        let l = stacked_layout(DIMS, &[8], true);
        let fresh = CpuActorCritic::fresh(
            l.clone(),
            Activation::Tanh,
            params(l.len),
            (0.9, 0.999, 1e-8),
        );
        let x = [0.5f32, -1.0, 2.0, 0.1, 0.2, -0.3];
        // Targets: two means per row, then one value per row.
        let t = [0.3f32, -0.2, 0.1, 0.4, 1.0, -0.5];
        let step = AdamStep {
            lr: &[1e-2],
            max_grad_norm: Some(1.0),
        };
        let (mut dm, mut dv) = ([vec![0f32; 4]], [vec![0f32; 2]]);
        let mut sum = 0.0;
        // Both networks regress on their targets.
        let mut ac = fresh.clone();
        let before = errors(&mut ac, &x, &t);
        for _ in 0..50 {
            let out = ac.forward(&[&x], 2, true);
            squared_error(&out.means[0], &t[..4], 0.5, &mut dm[0], &mut sum);
            squared_error(&out.values[0], &t[4..], 0.5, &mut dv[0], &mut sum);
            let g = AcGrads {
                dmean: &dm,
                dvalue: Some(&dv),
                dlog_std: Some(&[vec![0.1, -0.1]]),
            };
            ac.step(&[&x], 2, &g, &step);
        }
        let after = errors(&mut ac, &x, &t);
        assert!(
            after.0 < 0.1 * before.0 && after.1 < 0.1 * before.1,
            "{before:?} -> {after:?}"
        );
        assert_eq!(ac.st.steps, 50);
        // The log-std took its gradient: the first value's, 0.1, moved it down.
        let (at, ls0) = (
            l.log_std_at.unwrap(),
            fresh.st.params[l.log_std_at.unwrap()],
        );
        assert!(ac.st.params[at] < ls0, "{} from {ls0}", ac.st.params[at]);
        // With `dvalue: None` only the actor (and the log-std) moves.
        let mut ac = fresh.clone();
        let out = ac.forward(&[&x], 2, true);
        squared_error(&out.means[0], &t[..4], 0.5, &mut dm[0], &mut sum);
        let g = AcGrads {
            dmean: &dm,
            dvalue: None,
            dlog_std: None,
        };
        ac.step(&[&x], 2, &g, &step);
        for k in 0..l.layers.len() {
            for r in [l.weights(k, CRITIC), l.biases(k, CRITIC)] {
                assert_eq!(ac.st.params[r.clone()], fresh.st.params[r]);
            }
        }
        assert_ne!(
            ac.st.params[l.weights(0, ACTOR)],
            fresh.st.params[l.weights(0, ACTOR)]
        );
    }
}
