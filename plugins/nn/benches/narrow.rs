//! Whether a hand-written kernel beats libtorch for the learners' narrow networks on one CPU
//! core (issue 18, docs/design.md, "Arithmetic limit"): one forward and backward pass of a
//! 25 -> 64 -> 64 -> out tanh MLP on B rows (the weight gradients of a loss `sum(y * g)`),
//! timed three ways, best of 7 runs of about 0.1 s of the thread's CPU time:
//! - `torch`: libtorch's autograd on the MLP alone (`matmul`, `tanh`, `backward`), the calls a
//!   learner makes;
//! - `rust`: the same arithmetic in safe Rust, the products as register-blocked loops that the
//!   compiler vectorises for the baseline x86-64 (SSE2, no FMA: every element's sums run in
//!   one fixed order, so the bits are the same on every x86-64 CPU), tanh from libm;
//! - `rust, fast tanh`: the same with a rational tanh (relative error about 1e-7, not libm's
//!   bits), to show what tanh costs.
//!
//! The first run of each shape checks that the Rust gradients equal libtorch's to 1e-4 relative
//! (the products are summed in another order, so not bit for bit).
//!
//! Run: `cargo bench -p mecbench-nn --bench narrow` (with `ATEN_CPU_CAPABILITY=default
//! MKL_CBWR=COMPATIBLE` for the reproducible mode's libtorch).

use tch::{Device, Kind, Tensor};

mod common;

/// Best microseconds per call of `f`.
fn best_us(f: impl FnMut()) -> f64 {
    common::best_s(f) * 1e6
}

/// Rows and columns a register block of the product kernel covers (8 SSE accumulators).
const RB: usize = 4;
const CB: usize = 8;

/// `out[rows, m] = A[rows, inner] b[inner, m] (+ bias)`, `A`'s element (i, k) at
/// `a[i * ars + k * aks]` (row-major `A`: `ars = inner, aks = 1`; `A = x^T`: `ars = 1,
/// aks = rows of x`), `b` and `out` row-major. Each element is summed over k in order.
#[allow(clippy::too_many_arguments)]
fn product(
    a: &[f32],
    (ars, aks): (usize, usize),
    b: &[f32],
    bias: Option<&[f32]>,
    rows: usize,
    inner: usize,
    m: usize,
    out: &mut [f32],
) {
    let mut r = 0;
    while r < rows {
        let nr = RB.min(rows - r);
        let mut c = 0;
        while c < m {
            let nc = CB.min(m - c);
            let mut acc = [[0f32; CB]; RB];
            if let Some(bv) = bias {
                for row in acc.iter_mut().take(nr) {
                    for (j, v) in row.iter_mut().enumerate().take(nc) {
                        *v = bv[c + j];
                    }
                }
            }
            let mut bk = [0f32; CB];
            for k in 0..inner {
                if nc == CB {
                    bk.copy_from_slice(&b[k * m + c..k * m + c + CB]);
                } else {
                    // Element by element: a copy of a run-time length is a call to memmove.
                    for (j, v) in bk.iter_mut().enumerate().take(nc) {
                        *v = b[k * m + c + j];
                    }
                }
                let mut av = [0f32; RB];
                if nr == RB {
                    for (i, v) in av.iter_mut().enumerate() {
                        *v = a[(r + i) * ars + k * aks];
                    }
                } else {
                    for (i, v) in av.iter_mut().enumerate().take(nr) {
                        *v = a[(r + i) * ars + k * aks];
                    }
                }
                for i in 0..RB {
                    for j in 0..CB {
                        acc[i][j] += av[i] * bk[j];
                    }
                }
            }
            for (i, row) in acc.iter().enumerate().take(nr) {
                for (j, v) in row.iter().enumerate().take(nc) {
                    out[(r + i) * m + c + j] = *v;
                }
            }
            c += nc;
        }
        r += nr;
    }
}

