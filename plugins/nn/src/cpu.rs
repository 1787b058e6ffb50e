//! A member of a stacked MLP (see [`crate::nn::StackedMlp`]), forward and backward, and Adam, in
//! plain Rust on the CPU: the fused path of the on-policy learners' update where libtorch's
//! kernels are its vectorised ones (not [`crate::nn::portable_kernels`]) and the device is the
//! CPU.
//!
//! Why: a 64-64 network's minibatch of 64 rows is about 2.6 MFLOP a layer, and libtorch spends
//! more time dispatching, recording autograd and running one small elementwise kernel after
//! another than multiplying (docs/design.md, "Arithmetic limit"). Here a whole minibatch step is
//! straight-line Rust over buffers allocated once: the matrix products go to `matrixmultiply`
//! through nalgebra's `gemm` (its AVX2 + FMA kernel, picked at run time: the same rate as MKL's
//! `sgemm` on these shapes, measured), the narrow output layer to dot products of 8 lanes, and
//! `tanh` to a rational interpolant that vectorises.
//!
//! The arithmetic is not libtorch's: results agree with it to float tolerance (tested), and,
//! like libtorch's vectorised kernels, depend on the CPU's instruction set through
//! `matrixmultiply`. In the reproducible mode (`ATEN_CPU_CAPABILITY=default`,
//! `MKL_CBWR=COMPATIBLE`) the products go to [`crate::exact`] instead, and nothing else here
//! depends on the CPU: the 8-lane dot products and the tanh fix their order of operations in
//! code, and Rust never fuses a multiply and an add.

use crate::nn::Activation;
use nalgebra::{DMatrixView, DMatrixViewMut, Dyn};

/// Row-major `C[m, n] = A B + beta C` where `A` is `[m, k]` (stored `[k, m]` when `at`) and
/// `B` is `[k, n]` (stored `[n, k]` when `bt`): nalgebra's column-major `C^T = B^T A^T`, which
/// calls `matrixmultiply` when every dimension exceeds 5 (a plain loop otherwise). `beta == 0`
/// never reads `C`. Where libtorch runs its portable kernels ([`crate::nn::portable_kernels`]:
/// the reproducible mode, or a CPU without AVX2 and FMA) it is [`crate::exact::gemm`] instead,
/// whose bits do not depend on the CPU.
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    m: usize,
    k: usize,
    n: usize,
    a: &[f32],
    at: bool,
    b: &[f32],
    bt: bool,
    beta: f32,
    c: &mut [f32],
) {
    if crate::nn::portable_kernels() {
        return crate::exact::gemm(m, k, n, a, at, b, bt, beta, c);
    }
    if m == 0 || n == 0 {
        return;
    }
    let c = &mut c[..m * n];
    if k == 0 {
        c.iter_mut().for_each(|x| *x *= beta);
        return;
    }
    if m.min(k).min(n) <= 5 {
        // nalgebra's own loops for small dimensions index past strided views (its debug
        // checks abort): a plain loop here.
        let av = |i: usize, kk: usize| if at { a[kk * m + i] } else { a[i * k + kk] };
        let bv = |kk: usize, j: usize| if bt { b[j * k + kk] } else { b[kk * n + j] };
        for i in 0..m {
            let row = &mut c[i * n..(i + 1) * n];
            if beta == 0.0 {
                row.iter_mut().for_each(|x| *x = 0.0);
            } else {
                row.iter_mut().for_each(|x| *x *= beta);
            }
            for kk in 0..k {
                let aik = av(i, kk);
                for (j, x) in row.iter_mut().enumerate() {
                    *x += aik * bv(kk, j);
                }
            }
        }
        return;
    }
    let (brs, bcs) = if bt { (k, 1) } else { (1, n) };
    let (ars, acs) = if at { (m, 1) } else { (1, k) };
    let bv = DMatrixView::<f32, Dyn, Dyn>::from_slice_with_strides(&b[..k * n], n, k, brs, bcs);
    let av = DMatrixView::<f32, Dyn, Dyn>::from_slice_with_strides(&a[..m * k], k, m, ars, acs);
    let mut cv = DMatrixViewMut::<f32, Dyn, Dyn>::from_slice_with_strides_mut(c, n, m, 1, n);
    cv.gemm(1.0, &bv, &av, beta);
}

