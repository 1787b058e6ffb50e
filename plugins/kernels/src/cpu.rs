//! A member of a stacked MLP (`mecbench_nn::nn::StackedMlp`'s layout, [`LayerAt`]), forward and
//! backward, and Adam, in plain Rust on the CPU: the fused path of the learners' updates on the
//! CPU, and what a plugin's learner trains with when it has no libtorch.
//!
//! Why: a 64-64 network's minibatch of 64 rows is about 2.6 MFLOP a layer, and libtorch spends
//! more time dispatching, recording autograd and running one small elementwise kernel after
//! another than multiplying (docs/design.md, "Arithmetic limit"). Here a whole minibatch step is
//! straight-line Rust over buffers allocated once: the matrix products go to `matrixmultiply`
//! through nalgebra's `gemm` (its AVX2 + FMA kernel, picked at run time: the same rate as MKL's
//! `sgemm` on these shapes, measured), the narrow output layer to dot products of 8 lanes, and
//! `tanh` to a rational interpolant that vectorises.
//!
//! The arithmetic is not libtorch's: results agree with it to float tolerance (tested in
//! `mecbench-nn`), and, like libtorch's vectorised kernels, depend on the CPU's instruction set
//! through `matrixmultiply`. Where the process's kernels are the exact ones
//! ([`Kernels::exact`](crate::Kernels::exact), selected by the reproducible mode) the products go
//! to [`crate::exact`] instead, and nothing else here depends on the CPU: the 8-lane dot
//! products and the tanh fix their order of operations in code, and Rust never fuses a multiply
//! and an add.
//!
//! The elementwise loops (the tanh, the dot products, the narrow layers, the bias and
//! activation gradients, Adam) have two builds: one for AVX, 8 lanes an instruction, taken where
//! [`Kernels::wide_lanes`](crate::Kernels::wide_lanes) is selected and the CPU has AVX and FMA3,
//! and the baseline SSE build, 4. The AVX build enables `avx`, not `fma`, so every value is the
//! same bits in both (tested); it runs a PPO minibatch step about 1.1x faster
//! (`cargo bench -p mecbench-nn --bench lanes`).

use crate::Activation;
use nalgebra::{DMatrixView, DMatrixViewMut, Dyn};