/// `out[b, m] = x[b, n] w[n, m] (+ bias)`, row-major.
fn gemm(x: &[f32], w: &[f32], bias: Option<&[f32]>, b: usize, n: usize, m: usize, out: &mut [f32]) {
    product(x, (n, 1), w, bias, b, n, m, out);
}

/// `out[n, m] = x[b, n]^T d[b, m]`: the weight gradient, summed over the rows in order.
fn gemm_tn(x: &[f32], d: &[f32], b: usize, n: usize, m: usize, out: &mut [f32]) {
    product(x, (1, n), d, None, n, b, m, out);
}

/// A 25 -> h -> h -> out tanh MLP with its weights row-major `[in, out]`, and the buffers of
/// one pass.
struct Mlp {
    dims: [usize; 4],
    w: [Vec<f32>; 3],
    wt: [Vec<f32>; 3],
    b: [Vec<f32>; 3],
    /// Each layer's output: the two hidden layers' after tanh, then the MLP's `y`.
    act: [Vec<f32>; 3],
    grad_w: [Vec<f32>; 3],
    grad_b: [Vec<f32>; 3],
    delta: [Vec<f32>; 3],
}

fn rational_tanh(x: f32) -> f32 {
    // tanh(x) = x (27 + x^2) / (27 + 9 x^2) is too coarse; this is the [7/6] continued
    // fraction, accurate to about 1e-7 on |x| < 4.97, clamped beyond.
    let x = x.clamp(-9.0, 9.0);
    let x2 = x * x;
    let p = x * (135135.0 + x2 * (17325.0 + x2 * (378.0 + x2)));
    let q = 135135.0 + x2 * (62370.0 + x2 * (3150.0 + x2 * 28.0));
    (p / q).clamp(-1.0, 1.0)
}

impl Mlp {
    fn new(dims: [usize; 4], rows: usize, from: &[Tensor]) -> Mlp {
        let w = [0, 2, 4].map(|i| to_vec(&from[i]));
        let wt = [0, 2, 4].map(|i| to_vec(&from[i].tr()));
        let b = [1, 3, 5].map(|i| to_vec(&from[i]));
        let zeros = |n: usize| vec![0f32; n];
        Mlp {
            dims,
            act: [0, 1, 2].map(|i| zeros(rows * dims[i + 1])),
            grad_w: [0, 1, 2].map(|i| zeros(dims[i] * dims[i + 1])),
            grad_b: [0, 1, 2].map(|i| zeros(dims[i + 1])),
            delta: [0, 1, 2].map(|i| zeros(rows * dims[i + 1])),
            w,
            wt,
            b,
        }
    }

    /// Forward and backward of `sum(y * g)` on the rows `x`.
    fn pass(&mut self, x: &[f32], g: &[f32], rows: usize, tanh: fn(f32) -> f32) {
        let [d0, d1, d2, d3] = self.dims;
        for l in 0..3 {
            let (done, rest) = self.act.split_at_mut(l);
            let input: &[f32] = if l == 0 { x } else { &done[l - 1] };
            let (n_in, n_out) = (self.dims[l], self.dims[l + 1]);
            gemm(
                input,
                &self.w[l],
                Some(&self.b[l]),
                rows,
                n_in,
                n_out,
                &mut rest[0],
            );
            if l < 2 {
                rest[0].iter_mut().for_each(|v| *v = tanh(*v));
            }
        }
        // Backward: the output's delta is g.
        self.delta[2].copy_from_slice(g);
        gemm_tn(&self.act[1], g, rows, d2, d3, &mut self.grad_w[2]);
        column_sums(g, d3, &mut self.grad_b[2]);
        for (layer, a, n_in, n_out) in [(1usize, 1usize, d1, d2), (0, 0, d0, d1)] {
            let (lo, hi) = self.delta.split_at_mut(layer + 1);
            let out_d = if layer == 1 { d3 } else { d2 };
            gemm(
                &hi[0],
                &self.wt[layer + 1],
                None,
                rows,
                out_d,
                n_out,
                &mut lo[layer],
            );
            for (dv, av) in lo[layer].iter_mut().zip(&self.act[a]) {
                *dv *= 1.0 - av * av;
            }
            let input: &[f32] = if layer == 0 { x } else { &self.act[0] };
            gemm_tn(
                input,
                &lo[layer],
                rows,
                n_in,
                n_out,
                &mut self.grad_w[layer],
            );
            column_sums(&lo[layer], n_out, &mut self.grad_b[layer]);
        }
    }
}