/// The dot product of two slices of one length, in 8 lanes (then summed lane by lane), so that
/// the compiler vectorises it without reordering what the code says.
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let mut acc = [0f32; 8];
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let tail: f32 = ca
        .remainder()
        .iter()
        .zip(cb.remainder())
        .map(|(x, y)| x * y)
        .sum();
    for (x, y) in ca.zip(cb) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    let pairs = [
        acc[0] + acc[4],
        acc[1] + acc[5],
        acc[2] + acc[6],
        acc[3] + acc[7],
    ];
    (pairs[0] + pairs[2]) + (pairs[1] + pairs[3]) + tail
}

/// `y += alpha x`.
fn axpy(alpha: f32, x: &[f32], y: &mut [f32]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += alpha * x;
    }
}

/// tanh in single precision by the 13/6-degree rational interpolant on [-9, 9] whose
/// coefficients Eigen publishes (`generic_fast_tanh_float`; outside that range tanh is +-1 in
/// f32): within a few ulp of the correctly rounded value (tested against f64), and it
/// vectorises, where libm's `tanhf` is a call per value.
#[inline]
pub fn tanh(x: f32) -> f32 {
    const A: [f32; 7] = [
        4.893_524_6e-3,
        6.372_619_3e-4,
        1.485_722_4e-5,
        5.122_297e-8,
        -8.604_672e-11,
        2.000_188e-13,
        -2.760_768_5e-16,
    ];
    const B: [f32; 4] = [4.893_525e-3, 2.268_434_6e-3, 1.185_347_1e-4, 1.198_258_4e-6];
    let x = x.clamp(-9.0, 9.0);
    let x2 = x * x;
    let mut p = A[6];
    for &a in A[..6].iter().rev() {
        p = p * x2 + a;
    }
    let p = p * x;
    let q = ((B[3] * x2 + B[2]) * x2 + B[1]) * x2 + B[0];
    // Below 4e-4 tanh(x) rounds to x in f32.
    // Near +-9 the quotient overshoots 1 by an ulp: clamped.
    if x.abs() < 4e-4 {
        x
    } else {
        (p / q).clamp(-1.0, 1.0)
    }
}

/// Where one layer of a stacked MLP lies in a flat parameter buffer: weights `[k, in, out]`
/// from `w`, biases `[k, 1, out]` from `b` (member-major, row-major within a member).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LayerAt {
    /// Offset of the weights.
    pub w: usize,
    /// Offset of the biases.
    pub b: usize,
    /// Inputs.
    pub inp: usize,
    /// Outputs.
    pub out: usize,
}

/// Layers at most this wide take the dot-product path, not `gemm`.
const NARROW: usize = 8;

/// One member of a stacked MLP whose parameters lie in a flat buffer (see [`LayerAt`]): the
/// buffers of a forward pass and the forward and backward pass over `rows` rows.
#[derive(Clone, Debug)]
pub struct CpuNet {
    layers: Vec<LayerAt>,
    act: Activation,
    /// Each layer's output (after the activation for hidden layers), rows x out.
    outs: Vec<Vec<f32>>,
    /// Two row buffers for the backward pass.
    d: [Vec<f32>; 2],
    /// A narrow layer's weights (or their gradient) transposed, out x in.
    wt: Vec<f32>,
}

impl CpuNet {
    /// A member over `layers` (in order, input to output) with hidden activation `act`.
    pub fn new(layers: Vec<LayerAt>, act: Activation) -> CpuNet {
        CpuNet {
            outs: vec![Vec::new(); layers.len()],
            layers,
            act,
            d: [Vec::new(), Vec::new()],
            wt: Vec::new(),
        }
    }