/// Row-major `C[m, n] = A B + beta C` where `A` is `[m, k]` (stored `[k, m]` when `at`) and
/// `B` is `[k, n]` (stored `[n, k]` when `bt`): nalgebra's column-major `C^T = B^T A^T`, which
/// calls `matrixmultiply` when every dimension exceeds 5 (a plain loop otherwise). `beta == 0`
/// never reads `C`. Where the process's kernels are the exact ones
/// ([`Kernels::exact`](crate::Kernels::exact): the reproducible mode, or a CPU without AVX2 and
/// FMA, by [`Kernels::for_run`](crate::Kernels::for_run)) it is [`crate::exact::gemm`] instead,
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
    if crate::selected().exact {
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

/// Defines `fn $name(args) = $body;`: a function that calls `$body` (an `#[inline(always)]`
/// function) compiled for AVX where [`Kernels::wide_lanes`](crate::Kernels::wide_lanes) is
/// selected and the CPU has AVX and FMA3 (the test of [`crate::exact::gemm`]'s FMA build), and
/// as it is otherwise. What changes is only how many lanes a vector instruction holds: the copy
/// enables `avx`, not `fma`, and Rust never contracts a multiply and an add, so every value is
/// the same bits either way (tested), and, for example, the 8 running sums of [`dot`] fill one
/// AVX register instead of two SSE ones.
macro_rules! lanes {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? = $body:path;) => {
        $(#[$meta])*
        #[allow(clippy::too_many_arguments)]
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx")]
                #[allow(clippy::too_many_arguments)]
                unsafe fn avx($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                if crate::wide_lanes() {
                    // SAFETY: the CPU has AVX (checked by `wide_lanes`); the body is safe code.
                    return unsafe { avx($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}

/// The dot product of two slices of one length in 8 lanes: lane `l` sums the products at `l`,
/// `l + 8`, ... in order; the lanes are summed as `((0 + 4) + (2 + 6)) + ((1 + 5) + (3 + 7))`,
/// then the products past the last full 8 are added, in order. One AVX register holds the
/// lanes where the CPU has AVX and FMA3 and the wide lanes are selected
/// ([`Kernels::wide_lanes`](crate::Kernels::wide_lanes)), two SSE ones otherwise: the same bits.
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    dot8(a, b)
}

/// [`dot`], inlined into the callers. On x86-64 the 8 lanes are intrinsics (left to itself the
/// compiler pairs them into 2-lane vectors); elsewhere a loop.
#[inline(always)]
fn dot8(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let full = n - n % 8;
    let tail: f32 = a[full..n].iter().zip(&b[full..n]).map(|(x, y)| x * y).sum();
    let acc = lanes8(&a[..full], &b[..full]);
    let pairs = [
        acc[0] + acc[4],
        acc[1] + acc[5],
        acc[2] + acc[6],
        acc[3] + acc[7],
    ];
    (pairs[0] + pairs[2]) + (pairs[1] + pairs[3]) + tail
}

/// The 8 running sums of [`dot8`] over `a` and `b`, both of a length that 8 divides.
#[inline(always)]
fn lanes8(a: &[f32], b: &[f32]) -> [f32; 8] {
    #[cfg(target_arch = "x86_64")]
    {
        if crate::wide_lanes() {
            // SAFETY: the CPU has AVX (checked by `wide_lanes`).
            unsafe { lanes8_avx(a, b) }
        } else {
            lanes8_sse(a, b)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        lanes8_loop(a, b)
    }
}

/// [`lanes8`] as a plain loop: the definition the intrinsic builds are tested against.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn lanes8_loop(a: &[f32], b: &[f32]) -> [f32; 8] {
    let mut acc = [0f32; 8];
    for (x, y) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        for l in 0..8 {
            acc[l] += x[l] * y[l];
        }
    }
    acc
}

/// [`lanes8`] in one AVX register.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
fn lanes8_avx(a: &[f32], b: &[f32]) -> [f32; 8] {
    use std::arch::x86_64::*;
    let mut acc = _mm256_setzero_ps();
    for (x, y) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        // SAFETY: each chunk holds 8 floats; unaligned loads.
        let (x, y) = unsafe { (_mm256_loadu_ps(x.as_ptr()), _mm256_loadu_ps(y.as_ptr())) };
        acc = _mm256_add_ps(acc, _mm256_mul_ps(x, y));
    }
    let mut out = [0f32; 8];
    // SAFETY: `out` holds 8 floats.
    unsafe { _mm256_storeu_ps(out.as_mut_ptr(), acc) };
    out
}

/// [`lanes8`] in two SSE registers (SSE is part of every x86-64 CPU).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn lanes8_sse(a: &[f32], b: &[f32]) -> [f32; 8] {
    use std::arch::x86_64::*;
    // SAFETY: SSE is part of x86-64.
    let (mut lo, mut hi) = unsafe { (_mm_setzero_ps(), _mm_setzero_ps()) };
    for (x, y) in a.chunks_exact(8).zip(b.chunks_exact(8)) {
        // SAFETY: SSE is part of x86-64; each chunk holds 8 floats; unaligned loads of 4 at 0
        // and 4.
        unsafe {
            let (x, y) = (x.as_ptr(), y.as_ptr());
            lo = _mm_add_ps(lo, _mm_mul_ps(_mm_loadu_ps(x), _mm_loadu_ps(y)));
            hi = _mm_add_ps(
                hi,
                _mm_mul_ps(_mm_loadu_ps(x.add(4)), _mm_loadu_ps(y.add(4))),
            );
        }
    }
    let mut out = [0f32; 8];
    // SAFETY: `out` holds 8 floats.
    unsafe {
        _mm_storeu_ps(out.as_mut_ptr(), lo);
        _mm_storeu_ps(out.as_mut_ptr().add(4), hi);
    }
    out
}

lanes! {
    /// A dense layer by dot products: `y[r, o] = dot(w[o, :], x[r, :]) + b[o]` for `rows` rows
    /// of `x` (row-major, `inp` wide), `w` out x inp row-major, `out = b.len()`.
    pub fn dense(w: &[f32], b: &[f32], x: &[f32], rows: usize, inp: usize, y: &mut [f32])
        = dense_in;
}

/// [`dense`]'s work.
#[inline(always)]
fn dense_in(w: &[f32], b: &[f32], x: &[f32], rows: usize, inp: usize, y: &mut [f32]) {
    let out = b.len();
    for r in 0..rows {
        let xr = &x[r * inp..(r + 1) * inp];
        for (o, bo) in b.iter().enumerate() {
            y[r * out + o] = dot8(&w[o * inp..(o + 1) * inp], xr) + bo;
        }
    }
}

/// `y += alpha x`.
#[inline(always)]
fn axpy(alpha: f32, x: &[f32], y: &mut [f32]) {
    for (y, x) in y.iter_mut().zip(x) {
        *y += alpha * x;
    }
}

/// tanh in single precision by the 13/6-degree rational interpolant on [-9, 9] whose
/// coefficients Eigen publishes (`generic_fast_tanh_float`; outside that range tanh is +-1 in
/// f32): within a few ulp of the correctly rounded value (tested against f64), and it
/// vectorises, where libm's `tanhf` is a call per value.
#[inline(always)]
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

lanes! {
    /// [`tanh`] of every value of `v`, in place.
    pub fn tanh_slice(v: &mut [f32]) = tanh_all;
}

/// [`tanh_slice`]'s work.
#[inline(always)]
fn tanh_all(v: &mut [f32]) {
    v.iter_mut().for_each(|x| *x = tanh(*x));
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
        forward_lanes(self, params, member, x, rows);
        self.output()
    }

    /// [`CpuNet::forward`]'s work.
    #[inline(always)]
    fn forward_in(&mut self, params: &[f32], member: usize, x: &[f32], rows: usize) {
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
                dense_in(&self.wt, b, input, rows, inp, y);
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
                    Activation::Tanh => tanh_all(y),
                    Activation::Relu => y.iter_mut().for_each(|v| *v = v.max(0.0)),
                }
            }
        }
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
        grads: Option<&mut [f32]>,
        dx: Option<&mut Vec<f32>>,
    ) {
        backward_lanes(self, params, member, x, rows, dy, grads, dx)
    }

    /// [`CpuNet::backward_into`]'s work.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn backward_in(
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
    #[inline(always)]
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
#[inline(always)]
fn transpose_into(w: &[f32], inp: usize, out: usize, wt: &mut Vec<f32>) {
    wt.resize(out * inp, 0.0);
    for i in 0..inp {
        for j in 0..out {
            wt[j * inp + i] = w[i * out + j];
        }
    }
}

