//! What the AVX copies of the fused path's elementwise loops buy (`mecbench_nn::cpu`, the
//! `lanes!` functions; issue 18): the same work timed in child processes of the AVX build and
//! of the baseline SSE one (`mecbench_kernels::Kernels::narrow`, the same bits), 6 of each
//! alternated (each child selects its build, named by its `MECBENCH_LANES_CHILD` marker),
//! each figure the best of 7 runs of about 0.1 s of the thread's CPU time, then the best of
//! the 6. The work is one minibatch of the
//! on-policy update on the UAV-MEC paper env's shapes: both members (actor and critic) of a
//! 25 -> 64 -> 64 -> 3 tanh network on 64 rows, forward and backward, then an Adam step over
//! the 2 x 6,019 parameters; and its parts alone: tanh of a hidden layer's [64, 64], the
//! narrow output layer's dot products, the Adam step.
//!
//! Run: `cargo bench -p mecbench-nn --bench lanes`

use mecbench_kernels::Kernels;
use mecbench_nn::cpu::{self, AdamState, CpuNet, LayerAt};
use mecbench_nn::nn::Activation;

mod common;

/// Best microseconds per call of `f`.
fn best_us(f: impl FnMut()) -> f64 {
    common::best_s(f) * 1e6
}

/// The layers of a 2-member 25 -> 64 -> 64 -> 3 network in one flat buffer, and its length.
fn layers() -> (Vec<LayerAt>, usize) {
    let mut out = Vec::new();
    let mut off = 0;
    for (inp, o) in [(25, 64), (64, 64), (64, 3)] {
        let b = off;
        off += 2 * o;
        out.push(LayerAt {
            w: off,
            b,
            inp,
            out: o,
        });
        off += 2 * inp * o;
    }
    (out, off)
}

/// `(label, microseconds)` of each piece of work, in this process's lane build.
fn measure() -> Vec<(&'static str, f64)> {
    let (layers, n) = layers();
    let rows = 64;
    let mut st = AdamState::fresh((0..n).map(|i| (i as f32 * 0.37).sin() * 0.2).collect());
    let x: Vec<f32> = (0..rows * 25).map(|i| (i as f32 * 0.73).sin()).collect();
    let dy: Vec<f32> = (0..rows * 3).map(|i| (i as f32 * 0.29).cos()).collect();
    let mut nets = [
        CpuNet::new(layers.clone(), Activation::Tanh),
        CpuNet::new(layers.clone(), Activation::Tanh),
    ];
    let mut out = Vec::new();
    out.push((
        "minibatch step (2 members, fwd + bwd + Adam)",
        best_us(|| {
            st.zero_grad();
            for (k, net) in nets.iter_mut().enumerate() {
                net.forward(&st.params, k, &x, rows);
                let params = st.params.clone();
                net.backward(&params, k, &x, rows, &dy, &mut st.grads);
            }
            st.clip_grad_norm(0.5);
            st.step(3e-4, 0.9, 0.999, 1e-5);
        }),
    ));
    out.push((
        "forward, one member",
        best_us(|| {
            nets[0].forward(&st.params, 0, &x, rows);
        }),
    ));
    let mut h: Vec<f32> = (0..rows * 64)
        .map(|i| (i as f32 * 0.01).sin() * 3.0)
        .collect();
    out.push(("tanh of [64, 64]", best_us(|| cpu::tanh_slice(&mut h))));
    let a: Vec<f32> = (0..64).map(|i| i as f32 * 0.1).collect();
    let b: Vec<f32> = (0..64).map(|i| 1.0 / (1.0 + i as f32)).collect();
    let mut s = 0f32;
    out.push((
        "192 dot products of 64 (the 64 -> 3 layer)",
        best_us(|| {
            for _ in 0..192 {
                s += cpu::dot(&a, &b);
            }
        }),
    ));
    std::hint::black_box(s);
    out.push((
        "Adam step over 12,038 parameters",
        best_us(|| st.step(3e-4, 0.9, 0.999, 1e-5)),
    ));
    out
}

/// Rounds of the two builds, alternated.
const ROUNDS: usize = 6;

fn main() {
    // A child: one build (`narrow` or `wide`, its marker's value), one line per piece of work.
    if let Ok(build) = std::env::var("MECBENCH_LANES_CHILD") {
        let run = Kernels::for_run(false);
        let kernels = if build == "narrow" { run.narrow() } else { run };
        mecbench_kernels::select(kernels).expect("nothing ran before the selection");
        for (label, us) in measure() {
            println!("{label}\t{us}");
        }
        return;
    }
    // The parent alternates children of the two builds, so that both see the same spells of a
    // shared host's speed, and keeps each figure's best.
    let run = |build: &str| -> Vec<(String, f64)> {
        let out = std::env::current_exe()
            .and_then(|exe| {
                std::process::Command::new(exe)
                    .env("MECBENCH_LANES_CHILD", build)
                    .output()
            })
            .expect("the child bench runs");
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| {
                let (label, us) = l.split_once('\t')?;
                Some((label.to_string(), us.parse().ok()?))
            })
            .collect()
    };
    let mut best: Vec<(String, f64, f64)> = Vec::new();
    for _ in 0..ROUNDS {
        for (i, build) in ["narrow", "wide"].into_iter().enumerate() {
            for (j, (label, us)) in run(build).into_iter().enumerate() {
                if best.len() <= j {
                    best.push((label, f64::INFINITY, f64::INFINITY));
                }
                let slot = if i == 0 {
                    &mut best[j].1
                } else {
                    &mut best[j].2
                };
                *slot = slot.min(us);
            }
        }
    }
    println!(
        "{:<46} {:>10} {:>10} {:>7}",
        "work (best of 6 alternated runs)", "SSE us", "AVX us", "SSE/AVX"
    );
    for (label, sse, avx) in best {
        println!("{label:<46} {sse:>10.2} {avx:>10.2} {:>7.2}", sse / avx);
    }
}