    /// The output of the last forward pass, rows x out of the last layer.
    pub fn output(&self) -> &[f32] {
        self.outs.last().map(Vec::as_slice).unwrap_or(&[])
    }

    /// The outputs of member `member` of the network in `params` for `rows` input rows `x`
    /// (row-major); kept for [`CpuNet::backward`], and returned.
    pub fn forward(&mut self, params: &[f32], member: usize, x: &[f32], rows: usize) -> &[f32] {
        let last = self.layers.len() - 1;
        for (l, at) in self.layers.iter().enumerate() {
            let (inp, out) = (at.inp, at.out);
            let w = &params[at.w + member * inp * out..at.w + (member + 1) * inp * out];
            let b = &params[at.b + member * out..at.b + (member + 1) * out];
            let (done, rest) = self.outs.split_at_mut(l);
            let input: &[f32] = if l == 0 { x } else { &done[l - 1] };
            let y = &mut rest[0];
            y.resize(rows * out, 0.0);
            if out <= NARROW {
                transpose_into(w, inp, out, &mut self.wt);
                for r in 0..rows {
                    let xr = &input[r * inp..(r + 1) * inp];
                    for j in 0..out {
                        y[r * out + j] = dot(xr, &self.wt[j * inp..(j + 1) * inp]) + b[j];
                    }
                }
            } else {
                gemm(rows, inp, out, input, false, w, false, 0.0, y);
                for yr in y.chunks_exact_mut(out) {
                    for (v, bj) in yr.iter_mut().zip(b) {
                        *v += bj;
                    }
                }
            }
            if l < last {
                match self.act {
                    Activation::Tanh => y.iter_mut().for_each(|v| *v = tanh(*v)),
                    Activation::Relu => y.iter_mut().for_each(|v| *v = v.max(0.0)),
                }
            }
        }
        self.output()
    }

    /// Adds the gradient of the last [`CpuNet::forward`] (of member `member`, inputs `x`) for
    /// the output gradient `dy` (rows x out) into `grads` (laid out as `params`).
    pub fn backward(
        &mut self,
        params: &[f32],
        member: usize,
        x: &[f32],
        rows: usize,
        dy: &[f32],
        grads: &mut [f32],
    ) {
        self.backward_into(params, member, x, rows, dy, Some(grads), None);
    }

    /// [`CpuNet::backward`] where `grads`, when given, receives the parameters' gradient and
    /// `dx`, when given, is set to the gradient of the inputs (rows x in of the first layer).
    /// Without `grads` no parameter gradient is computed (a frozen network, e.g. the critic
    /// in an actor's loss).
    #[allow(clippy::too_many_arguments)]
    pub fn backward_into(
        &mut self,
        params: &[f32],
        member: usize,
        x: &[f32],
        rows: usize,
        dy: &[f32],
        mut grads: Option<&mut [f32]>,
        dx: Option<&mut Vec<f32>>,
    ) {
        let want_dx = dx.is_some();
        let [cur, next] = &mut self.d;
        cur.clear();
        cur.extend_from_slice(&dy[..rows * self.layers.last().map_or(0, |l| l.out)]);
        for l in (0..self.layers.len()).rev() {
            let at = self.layers[l];
            let (inp, out) = (at.inp, at.out);
            let input: &[f32] = if l == 0 { x } else { &self.outs[l - 1] };
            let gw = at.w + member * inp * out;
            let gb = at.b + member * out;
            let w = &params[gw..gw + inp * out];
            if let Some(grads) = grads.as_deref_mut() {
                // The bias gradient: the column sums of the layer's output gradient.
                {
                    let db = &mut grads[gb..gb + out];
                    for dr in cur.chunks_exact(out) {
                        axpy(1.0, dr, db);
                    }
                }
                Self::weight_grad(
                    &mut self.wt,
                    input,
                    cur,
                    rows,
                    inp,
                    out,
                    &mut grads[gw..gw + inp * out],
                );
            }
            if l == 0 && !want_dx {
                break;
            }
            // The input gradient dx = dy W^T, then through the previous layer's activation.
            next.resize(rows * inp, 0.0);
            if out <= NARROW {
                next.iter_mut().for_each(|v| *v = 0.0);
                transpose_into(w, inp, out, &mut self.wt);
                for r in 0..rows {
                    let nr = &mut next[r * inp..(r + 1) * inp];
                    for j in 0..out {
                        let g = cur[r * out + j];
                        if g != 0.0 {
                            axpy(g, &self.wt[j * inp..(j + 1) * inp], nr);
                        }
                    }
                }
            } else {
                gemm(rows, out, inp, cur, false, w, true, 0.0, next);
            }
            if l == 0 {
                break;
            }
            let h = &self.outs[l - 1];
            match self.act {
                Activation::Tanh => {
                    for (g, y) in next.iter_mut().zip(h) {
                        *g *= 1.0 - y * y;
                    }
                }
                Activation::Relu => {
                    for (g, y) in next.iter_mut().zip(h) {
                        if *y <= 0.0 {
                            *g = 0.0;
                        }
                    }
                }
            }
            std::mem::swap(cur, next);
        }
        if let Some(dx) = dx {
            dx.clear();
            dx.extend_from_slice(next);
        }
    }