fn column_sums(d: &[f32], m: usize, out: &mut [f32]) {
    out.iter_mut().for_each(|v| *v = 0.0);
    for row in d.chunks_exact(m) {
        for (o, v) in out.iter_mut().zip(row) {
            *o += v;
        }
    }
}

fn to_vec(t: &Tensor) -> Vec<f32> {
    let t = t.contiguous().view(-1);
    let mut out = vec![0f32; t.numel()];
    t.copy_data(&mut out, t.numel());
    out
}

fn main() {
    tch::set_num_threads(1);
    tch::manual_seed(1);
    let opts = (Kind::Float, Device::Cpu);
    println!(
        "{:<34} {:>10} {:>10} {:>12} {:>8}",
        "shape (rows, 25-64-64-out)", "torch us", "rust us", "fast-tanh us", "torch/rust"
    );
    for (label, rows, out) in [
        ("ppo minibatch actor (64, 3)", 64usize, 3usize),
        ("ppo minibatch critic (64, 1)", 64, 1),
        ("tdl minibatch (256, 3)", 256, 3),
        ("sac critic (256, 28 in, 1)", 256, 1),
    ] {
        let d0 = if label.starts_with("sac") { 28 } else { 25 };
        let dims = [d0, 64, 64, out];
        let params: Vec<Tensor> = (0..3)
            .flat_map(|i| {
                [
                    (Tensor::randn([dims[i] as i64, dims[i + 1] as i64], opts) * 0.2)
                        .set_requires_grad(true),
                    (Tensor::randn([dims[i + 1] as i64], opts) * 0.1).set_requires_grad(true),
                ]
            })
            .collect();
        let x = Tensor::randn([rows as i64, d0 as i64], opts);
        let g = Tensor::randn([rows as i64, out as i64], opts);
        let torch_pass = || {
            let h0 = (x.matmul(&params[0]) + &params[1]).tanh();
            let h1 = (h0.matmul(&params[2]) + &params[3]).tanh();
            let y = h1.matmul(&params[4]) + &params[5];
            (y * &g).sum(Kind::Float).backward();
        };
        let xs = to_vec(&x);
        let gs = to_vec(&g);
        let mut mlp = Mlp::new(dims, rows, &params);
        // Check once against libtorch's gradients.
        torch_pass();
        mlp.pass(&xs, &gs, rows, f32::tanh);
        for i in 0..3 {
            for (mine, theirs) in [
                (&mlp.grad_w[i], params[2 * i].grad()),
                (&mlp.grad_b[i], params[2 * i + 1].grad()),
            ] {
                let t = to_vec(&theirs);
                let scale = t.iter().fold(1e-6f32, |a, v| a.max(v.abs()));
                let worst = mine
                    .iter()
                    .zip(&t)
                    .fold(0f32, |a, (m, t)| a.max((m - t).abs()));
                assert!(
                    worst <= 1e-4 * scale,
                    "{label}: layer {i} gradient off by {worst}"
                );
            }
        }
        let zero_grads = || {
            for p in &params {
                let mut gr = p.grad();
                let _ = gr.zero_();
            }
        };
        let torch_us = best_us(|| {
            zero_grads();
            torch_pass();
        });
        let rust_us = best_us(|| mlp.pass(&xs, &gs, rows, f32::tanh));
        let fast_us = best_us(|| mlp.pass(&xs, &gs, rows, rational_tanh));
        println!(
            "{label:<34} {torch_us:>10.1} {rust_us:>10.1} {fast_us:>12.1} {:>8.2}",
            torch_us / rust_us
        );
    }
}
