//! tch building blocks shared by the learners: seeded MLPs, running normalisers, the diagonal
//! Gaussian policy's log-density, and save/load of parameters (soft target updates and the
//! optimiser are in [`crate::optim`]).
//!
//! Every random draw is made by the caller's [`SimRng`]: weights are initialised here from it
//! (never from libtorch's global generator, which is process-wide and races between threads).

use mecbench_sdk::SimRng;
use rand::Rng;
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Device, Kind, Tensor};

/// Hidden activation of an MLP (defined in `mecbench-kernels`, whose [`crate::cpu::CpuNet`]
/// uses it too).
pub use mecbench_kernels::Activation;

/// A multilayer perceptron `in -> hidden... -> out`, linear output.
#[derive(Debug)]
pub struct Mlp {
    layers: Vec<nn::Linear>,
    act: Activation,
}

impl Mlp {
    /// Builds the layers under `path` (named `l0`, `l1`, ...).
    pub fn new(
        path: &nn::Path<'_>,
        input: usize,
        hidden: &[usize],
        output: usize,
        act: Activation,
    ) -> Mlp {
        let layers = layer_dims(input, hidden, output)
            .windows(2)
            .enumerate()
            .map(|(i, w)| nn::linear(path / format!("l{i}"), w[0], w[1], Default::default()))
            .collect();
        Mlp { layers, act }
    }

    /// Number of layers.
    pub fn depth(&self) -> usize {
        self.layers.len()
    }
}

impl Module for Mlp {
    fn forward(&self, xs: &Tensor) -> Tensor {
        let mut x = xs.shallow_clone();
        let last = self.layers.len() - 1;
        for (i, l) in self.layers.iter().enumerate() {
            x = l.forward(&x);
            if i < last {
                x = activate(&x, self.act);
            }
        }
        x
    }
}

/// `k` MLPs of one shape evaluated together (an ensemble, e.g. the twin critics of SAC and
/// TD3): layer weights `[k, in, out]` and biases `[k, 1, out]` under `path / l{i}`, one batched
/// matrix product (`baddbmm`) per layer instead of one per network. Half the libtorch calls of
/// two separate networks, forward, backward and in the optimiser: on small networks the call
/// overhead, not arithmetic, sets the speed.
#[derive(Debug)]
pub struct StackedMlp {
    layers: Vec<(Tensor, Tensor)>,
    act: Activation,
    k: i64,
}

impl StackedMlp {
    /// Builds `k` networks `input -> hidden.. -> output` under `path`.
    pub fn new(
        path: &nn::Path<'_>,
        k: usize,
        input: usize,
        hidden: &[usize],
        output: usize,
        act: Activation,
    ) -> StackedMlp {
        let k = k.max(1) as i64;
        let layers = layer_dims(input, hidden, output)
            .windows(2)
            .enumerate()
            .map(|(i, w)| {
                let p = path / format!("l{i}");
                let bound = (1.0 / w[0] as f64).sqrt();
                let ws = p.var(
                    "weight",
                    &[k, w[0], w[1]],
                    nn::Init::Uniform {
                        lo: -bound,
                        up: bound,
                    },
                );
                let bs = p.var("bias", &[k, 1, w[1]], nn::Init::Const(0.0));
                (ws, bs)
            })
            .collect();
        StackedMlp { layers, act, k }
    }

    /// The outputs of every network for the same input rows `[B, input]`: `[k, B, output]`.
    pub fn forward(&self, xs: &Tensor) -> Tensor {
        let size = xs.size();
        let x = xs.unsqueeze(0).expand([self.k, size[0], size[1]], false);
        stacked_forward(&self.layers, &x, self.act)
    }
}

/// The forward of stacked layers (weights `[k, in, out]`, biases `[k, 1, out]`, as in
/// [`StackedMlp`]) on per-network inputs `[k, B, in]`: one `baddbmm` per layer, the activation
/// between layers, a linear output `[k, B, out]`. A population of networks trained in lockstep
/// (each member its own input rows) runs through this.
pub fn stacked_forward(layers: &[(Tensor, Tensor)], xs: &Tensor, act: Activation) -> Tensor {
    let mut x = xs.shallow_clone();
    let last = layers.len().saturating_sub(1);
    for (i, (w, b)) in layers.iter().enumerate() {
        x = b.baddbmm(&x, w, 1.0, 1.0);
        if i < last {
            x = activate(&x, act);
        }
    }
    x
}

/// The hidden activation `act` of `x`: `tanh`, or [`relu`].
pub fn activate(x: &Tensor, act: Activation) -> Tensor {
    match act {
        Activation::Tanh => x.tanh(),
        Activation::Relu => relu(x),
    }
}