    /// Adds the weight gradient `x^T dy` of one layer (`x` rows x inp, `dy` rows x out) into
    /// `dw` (inp x out).
    fn weight_grad(
        wt: &mut Vec<f32>,
        input: &[f32],
        cur: &[f32],
        rows: usize,
        inp: usize,
        out: usize,
        dw: &mut [f32],
    ) {
        if out <= NARROW {
            // dW^T[j, :] = sum_r dy[r, j] x[r, :]
            wt.clear();
            wt.resize(out * inp, 0.0);
            for r in 0..rows {
                let xr = &input[r * inp..(r + 1) * inp];
                for j in 0..out {
                    let g = cur[r * out + j];
                    if g != 0.0 {
                        axpy(g, xr, &mut wt[j * inp..(j + 1) * inp]);
                    }
                }
            }
            for j in 0..out {
                for i in 0..inp {
                    dw[i * out + j] += wt[j * inp + i];
                }
            }
        } else {
            gemm(inp, rows, out, input, true, cur, false, 1.0, dw);
        }
    }
}

/// `w` (`[inp, out]` row-major) transposed into `wt` (`[out, inp]`).
fn transpose_into(w: &[f32], inp: usize, out: usize, wt: &mut Vec<f32>) {
    wt.resize(out * inp, 0.0);
    for i in 0..inp {
        for j in 0..out {
            wt[j * inp + i] = w[i * out + j];
        }
    }
}

/// Adam's state as plain values: parameters, gradients and both moments, one flat order (that
/// of [`crate::optim::FlatAdam`]), and the steps taken.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AdamState {
    /// Parameters.
    pub params: Vec<f32>,
    /// Gradients of the current step.
    pub grads: Vec<f32>,
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
    /// Steps taken (the bias corrections' t).
    pub steps: u64,
}

impl AdamState {
    /// Sets every gradient to zero.
    pub fn zero_grad(&mut self) {
        self.grads.iter_mut().for_each(|g| *g = 0.0);
    }

    /// Scales the gradients so that their joint norm is at most `max` (PyTorch's
    /// `clip_grad_norm_`, as [`crate::optim::FlatAdam::clip_grad_norm`]).
    pub fn clip_grad_norm(&mut self, max: f64) {
        let sq: f64 = self
            .grads
            .chunks(1024)
            .map(|c| f64::from(dot(c, c)))
            .sum::<f64>();
        let coef = max / (sq.sqrt() + 1e-6);
        if coef < 1.0 {
            let c = coef as f32;
            self.grads.iter_mut().for_each(|g| *g *= c);
        }
    }