lanes! {
    /// [`CpuNet::forward`] in lanes.
    fn forward_lanes(net: &mut CpuNet, params: &[f32], member: usize, x: &[f32], rows: usize)
        = CpuNet::forward_in;
}

lanes! {
    /// [`CpuNet::backward_into`] in lanes.
    fn backward_lanes(
        net: &mut CpuNet,
        params: &[f32],
        member: usize,
        x: &[f32],
        rows: usize,
        dy: &[f32],
        grads: Option<&mut [f32]>,
        dx: Option<&mut Vec<f32>>,
    ) = CpuNet::backward_in;
}

lanes! {
    /// The sum of the squares of `g`, each chunk of 1,024 by [`dot`], in `f64`.
    fn sum_sq(g: &[f32]) -> f64 = sum_sq_in;
}

/// [`sum_sq`]'s work.
#[inline(always)]
fn sum_sq_in(g: &[f32]) -> f64 {
    g.chunks(1024).map(|c| f64::from(dot8(c, c))).sum::<f64>()
}

lanes! {
    /// [`AdamState::step`]'s update of every parameter.
    fn adam_lanes(st: &mut AdamState, k: [f32; 5]) = adam_in;
}

/// [`adam_lanes`]'s work: `k` is `[1 - beta1, 1 - beta2, -lr / bc1, 1 / sqrt(bc2), eps]`.
#[inline(always)]
fn adam_in(st: &mut AdamState, k: [f32; 5]) {
    let [w1, w2, scale, inv_bc2, eps] = k;
    for (((p, g), m), v) in st
        .params
        .iter_mut()
        .zip(&st.grads)
        .zip(st.m.iter_mut())
        .zip(st.v.iter_mut())
    {
        *m += w1 * (g - *m);
        *v += w2 * (g * g - *v);
        *p += scale * *m / (v.sqrt() * inv_bc2 + eps);
    }
}