/// ReLU, max(x, 0): libtorch's `relu` where its kernels are vectorised, and [`relu_by_mask`]
/// (the same values and gradients, other kernels) where libtorch runs its portable, scalar ones
/// ([`portable_kernels`]: the reproducible mode, or an x86-64 CPU without AVX2 and FMA).
/// Measured (docs/design.md, "Arithmetic limit"): with the portable kernels libtorch's relu
/// costs 0.9 ns a value forward and 2 to 7 ns backward, against 0.3 ns each way by the mask;
/// with AVX2 it costs 0.1 ns each way, and the mask's copies in and out of Rust made a lockstep
/// SAC population 1.28x slower than libtorch's relu.
pub fn relu(x: &Tensor) -> Tensor {
    if portable_kernels() {
        relu_by_mask(x)
    } else {
        x.relu()
    }
}

/// Whether this process runs the exact kernels ([`mecbench_kernels::selected`]`().exact`): the
/// reproducible mode, which selects them explicitly ([`mecbench_kernels::select`] with
/// [`mecbench_kernels::Kernels::for_run`]`(true)`, and pins libtorch to its portable, scalar
/// kernels with `ATEN_CPU_CAPABILITY=default`), or an x86-64 CPU without AVX2 or FMA, where
/// libtorch too runs its portable kernels (libtorch's rule). Reads no environment variable: a
/// process that selected nothing gets [`mecbench_kernels::Kernels::for_run`]`(false)`, fixed by
/// the first call.
pub fn portable_kernels() -> bool {
    mecbench_kernels::selected().exact
}

/// ReLU with the values and gradients of libtorch's `relu` but not its kernels on the CPU:
/// `x * mask`, the mask `x > 0` (1 or 0) computed here, so that the backward pass is one
/// multiplication by the mask (libtorch's `mul`, fast in every kernel set) instead of
/// `threshold_backward`. The result is the same number as `relu` gives (x times 1 is x, times 0
/// is a zero, -0 for a negative x, which adds and multiplies as +0 does), and so is the
/// gradient; a tensor that needs no gradient gets max(x, 0) at once. Other devices and kinds,
/// and a gradient-tracked `x` holding -inf, take libtorch's `relu`.
pub fn relu_by_mask(x: &Tensor) -> Tensor {
    if x.device() != Device::Cpu || x.kind() != Kind::Float || x.numel() == 0 {
        return x.relu();
    }
    let n = x.numel();
    let mut v = vec![0f32; n];
    if x.is_contiguous() {
        x.copy_data(&mut v, n);
    } else {
        x.contiguous().copy_data(&mut v, n);
    }
    let size = x.size();
    if x.requires_grad() {
        // One pass (vectorised): the mask, and whether any value is -inf, which would give
        // -inf * 0 = NaN where relu gives 0.
        let mut inf = 0u32;
        for a in v.iter_mut() {
            inf |= u32::from(a.to_bits() == f32::NEG_INFINITY.to_bits());
            *a = f32::from(u8::from(*a > 0.0));
        }
        if inf != 0 {
            return x.relu();
        }
        x * Tensor::from_slice(&v).view(size.as_slice())
    } else {
        for a in v.iter_mut() {
            // NaN stays NaN, as in relu.
            *a = if *a <= 0.0 { 0.0 } else { *a };
        }
        Tensor::from_slice(&v).view(size.as_slice())
    }
}

/// Overwrites every variable of `vs` from `rng`, in name order so the result is reproducible:
/// weights uniform in +-sqrt(1 / fan_in) (PyTorch's default range for linear layers), biases
/// zero, and the output layers of names listed in `small_out` scaled by `out_scale` (a small
/// last layer gives a near-zero initial mean action or value).
pub fn seeded_init(vs: &nn::VarStore, rng: &mut SimRng, small_out: &[&str], out_scale: f64) {
    let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    tch::no_grad(|| {
        for (name, t) in vars {
            let size = t.size();
            let numel: i64 = size.iter().product();
            let vals: Vec<f32> = if name.ends_with("bias") {
                vec![0.0; numel as usize]
            } else if size.len() == 2 || size.len() == 3 {
                // [out, in] for a linear layer, [k, in, out] for a stacked one: fan_in is
                // size[1] in both.
                let bound = (1.0 / size[1] as f64).sqrt();
                let scale = if small_out.iter().any(|p| name.starts_with(p)) {
                    out_scale
                } else {
                    1.0
                };
                (0..numel)
                    .map(|_| (rng.random_range(-bound..bound) * scale) as f32)
                    .collect()
            } else {
                // Other parameters (log-stds, log-alpha) keep the value they were created with.
                continue;
            };
            let src = Tensor::from_slice(&vals)
                .view(size.as_slice())
                .to_device(t.device());
            let mut t = t;
            t.copy_(&src);
        }
    });
}