    /// One Adam step of size `lr` (betas, eps as given), with libtorch's bias corrections, as
    /// [`crate::optim::FlatAdam::step`].
    pub fn step(&mut self, lr: f64, beta1: f64, beta2: f64, eps: f64) {
        self.steps += 1;
        let t = self.steps as i32;
        let bc1 = 1.0 - beta1.powi(t);
        let bc2 = 1.0 - beta2.powi(t);
        let (w1, w2) = ((1.0 - beta1) as f32, (1.0 - beta2) as f32);
        let scale = (-lr / bc1) as f32;
        let inv_bc2 = (1.0 / bc2.sqrt()) as f32;
        let eps = eps as f32;
        for (((p, g), m), v) in self
            .params
            .iter_mut()
            .zip(&self.grads)
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            *m += w1 * (g - *m);
            *v += w2 * (g * g - *v);
            *p += scale * *m / (v.sqrt() * inv_bc2 + eps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_is_within_a_few_ulp_of_the_f64_value() {
        // The interpolant's published accuracy: "a couple of ulp" on [-9, 9].
        let mut worst = 0f64;
        let mut x = -10.0f32;
        while x < 10.0 {
            let exact = f64::from(x).tanh();
            let got = f64::from(tanh(x));
            let ulp = f64::from(f32::EPSILON) * exact.abs().max(f64::from(f32::MIN_POSITIVE));
            worst = worst.max((got - exact).abs() / ulp);
            x += 1.0e-3;
        }
        assert!(worst <= 4.0, "worst error {worst} ulp");
        assert_eq!(tanh(0.0), 0.0);
        assert_eq!(tanh(20.0), 1.0);
        assert_eq!(tanh(-20.0), -1.0);
    }

    #[test]
    fn gemm_matches_the_triple_loop_in_every_layout() {
        // Wide shapes (matrixmultiply) and ones with a dimension of 5 or less (nalgebra's
        // own loops there: the off-policy critics' input gradient, 5 inputs wide).
        for (m, k, n) in [(7, 9, 11), (64, 16, 5), (3, 16, 12), (7, 4, 9), (2, 3, 1)] {
            gemm_case(m, k, n);
        }
    }

    fn gemm_case(m: usize, k: usize, n: usize) {
        let a: Vec<f32> = (0..m * k).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..k * n).map(|i| (i as f32 * 0.11).cos()).collect();
        let at: Vec<f32> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect();
        let bt: Vec<f32> = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect();
        let mut want = vec![0f32; m * n];
        for i in 0..m {
            for j in 0..n {
                want[i * n + j] = (0..k).map(|kk| a[i * k + kk] * b[kk * n + j]).sum::<f32>() + 1.0;
            }
        }
        for (aa, ta) in [(&a, false), (&at, true)] {
            for (bb, tb) in [(&b, false), (&bt, true)] {
                let mut c = vec![1f32; m * n];
                gemm(m, k, n, aa, ta, bb, tb, 1.0, &mut c);
                for (x, y) in c.iter().zip(&want) {
                    assert!((x - y).abs() < 1e-5, "{ta} {tb}: {x} against {y}");
                }
            }
        }
    }

    /// A stacked network of 2 members, 7 -> 16 -> 12 -> 3, seeded, its flat Adam and the
    /// layout of its layers in Adam's buffer (name order: l0.bias, l0.weight, l1..., l2...).
    fn stacked(
        act: Activation,
    ) -> (
        tch::nn::VarStore,
        crate::nn::StackedMlp,
        crate::optim::FlatAdam,
        Vec<LayerAt>,
    ) {
        use rand::SeedableRng;
        let vs = tch::nn::VarStore::new(tch::Device::Cpu);
        let net = crate::nn::StackedMlp::new(&(vs.root() / "ac"), 2, 7, &[16, 12], 3, act);
        let mut rng = mecbench_sdk::SimRng::seed_from_u64(11);
        crate::nn::seeded_init(&vs, &mut rng, &[], 1.0);
        // Non-zero biases, so that their gradients and the ReLU's kinks are exercised.
        tch::no_grad(|| {
            for (name, t) in vs.variables() {
                if name.ends_with("bias") {
                    t.shallow_clone().copy_(
                        &(crate::nn::normal_tensor(&mut rng, 1, t.numel(), tch::Device::Cpu)
                            .view(t.size().as_slice())
                            * 0.3),
                    );
                }
            }
        });
        let opt = crate::optim::FlatAdam::new(&vs, crate::optim::AdamConfig::new(1e-2)).unwrap();
        let mut layers = Vec::new();
        let mut off = 0;
        for (inp, out) in [(7, 16), (16, 12), (12, 3)] {
            let b = off;
            off += 2 * out;
            layers.push(LayerAt {
                w: off,
                b,
                inp,
                out,
            });
            off += 2 * inp * out;
        }
        (vs, net, opt, layers)
    }

    #[test]
    fn forward_backward_and_adam_agree_with_libtorch() {
        use tch::{Kind, Tensor};
        for act in [Activation::Tanh, Activation::Relu] {
            let (_vs, net, mut opt, layers) = stacked(act);
            let rows = 10;
            let x: Vec<f32> = (0..rows * 7)
                .map(|i| (i as f32 * 0.73).sin() * 2.0)
                .collect();
            // Loss: sum over both members' outputs of c * y, c fixed, so dL/dy = c.
            let c: Vec<f32> = (0..2 * rows * 3).map(|i| (i as f32 * 0.29).cos()).collect();
            let xt = crate::nn::matrix(&x, rows, 7, tch::Device::Cpu);
            let ct = Tensor::from_slice(&c).view([2, rows as i64, 3]);
            let y = net.forward(&xt);
            opt.zero_grad();
            (&y * &ct).sum(Kind::Float).backward();
            let want_y = crate::nn::to_vec(&y.detach());
            let want_g = crate::nn::to_vec(opt.grads());
            let mut state = opt.export_state();
            let mut cpu = CpuNet::new(layers.clone(), act);
            for member in 0..2 {
                let out = cpu.forward(&state.params, member, &x, rows).to_vec();
                for (a, b) in out.iter().zip(&want_y[member * rows * 3..]) {
                    assert!((a - b).abs() < 1e-5, "{act:?} forward {a} against {b}");
                }
                let params = state.params.clone();
                cpu.backward(
                    &params,
                    member,
                    &x,
                    rows,
                    &c[member * rows * 3..(member + 1) * rows * 3],
                    &mut state.grads,
                );
            }
            for (a, b) in state.grads.iter().zip(&want_g) {
                assert!(
                    (a - b).abs() < 1e-4 * (1.0 + b.abs()),
                    "{act:?} gradient {a} against {b}"
                );
            }
            // Three clipped Adam steps each way.
            let grads = state.grads.clone();
            for _ in 0..3 {
                opt.clip_grad_norm(0.5);
                opt.step();
                state.grads.copy_from_slice(&grads);
                state.clip_grad_norm(0.5);
                state.step(1e-2, 0.9, 0.999, 1e-8);
                opt.grads()
                    .shallow_clone()
                    .copy_(&Tensor::from_slice(&grads));
            }
            let want_p = crate::nn::to_vec(opt.params());
            for (a, b) in state.params.iter().zip(&want_p) {
                assert!(
                    (a - b).abs() < 1e-6 * (1.0 + b.abs()),
                    "{act:?} Adam {a} against {b}"
                );
            }
            assert_eq!(state.steps, 3);
            let mut back = opt.export_state();
            back.params[0] += 1.0;
            opt.import_state(&back).unwrap();
            assert_eq!(opt.export_state().params, back.params);
        }
    }

    #[test]
    fn dot_is_the_sum_of_products() {
        let a: Vec<f32> = (0..19).map(|i| i as f32).collect();
        let b = vec![2f32; 19];
        // 2 (0 + 1 + ... + 18) = 342, exact in f32.
        assert_eq!(dot(&a, &b), 342.0);
    }
}
