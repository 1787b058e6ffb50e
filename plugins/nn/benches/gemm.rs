//! The single-core GEMM rate of libtorch (`tch::set_num_threads(1)`) on the shapes the learners
//! multiply, the arithmetic limit of docs/design.md ("Arithmetic limit"). Each line times one
//! `baddbmm` (a batched product plus bias, the call every layer of a `StackedMlp` makes) of k
//! products [B, in] x [in, out], forward only, best of 7 runs of about 0.1 s of the thread's
//! CPU time (`/proc/thread-self/schedstat`, so that the figure holds while other work shares
//! the cores), and prints GFLOP/s = 2 k B in out / time. The last lines are large square
//! products, the core's peak.
//!
//! Run: `cargo bench -p mecbench-nn --bench gemm`

use tch::{Device, Kind, Tensor};

mod common;

/// Best GFLOP/s of `f` doing `flops` per call, and its microseconds per call.
fn rate(flops: f64, f: impl FnMut()) -> (f64, f64) {
    let best = common::best_s(f);
    (flops / best / 1e9, best * 1e6)
}

fn main() {
    tch::set_num_threads(1);
    let opts = (Kind::Float, Device::Cpu);
    // (label, k, B, in, out): the UAV-MEC paper env (od 25, ad 3, m 2), 64-64 networks.
    let shapes: &[(&str, i64, i64, i64, i64)] = &[
        ("ppo/tdl minibatch l0 (actor+critic)", 2, 64, 25, 64),
        ("ppo/tdl minibatch l1", 2, 64, 64, 64),
        ("ppo/tdl minibatch l2", 2, 64, 64, 3),
        ("tdl minibatch (256) l1", 2, 256, 64, 64),
        ("population of 5 l0", 10, 64, 25, 64),
        ("population of 5 l1", 10, 64, 64, 64),
        ("population of 5 l2", 10, 64, 64, 3),
        ("population of 3 l1", 6, 64, 64, 64),
        ("rollout evaluation l1 (2,048 rows)", 2, 2048, 64, 64),
        ("sac/td3 twin critic l0 (batch 256)", 2, 256, 28, 64),
        ("sac/td3 twin critic l1", 2, 256, 64, 64),
        ("sac/td3 twin critic l2", 2, 256, 64, 2),
        ("sac/td3 actor l1 (k = 1)", 1, 256, 64, 64),
        ("sac/td3 population of 5 critics l1", 10, 256, 64, 64),
        ("256-256 critic l1", 2, 256, 256, 256),
        ("peak 512^3", 1, 512, 512, 512),
        ("peak 1024^3", 1, 1024, 1024, 1024),
    ];
    println!(
        "{:<40} {:>4} {:>5} {:>4} {:>4} {:>10} {:>9}",
        "shape", "k", "B", "in", "out", "us/call", "GFLOP/s"
    );
    for &(label, k, b, i, o) in shapes {
        let x = Tensor::randn([k, b, i], opts);
        let w = Tensor::randn([k, i, o], opts);
        let bias = Tensor::randn([k, 1, o], opts);
        let flops = 2.0 * (k * b * i * o) as f64;
        let (g, us) = rate(flops, || {
            let _ = bias.baddbmm(&x, &w, 1.0, 1.0);
        });
        println!("{label:<40} {k:>4} {b:>5} {i:>4} {o:>4} {us:>10.2} {g:>9.1}");
    }
    // The fused update's products (`mecbench_nn::cpu::gemm`: nalgebra, then `matrixmultiply`),
    // the same shapes, k products one after the other, and the fused path's tanh; then the
    // reproducible mode's kernel (`mecbench_nn::exact::gemm`: every sum in the order of k) on
    // the same shapes and on the backward pass's two transposed layouts.
    type Gemm = fn(usize, usize, usize, &[f32], bool, &[f32], bool, f32, &mut [f32]);
    let kernels: [(&str, Gemm); 2] = [
        ("fused update (mecbench_nn::cpu)", mecbench_nn::cpu::gemm),
        ("exact (mecbench_nn::exact)", mecbench_nn::exact::gemm),
    ];
    for (name, gemm) in kernels {
        for (layout, at, bt) in [
            ("", false, false),
            (" dX = dY W^T", false, true),
            (" dW = X^T dY", true, false),
        ] {
            if layout.is_empty() {
                println!("{name}, the same shapes:");
            } else {
                println!("{name},{layout}:");
            }
            for &(label, k, b, i, o) in shapes {
                if o <= 8 || b > 2048 {
                    continue;
                }
                let (k, b, i, o) = (k as usize, b as usize, i as usize, o as usize);
                // C[m, n] = A[m, kk] B[kk, n] of the layout: forward (b, i, o), dX (b, o, i),
                // dW (i, b, o).
                let (m, kk, n) = match (at, bt) {
                    (false, false) => (b, i, o),
                    (false, true) => (b, o, i),
                    _ => (i, b, o),
                };
                let x: Vec<f32> = (0..k * m * kk).map(|v| (v as f32 * 0.37).sin()).collect();
                let w: Vec<f32> = (0..k * kk * n).map(|v| (v as f32 * 0.11).cos()).collect();
                let mut y = vec![0f32; k * m * n];
                let flops = 2.0 * (k * m * kk * n) as f64;
                let beta = if at { 1.0 } else { 0.0 };
                let (g, us) = rate(flops, || {
                    for j in 0..k {
                        gemm(
                            m,
                            kk,
                            n,
                            &x[j * m * kk..],
                            at,
                            &w[j * kk * n..],
                            bt,
                            beta,
                            &mut y[j * m * n..],
                        );
                    }
                });
                println!("{label:<40} {k:>4} {m:>5} {kk:>4} {n:>4} {us:>10.2} {g:>9.1}");
            }
        }
    }
    {
        let mut v: Vec<f32> = (0..10 * 64 * 64)
            .map(|i| (i as f32 * 0.01).sin() * 3.0)
            .collect();
        let (_, us) = rate(1.0, || {
            v.iter_mut().for_each(|x| *x = mecbench_nn::cpu::tanh(*x));
        });
        println!(
            "fused tanh of [10, 64, 64]: {us:.2} us ({:.2} ns a value)",
            us * 1e3 / (10 * 64 * 64) as f64
        );
    }
    // The narrow output layer (64 -> 3) three other ways: the transposed product W^T x^T
    // (m = 3, n = B), an unbatched `addmm` of one member, and an `einsum`-free broadcast
    // multiply-and-sum; and the tanh of a hidden layer's output, which the profile finds as
    // dear as the products.
    for &(label, k, b) in &[
        ("l2 64->3 transposed", 2i64, 64i64),
        ("l2 64->3 transposed", 2, 256),
    ] {
        let xt = Tensor::randn([k, 64, b], opts);
        let wt = Tensor::randn([k, 3, 64], opts);
        let bias = Tensor::randn([k, 3, 1], opts);
        let flops = 2.0 * (k * b * 64 * 3) as f64;
        let (g, us) = rate(flops, || {
            let _ = bias.baddbmm(&wt, &xt, 1.0, 1.0);
        });
        println!(
            "{label:<40} {k:>4} {b:>5} {:>4} {:>4} {us:>10.2} {g:>9.1}",
            64, 3
        );
    }
    for &b in &[64i64, 256] {
        let x = Tensor::randn([b, 64], opts);
        let w = Tensor::randn([64, 3], opts);
        let bias = Tensor::randn([3], opts);
        let flops = 2.0 * (b * 64 * 3) as f64;
        let (g, us) = rate(flops, || {
            let _ = bias.addmm(&x, &w);
        });
        println!(
            "{:<40} {:>4} {b:>5} {:>4} {:>4} {us:>10.2} {g:>9.1}",
            "l2 64->3 addmm (one member)", 1, 64, 3
        );
    }
    for &(k, b) in &[(2i64, 64i64), (2, 256), (10, 64)] {
        let x = Tensor::randn([k, b, 64], opts);
        let (_, us) = rate(1.0, || {
            let _ = x.tanh();
        });
        println!(
            "tanh of [{k}, {b}, 64]: {us:.2} us ({:.2} ns a value)",
            us * 1e3 / (k * b * 64) as f64
        );
    }
    // ReLU forward (`clamp_min`) and backward (`threshold_backward`) of the off-policy
    // learners' hidden layers: alone (the twin critic, k = 2) and a lockstep population.
    for &k in &[2i64, 6, 10] {
        let x = Tensor::randn([k, 256, 64], opts);
        let g = Tensor::randn([k, 256, 64], opts);
        let n = (k * 256 * 64) as f64;
        let (_, fwd) = rate(1.0, || {
            let _ = x.relu();
        });
        let (_, bwd) = rate(1.0, || {
            let _ = g.threshold_backward(&x, 0.0);
        });
        let m = x.gt(0.0).to_kind(Kind::Float);
        let (_, mask) = rate(1.0, || {
            let _ = x.gt(0.0).to_kind(Kind::Float);
        });
        let (_, mul) = rate(1.0, || {
            let _ = &g * &m;
        });
        let zero = Tensor::zeros([1], opts);
        let (_, wh) = rate(1.0, || {
            let _ = g.where_self(&x.gt(0.0), &zero);
        });
        let xg = x.set_requires_grad(true);
        let (_, ours) = rate(1.0, || {
            let _ = mecbench_nn::nn::relu_by_mask(&xg);
        });
        let (_, ours_ng) = rate(1.0, || {
            let _ = tch::no_grad(|| mecbench_nn::nn::relu_by_mask(&x));
        });
        println!(
            "relu of [{k}, 256, 64]: nn::relu_by_mask forward {ours:.2} us (no gradient {ours_ng:.2} us)"
        );
        println!(
            "relu of [{k}, 256, 64]: forward {fwd:.2} us ({:.2} ns a value), backward {bwd:.2} \
             us ({:.2} ns); as a mask: (x > 0) as float {mask:.2} us, times the mask {mul:.2} \
             us, where(x > 0, g, 0) {wh:.2} us",
            fwd * 1e3 / n,
            bwd * 1e3 / n
        );
    }
    // The cost of one tiny call (the per-call overhead).
    let t = Tensor::randn([4], opts);
    let (_, us) = rate(1.0, || {
        let _ = &t + 1.0;
    });
    println!("one elementwise call on 4 floats: {us:.2} us");
}