/// Marks the last layer of every MLP under the given prefixes (for [`seeded_init`]): the
/// variable names of an MLP at `name` with `depth` layers end in `l{depth-1}.weight`.
pub fn last_layer(prefix: &str, depth: usize) -> String {
    format!("{prefix}.l{}", depth - 1)
}

/// Running mean and variance (Welford / parallel update), as in OpenAI baselines' normalisers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunningMeanStd {
    /// Running mean per dimension.
    pub mean: Vec<f64>,
    /// Running variance per dimension.
    pub var: Vec<f64>,
    /// Samples seen (starts at a small epsilon).
    pub count: f64,
}

impl RunningMeanStd {
    /// A normaliser for `dim` values: mean 0, variance 1, count 1e-4.
    pub fn new(dim: usize) -> Self {
        RunningMeanStd {
            mean: vec![0.0; dim],
            var: vec![1.0; dim],
            count: 1e-4,
        }
    }

    /// Folds in a batch of rows of `dim` values each (flattened).
    pub fn update(&mut self, batch: &[f32]) {
        let d = self.mean.len();
        if d == 0 || batch.is_empty() {
            return;
        }
        let n = (batch.len() / d) as f64;
        let mut bm = vec![0.0; d];
        for row in batch.chunks_exact(d) {
            for (m, &x) in bm.iter_mut().zip(row) {
                *m += x as f64;
            }
        }
        bm.iter_mut().for_each(|m| *m /= n);
        let mut bv = vec![0.0; d];
        for row in batch.chunks_exact(d) {
            for ((v, &x), m) in bv.iter_mut().zip(row).zip(&bm) {
                *v += (x as f64 - m).powi(2);
            }
        }
        bv.iter_mut().for_each(|v| *v /= n);
        self.merge(&bm, &bv, n);
    }

    /// Folds in a batch given by its mean, variance and count.
    pub fn merge(&mut self, batch_mean: &[f64], batch_var: &[f64], batch_count: f64) {
        let tot = self.count + batch_count;
        for k in 0..self.mean.len() {
            let delta = batch_mean[k] - self.mean[k];
            let m_a = self.var[k] * self.count;
            let m_b = batch_var[k] * batch_count;
            let m2 = m_a + m_b + delta * delta * self.count * batch_count / tot;
            self.mean[k] += delta * batch_count / tot;
            self.var[k] = m2 / tot;
        }
        self.count = tot;
    }

    /// Normalises `x` in place: (x - mean) / sqrt(var + 1e-8), clipped to +-`clip`.
    pub fn normalise(&self, x: &mut [f32], clip: f32) {
        let d = self.mean.len();
        for row in x.chunks_exact_mut(d) {
            for ((v, mean), var) in row.iter_mut().zip(&self.mean).zip(&self.var) {
                let z = ((*v as f64 - mean) / (var + 1e-8).sqrt()) as f32;
                *v = z.clamp(-clip, clip);
            }
        }
    }

    /// The standard deviation per dimension, sqrt(var + 1e-8).
    pub fn std(&self) -> Vec<f64> {
        self.var.iter().map(|v| (v + 1e-8).sqrt()).collect()
    }
}

/// Log-density of a diagonal Gaussian, summed over the last dimension:
/// -0.5 sum(((a - mu) / sigma)^2) - sum(log sigma) - 0.5 d log(2 pi).
pub fn gaussian_log_prob(actions: &Tensor, mean: &Tensor, log_std: &Tensor) -> Tensor {
    let d = *actions.size().last().unwrap_or(&1) as f64;
    let z = (actions - mean) / log_std.exp();
    (z.pow_tensor_scalar(2)
        .sum_dim_intlist(-1, false, Kind::Float)
        * -0.5)
        - log_std.sum_dim_intlist(-1, false, Kind::Float)
        - 0.5 * d * (2.0 * std::f64::consts::PI).ln()
}

/// A standard normal matrix of `rows x cols` drawn from `rng` (Box-Muller), on `device`.
pub fn normal_tensor(rng: &mut SimRng, rows: usize, cols: usize, device: Device) -> Tensor {
    let v = normal_vec(rng, rows * cols);
    Tensor::from_slice(&v)
        .view([rows as i64, cols as i64])
        .to_device(device)
}