/// Adam's state as plain values: parameters, gradients and both moments, one flat order (that
/// of `mecbench_nn::optim::FlatAdam`), and the steps taken.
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
    /// Adam's state over `params`: zero gradients and moments, no step taken.
    pub fn fresh(params: Vec<f32>) -> AdamState {
        let n = params.len();
        AdamState {
            params,
            grads: vec![0.0; n],
            m: vec![0.0; n],
            v: vec![0.0; n],
            steps: 0,
        }
    }

    /// Sets every gradient to zero.
    pub fn zero_grad(&mut self) {
        self.grads.iter_mut().for_each(|g| *g = 0.0);
    }

    /// Scales the gradients so that their joint norm is at most `max` (PyTorch's
    /// `clip_grad_norm_`, as `mecbench_nn::optim::FlatAdam::clip_grad_norm`).
    pub fn clip_grad_norm(&mut self, max: f64) {
        let sq = sum_sq(&self.grads);
        let coef = max / (sq.sqrt() + 1e-6);
        if coef < 1.0 {
            let c = coef as f32;
            self.grads.iter_mut().for_each(|g| *g *= c);
        }
    }

    /// One Adam step of size `lr` (betas, eps as given), with libtorch's bias corrections, as
    /// `mecbench_nn::optim::FlatAdam::step`.
    pub fn step(&mut self, lr: f64, beta1: f64, beta2: f64, eps: f64) {
        self.steps += 1;
        let t = self.steps as i32;
        let bc1 = 1.0 - beta1.powi(t);
        let bc2 = 1.0 - beta2.powi(t);
        let (w1, w2) = ((1.0 - beta1) as f32, (1.0 - beta2) as f32);
        let scale = (-lr / bc1) as f32;
        let inv_bc2 = (1.0 / bc2.sqrt()) as f32;
        let eps = eps as f32;
        adam_lanes(self, [w1, w2, scale, inv_bc2, eps]);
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

    /// The layout of a stacked network of 2 members, 7 -> 16 -> 12 -> 3, in one flat buffer
    /// (`mecbench_nn`'s name order: l0.bias, l0.weight, l1..., l2...), and Adam's state over
    /// it: seeded weights uniform in +-1/sqrt(in) and biases in +-0.3 (non-zero, so that their
    /// gradients and the ReLU's kinks are exercised), zero gradients and moments.
    fn stacked() -> (AdamState, Vec<LayerAt>) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let mut layers = Vec::new();
        let mut params = Vec::new();
        for (inp, out) in [(7, 16), (16, 12), (12, 3)] {
            let b = params.len();
            params.extend((0..2 * out).map(|_| rng.random_range(-0.3f32..0.3)));
            let w = params.len();
            let bound = 1.0 / (inp as f32).sqrt();
            params.extend((0..2 * inp * out).map(|_| rng.random_range(-bound..bound)));
            layers.push(LayerAt { w, b, inp, out });
        }
        (AdamState::fresh(params), layers)
    }

    /// The AVX copies of the elementwise loops ([`lanes`]) and the intrinsic builds of
    /// [`dot8`]'s lanes give the bits of the baseline (SSE) build, value for value: tanh over a
    /// sweep of [-12, 12] and its edges, dot products of every length up to 70, a dense layer,
    /// a forward and backward pass of both activations, and Adam steps.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx_build_gives_the_bits_of_the_baseline_build() {
        assert!(
            std::arch::is_x86_feature_detected!("avx"),
            "this test needs a CPU with AVX"
        );
        #[target_feature(enable = "avx")]
        fn tanh_avx(v: &mut [f32]) {
            tanh_all(v)
        }
        #[target_feature(enable = "avx")]
        fn adam_avx(st: &mut AdamState, k: [f32; 5]) {
            adam_in(st, k)
        }
        #[target_feature(enable = "avx")]
        #[allow(clippy::too_many_arguments)]
        fn pass_avx(
            net: &mut CpuNet,
            params: &[f32],
            x: &[f32],
            rows: usize,
            dy: &[f32],
            grads: &mut [f32],
            dx: &mut Vec<f32>,
        ) {
            net.forward_in(params, 1, x, rows);
            net.backward_in(params, 1, x, rows, dy, Some(grads), Some(dx));
        }
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
        // tanh: 2^20 steps over [-12, 12], the branch points and the special values.
        let mut v: Vec<f32> = (0..1 << 20)
            .map(|i| -12.0 + 24.0 * i as f32 / (1 << 20) as f32)
            .collect();
        v.extend([
            0.0,
            -0.0,
            4e-4,
            -4e-4,
            3.9999e-4,
            9.0,
            -9.0,
            9.0001,
            f32::INFINITY,
        ]);
        v.extend([f32::NEG_INFINITY, f32::MIN_POSITIVE, 1e-30]);
        let (mut plain, mut wide) = (v.clone(), v.clone());
        tanh_all(&mut plain);
        // SAFETY: the CPU has AVX (asserted).
        unsafe { tanh_avx(&mut wide) };
        assert_eq!(bits(&plain), bits(&wide), "tanh");
        // dot: every length up to 70.
        for n in 0..=70 {
            let a: Vec<f32> = (0..n).map(|i| (i as f32 * 0.37).sin() * 1e3).collect();
            let b: Vec<f32> = (0..n).map(|i| (i as f32 * 0.11).cos() / 7.0).collect();
            let full = n - n % 8;
            let want = lanes8_loop(&a[..full], &b[..full]);
            // SAFETY: the CPU has AVX (asserted).
            let avx = unsafe { lanes8_avx(&a[..full], &b[..full]) };
            assert_eq!(bits(&want), bits(&avx), "lanes of {n}: AVX");
            assert_eq!(
                bits(&want),
                bits(&lanes8_sse(&a[..full], &b[..full])),
                "SSE {n}"
            );
        }
        // A dense layer by dot products, 25 -> 64 on 5 rows.
        #[target_feature(enable = "avx")]
        fn dense_avx(w: &[f32], b: &[f32], x: &[f32], y: &mut [f32]) {
            dense_in(w, b, x, 5, 25, y)
        }
        let w: Vec<f32> = (0..64 * 25).map(|i| (i as f32 * 0.37).sin()).collect();
        let b: Vec<f32> = (0..64).map(|i| (i as f32 * 0.5).cos()).collect();
        let x: Vec<f32> = (0..5 * 25).map(|i| (i as f32 * 0.21).sin() * 3.0).collect();
        let (mut plain, mut wide) = (vec![0f32; 5 * 64], vec![0f32; 5 * 64]);
        dense_in(&w, &b, &x, 5, 25, &mut plain);
        // SAFETY: the CPU has AVX (asserted).
        unsafe { dense_avx(&w, &b, &x, &mut wide) };
        assert_eq!(bits(&plain), bits(&wide), "dense");
        // A forward and backward pass of member 1 (output 3 wide: the dot products) of both
        // activations, and three Adam steps of its gradient.
        for act in [Activation::Tanh, Activation::Relu] {
            let (state, layers) = stacked();
            let rows = 10;
            let x: Vec<f32> = (0..rows * 7)
                .map(|i| (i as f32 * 0.73).sin() * 2.0)
                .collect();
            let dy: Vec<f32> = (0..rows * 3).map(|i| (i as f32 * 0.29).cos()).collect();
            let mut runs = Vec::new();
            for avx in [false, true] {
                let mut net = CpuNet::new(layers.clone(), act);
                let mut st = state.clone();
                let mut dx = Vec::new();
                if avx {
                    // SAFETY: the CPU has AVX (asserted).
                    unsafe {
                        pass_avx(&mut net, &st.params, &x, rows, &dy, &mut st.grads, &mut dx)
                    };
                } else {
                    net.forward_in(&st.params, 1, &x, rows);
                    net.backward_in(
                        &st.params,
                        1,
                        &x,
                        rows,
                        &dy,
                        Some(&mut st.grads),
                        Some(&mut dx),
                    );
                }
                let y = net.output().to_vec();
                for t in 1..=3 {
                    st.steps = t;
                    let k = [0.1, 1e-3, -1e-2 / (1.0 - 0.9f32.powi(t as i32)), 1.7, 1e-8];
                    if avx {
                        // SAFETY: the CPU has AVX (asserted).
                        unsafe { adam_avx(&mut st, k) };
                    } else {
                        adam_in(&mut st, k);
                    }
                }
                runs.push((bits(&y), bits(&dx), bits(&st.grads), bits(&st.params)));
            }
            assert!(runs[0].2.iter().any(|&g| g != 0), "{act:?}: a gradient");
            assert_eq!(runs[0], runs[1], "{act:?}");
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