/// `n` standard normal draws from `rng` (Box-Muller, both values of each pair used): the
/// values of [`normal_tensor`] for `rows x cols = n`, in its order.
pub fn normal_vec(rng: &mut SimRng, n: usize) -> Vec<f32> {
    let mut v = Vec::with_capacity(n);
    while v.len() < n {
        let u1: f64 = rng.random::<f64>().max(1e-300);
        let u2: f64 = rng.random::<f64>();
        let r = (-2.0 * u1.ln()).sqrt();
        v.push((r * (2.0 * std::f64::consts::PI * u2).cos()) as f32);
        if v.len() < n {
            v.push((r * (2.0 * std::f64::consts::PI * u2).sin()) as f32);
        }
    }
    v
}

/// One standard normal draw from `rng`.
pub fn normal(rng: &mut SimRng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// A rows x cols f32 tensor from a flat slice.
pub fn matrix(v: &[f32], rows: usize, cols: usize, device: Device) -> Tensor {
    Tensor::from_slice(v)
        .view([rows as i64, cols as i64])
        .to_device(device)
}

/// The values of a tensor as a flat `Vec<f32>`.
pub fn to_vec(t: &Tensor) -> Vec<f32> {
    let t = t
        .to_device(Device::Cpu)
        .to_kind(Kind::Float)
        .contiguous()
        .view(-1);
    Vec::<f32>::try_from(&t).unwrap_or_default()
}

/// `device: cuda` on a machine where libtorch finds no CUDA device.
#[derive(Debug, thiserror::Error, Clone, Copy, PartialEq, Eq)]
#[error("device: cuda was asked for, but libtorch finds no CUDA device")]
pub struct NoCuda;

/// Parses `device: cpu | cuda` into a tch device; CUDA falls back to an error when absent.
pub fn device(cuda: bool) -> Result<Device, NoCuda> {
    if !cuda {
        return Ok(Device::Cpu);
    }
    if tch::Cuda::is_available() {
        Ok(Device::Cuda(0))
    } else {
        Err(NoCuda)
    }
}

/// The layer widths input, hidden..., output of an MLP, as tch wants them.
fn layer_dims(input: usize, hidden: &[usize], output: usize) -> Vec<i64> {
    let mut dims = vec![input as i64];
    dims.extend(hidden.iter().map(|&h| h as i64));
    dims.push(output as i64);
    dims
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn seeded_init_is_reproducible() {
        let make = |seed| {
            let vs = nn::VarStore::new(Device::Cpu);
            let m = Mlp::new(&(vs.root() / "pi"), 3, &[8, 8], 2, Activation::Tanh);
            seeded_init(&vs, &mut SimRng::seed_from_u64(seed), &["pi.l2"], 0.01);
            let x = Tensor::from_slice(&[0.1f32, -0.2, 0.3]).view([1, 3]);
            to_vec(&m.forward(&x))
        };
        assert_eq!(make(1), make(1));
        assert_ne!(make(1), make(2));
    }

    #[test]
    fn stacked_mlp_is_k_separate_networks() {
        // Network j of the stack gives tanh(x W0_j + b0_j) W1_j + b1_j, as computed by hand
        // from its own slices of the stacked parameters.
        let vs = nn::VarStore::new(Device::Cpu);
        let st = StackedMlp::new(&(vs.root() / "q"), 3, 4, &[5], 2, Activation::Tanh);
        seeded_init(&vs, &mut SimRng::seed_from_u64(2), &[], 1.0);
        let vars = vs.variables();
        tch::no_grad(|| {
            // Non-zero biases, so that a misplaced bias would show.
            let _ = vars["q.l0.bias"].shallow_clone().fill_(0.3);
            let _ = vars["q.l1.bias"].shallow_clone().fill_(-0.2);
        });
        let x = matrix(
            &[0.5, -1.0, 0.25, 2.0, 0.0, 1.0, -0.5, 0.1],
            2,
            4,
            Device::Cpu,
        );
        let out = st.forward(&x);
        assert_eq!(out.size(), vec![3, 2, 2]);
        for j in 0..3 {
            let w0 = vars["q.l0.weight"].select(0, j);
            let b0 = vars["q.l0.bias"].select(0, j);
            let w1 = vars["q.l1.weight"].select(0, j);
            let b1 = vars["q.l1.bias"].select(0, j);
            let want = (x.matmul(&w0) + b0).tanh().matmul(&w1) + b1;
            let got = out.select(0, j);
            let diff = (got - want).abs().max().double_value(&[]);
            assert!(diff < 1e-6, "network {j}: {diff}");
        }
        // Initial weights within PyTorch's +-1/sqrt(fan_in), fan_in the layer's input width.
        assert!(vars["q.l0.weight"].abs().max().double_value(&[]) <= 0.5);
        assert!(vars["q.l1.weight"].abs().max().double_value(&[]) <= (1.0f64 / 5.0).sqrt());
    }

    /// The values of `t` with every zero as +0 (the sign of a zero is the one thing in which
    /// [`relu_by_mask`] may differ from libtorch's).
    fn bits(t: &Tensor) -> Vec<u32> {
        to_vec(t)
            .into_iter()
            .map(|x| if x == 0.0 { 0 } else { x.to_bits() })
            .collect()
    }

    #[test]
    fn relu_gives_libtorchs_values_and_gradients_bit_for_bit() {
        // Stacked hidden layers of a lockstep population, with exact zeros, a NaN and
        // non-contiguous input; forward without gradient, and forward + backward through a
        // following product and a loss, against x.relu() on the same numbers.
        let mut rng = SimRng::seed_from_u64(4);
        let mut v: Vec<f32> = (0..6 * 40 * 16)
            .map(|_| rng.random_range(-2.0f32..2.0))
            .collect();
        v[3] = 0.0;
        v[17] = -0.0;
        let x0 = Tensor::from_slice(&v).view([6, 40, 16]);
        let w = Tensor::from_slice(
            &(0..6 * 16 * 5)
                .map(|_| rng.random_range(-1.0f32..1.0))
                .collect::<Vec<_>>(),
        )
        .view([6, 16, 5]);
        for x in [
            x0.shallow_clone(),
            x0.transpose(1, 2).contiguous().transpose(1, 2),
        ] {
            tch::no_grad(|| assert_eq!(bits(&relu_by_mask(&x)), bits(&x.relu())));
            let run = |mine: bool| {
                let xg = x.detach().copy().set_requires_grad(true);
                let h = if mine { relu_by_mask(&xg) } else { xg.relu() };
                let y = h.bmm(&w);
                let loss = (&y * &y).sum(Kind::Float);
                loss.backward();
                (bits(&y), bits(&xg.grad()))
            };
            let (ours, theirs) = (run(true), run(false));
            assert_eq!(ours.0, theirs.0, "forward");
            assert_eq!(ours.1, theirs.1, "gradient");
            // Zeros in the gradient where x <= 0 (about half of it): the mask did its work.
            let zeros = ours.1.iter().filter(|b| **b == 0).count();
            assert!(zeros > ours.1.len() / 3, "{zeros} zeros");
        }
        let nan = Tensor::from_slice(&[f32::NAN, -1.0, 2.0]);
        tch::no_grad(|| assert!(to_vec(&relu_by_mask(&nan))[0].is_nan()));
        let inf = Tensor::from_slice(&[f32::NEG_INFINITY, 1.0]).set_requires_grad(true);
        assert_eq!(to_vec(&relu_by_mask(&inf)), vec![0.0, 1.0]);
    }

    #[test]
    fn running_mean_std_matches_the_batch_formula() {
        // Rows (1, 10), (2, 20), (3, 30), (4, 40): mean (2.5, 25), population variance
        // (1.25, 125). With the 1e-4 prior the result is within 1e-4 relative of these.
        let mut r = RunningMeanStd::new(2);
        r.update(&[1.0, 10.0, 2.0, 20.0]);
        r.update(&[3.0, 30.0, 4.0, 40.0]);
        assert!((r.mean[0] - 2.5).abs() < 1e-3 && (r.mean[1] - 25.0).abs() < 1e-2);
        assert!((r.var[0] - 1.25).abs() < 1e-3 && (r.var[1] - 125.0).abs() < 0.1);
    }

    #[test]
    fn gaussian_log_prob_by_hand() {
        // a = mu + sigma: each dimension contributes -0.5 - log sigma - 0.5 log 2 pi.
        let mean = Tensor::from_slice(&[0.0f32, 1.0]).view([1, 2]);
        let log_std = Tensor::from_slice(&[0.0f32, (2.0f32).ln()]);
        let a = Tensor::from_slice(&[1.0f32, 3.0]).view([1, 2]);
        let lp = gaussian_log_prob(&a, &mean, &log_std).double_value(&[0]);
        let expect = -1.0 - 2f64.ln() - (2.0 * std::f64::consts::PI).ln();
        assert!((lp - expect).abs() < 1e-5, "{lp} vs {expect}");
    }
}
