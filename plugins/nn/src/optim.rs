//! Adam over one contiguous parameter buffer.
//!
//! The learners' networks are small (64-64 MLPs), so libtorch's per-call overhead, not
//! arithmetic, sets their update speed on a CPU. tch's `nn::Optimizer` steps libtorch's Adam
//! tensor by tensor (about eight calls per tensor) and clips gradients with three calls per
//! tensor. [`FlatAdam`] instead moves every variable of a `VarStore` into one flat buffer (each
//! variable becomes a view of it, so the modules that hold them see no change) and every
//! gradient into a second one; zeroing, the gradient norm, clipping and the Adam step are then a
//! fixed handful of calls however many tensors the networks have. The arithmetic is libtorch's
//! Adam (`torch::optim::Adam`, no weight decay, no AMSGrad) with the moment updates written
//! as lerps, equal up to rounding.

use tch::nn::VarStore;
use tch::{Kind, Tensor};

/// Adam's hyperparameters (libtorch's defaults: betas (0.9, 0.999), eps 1e-8).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdamConfig {
    /// Step size.
    pub lr: f64,
    /// Decay of the first moment.
    pub beta1: f64,
    /// Decay of the second moment.
    pub beta2: f64,
    /// Added to the root of the second moment.
    pub eps: f64,
}

impl AdamConfig {
    /// libtorch's defaults with step size `lr`.
    pub fn new(lr: f64) -> Self {
        AdamConfig {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }

    /// The same with another epsilon.
    pub fn with_eps(self, eps: f64) -> Self {
        AdamConfig { eps, ..self }
    }
}

/// Adam over all variables of one `VarStore`, kept in one flat buffer (see the module docs).
///
/// Build it after the store's variables exist; it keeps their current values. Copying values
/// into the variables in place (`VarStore::copy`, `VarStore::load` of the same kind) keeps the
/// buffer in use; call [`FlatAdam::relink`] after anything that may replace a variable's
/// storage.
pub struct FlatAdam {
    cfg: AdamConfig,
    /// The variables, ordered by name, each a view of `params`.
    vars: Vec<Tensor>,
    /// All parameters, in the order of `vars`.
    params: Tensor,
    /// All gradients, in the same order; each variable's `.grad` is a view of it.
    grads: Tensor,
    exp_avg: Tensor,
    exp_avg_sq: Tensor,
    steps: u64,
}

/// The variables of `vs` ordered by name, so that two stores built alike line up.
fn sorted_vars(vs: &VarStore) -> Vec<Tensor> {
    let mut named: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    named.sort_by(|a, b| a.0.cmp(&b.0));
    named.into_iter().map(|(_, t)| t).collect()
}

/// Consecutive segments of the flat `buffer`, one per tensor of `like` and shaped like it.
fn segments(like: &[Tensor], buffer: &Tensor) -> Vec<Tensor> {
    let mut off = 0i64;
    like.iter()
        .map(|t| {
            let n = t.numel() as i64;
            let view = buffer.narrow(0, off, n).view(t.size().as_slice());
            off += n;
            view
        })
        .collect()
}

/// Points every tensor of `vars` at its segment of the flat `buffer`, values copied first.
fn alias(vars: &[Tensor], buffer: &Tensor) {
    tch::no_grad(|| {
        for (v, mut view) in vars.iter().zip(segments(vars, buffer)) {
            view.copy_(v);
            v.shallow_clone().set_data(&view);
        }
    });
}

/// Why [`FlatAdam::new`] cannot optimise a parameter store.
#[derive(Debug, thiserror::Error)]
pub enum OptimError {
    /// The store holds no parameter.
    #[error("the parameter store is empty")]
    Empty,
    /// A parameter is not f32.
    #[error("a parameter of kind {0:?}, not f32")]
    NotF32(Kind),
    /// A parameter does not require gradients.
    #[error("a parameter does not require gradients")]
    NoGradient,
    /// A state of another length than the parameters.
    #[error("a state of {got} values for {want} parameters")]
    Length {
        /// Values given.
        got: usize,
        /// Parameters.
        want: usize,
    },
    /// libtorch failed to give the parameters their gradients.
    #[error(transparent)]
    Torch(#[from] tch::TchError),
}

impl FlatAdam {
    /// Adam over every variable of `vs` (all must be trainable floats on one device).
    pub fn new(vs: &VarStore, cfg: AdamConfig) -> Result<FlatAdam, OptimError> {
        let vars = sorted_vars(vs);
        if vars.is_empty() {
            return Err(OptimError::Empty);
        }
        if let Some(v) = vars.iter().find(|v| v.kind() != Kind::Float) {
            return Err(OptimError::NotF32(v.kind()));
        }
        let total: i64 = vars.iter().map(|v| v.numel() as i64).sum();
        let opts = (Kind::Float, vs.device());
        let params = Tensor::zeros([total], opts);
        alias(&vars, &params);
        // Give every variable a gradient (a backward pass through all of them, times zero),
        // then move those gradients into the flat gradient buffer.
        let grads = Tensor::zeros([total], opts);
        let probe = vars
            .iter()
            .map(|v| v.sum(Kind::Float))
            .reduce(|a, b| a + b)
            .map(|s| s * 0.0);
        if let Some(p) = probe {
            p.f_backward()?;
        }
        let grad_handles: Vec<Tensor> = vars.iter().map(|v| v.grad()).collect();
        if grad_handles.iter().any(|g| !g.defined()) {
            return Err(OptimError::NoGradient);
        }
        tch::no_grad(|| {
            for (g, view) in grad_handles.iter().zip(segments(&grad_handles, &grads)) {
                let _ = g.shallow_clone().set_source_tensor_(&view);
            }
        });
        let _ = grads.shallow_clone().zero_();
        Ok(FlatAdam {
            cfg,
            vars,
            exp_avg: Tensor::zeros([total], opts),
            exp_avg_sq: Tensor::zeros([total], opts),
            params,
            grads,
            steps: 0,
        })
    }

    /// Points the variables at the flat buffer again, keeping their current values (after a
    /// load that may have replaced their storage).
    pub fn relink(&mut self) {
        alias(&self.vars, &self.params);
    }

    /// Sets every gradient to zero (one call).
    pub fn zero_grad(&mut self) {
        let _ = self.grads.zero_();
    }

    /// The Euclidean norm of all gradients together.
    pub fn grad_norm(&self) -> f64 {
        self.grads.norm().double_value(&[])
    }

    /// Scales the gradients so that their joint norm is at most `max` (PyTorch's
    /// `clip_grad_norm_`: the factor is max / (norm + 1e-6) when that is below 1).
    pub fn clip_grad_norm(&mut self, max: f64) {
        let coef = max / (self.grad_norm() + 1e-6);
        if coef < 1.0 {
            let _ = self.grads.g_mul_scalar_(coef);
        }
    }

    /// The hyperparameters.
    pub fn config(&self) -> AdamConfig {
        self.cfg
    }

    /// The step size.
    pub fn lr(&self) -> f64 {
        self.cfg.lr
    }

    /// Changes the step size (learning-rate schedules).
    pub fn set_lr(&mut self, lr: f64) {
        self.cfg.lr = lr;
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One Adam step on the current gradients, with libtorch's bias corrections.
    pub fn step(&mut self) {
        self.steps += 1;
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
        } = self.cfg;
        let t = self.steps as i32;
        let bc1 = 1.0 - beta1.powi(t);
        let bc2 = 1.0 - beta2.powi(t);
        tch::no_grad(|| {
            let g = &self.grads;
            // m = beta1 m + (1 - beta1) g and v = beta2 v + (1 - beta2) g^2, as lerps.
            let _ = self.exp_avg.lerp_(g, 1.0 - beta1);
            let _ = self.exp_avg_sq.lerp_(&g.square(), 1.0 - beta2);
            // p -= lr / bc1 * m / (sqrt(v) / sqrt(bc2) + eps)
            let denom = (self.exp_avg_sq.sqrt() / bc2.sqrt()) + eps;
            let _ = self.params.addcdiv_(&(&self.exp_avg * (-lr / bc1)), &denom);
        });
    }

    /// Sets the number of steps taken (the bias corrections' t), e.g. to continue the count of
    /// the optimisers whose state [`FlatAdam::moments`] was copied from.
    pub fn set_steps(&mut self, steps: u64) {
        self.steps = steps;
    }

    /// The variables, in the buffers' order (by name).
    pub fn vars(&self) -> &[Tensor] {
        &self.vars
    }

    /// The first and second moments, one view per variable shaped like it (name order):
    /// writing into them changes the optimiser's state.
    pub fn moments(&self) -> (Vec<Tensor>, Vec<Tensor>) {
        (
            segments(&self.vars, &self.exp_avg),
            segments(&self.vars, &self.exp_avg_sq),
        )
    }

    /// Clips the gradient of each of `n` members to norm at most `max` on its own
    /// ([`FlatAdam::clip_grad_norm`] per member), for a store whose every variable stacks `n`
    /// members along its first dimension (a population trained as one store, see
    /// [`FlatAdam::step_members`]): each variable's gradient is viewed as `[n, rest]`, so the
    /// norms and the scaling take two calls per variable.
    pub fn clip_grad_norm_members(&mut self, n: i64, max: f64) {
        tch::no_grad(|| {
            let grads: Vec<Tensor> = segments(&self.vars, &self.grads)
                .into_iter()
                .map(|g| g.view([n, -1]))
                .collect();
            let sq: Vec<Tensor> = grads
                .iter()
                .map(|g| g.square().sum_dim_intlist(1, false, Kind::Float))
                .collect();
            let norm = Tensor::stack(&sq, 0)
                .sum_dim_intlist(0, false, Kind::Float)
                .sqrt();
            let coef = ((norm + 1e-6).reciprocal() * max)
                .clamp_max(1.0)
                .unsqueeze(1);
            for mut g in grads {
                let _ = g.g_mul_(&coef);
            }
        });
    }

    /// One Adam step with a step size per member (`lr[i]` for member i of every variable, see
    /// [`FlatAdam::clip_grad_norm_members`]); [`FlatAdam::step`] when they are all equal.
    pub fn step_members(&mut self, lr: &[f64]) {
        if lr.iter().all(|&l| l == lr[0]) {
            self.cfg.lr = lr[0];
            self.step();
            return;
        }
        self.steps += 1;
        let AdamConfig {
            beta1, beta2, eps, ..
        } = self.cfg;
        let t = self.steps as i32;
        let bc1 = 1.0 - beta1.powi(t);
        let bc2 = 1.0 - beta2.powi(t);
        let n = lr.len() as i64;
        // -lr / bc1 per member, rounded to f32 once as the scalar of `step` is.
        let scale: Vec<f32> = lr.iter().map(|&l| (-l / bc1) as f32).collect();
        tch::no_grad(|| {
            let scale = Tensor::from_slice(&scale)
                .to_device(self.params.device())
                .unsqueeze(1);
            let g = &self.grads;
            let _ = self.exp_avg.lerp_(g, 1.0 - beta1);
            let _ = self.exp_avg_sq.lerp_(&g.square(), 1.0 - beta2);
            let denom = (self.exp_avg_sq.sqrt() / bc2.sqrt()) + eps;
            let step = &self.exp_avg / denom;
            for (p, s) in segments(&self.vars, &self.params)
                .into_iter()
                .zip(segments(&self.vars, &step))
            {
                let _ = p.view([n, -1]).g_add_(&(s.view([n, -1]) * &scale));
            }
        });
    }

    /// The parameters and both moments as plain values, gradients zero (see
    /// [`crate::cpu::AdamState`]), for steps computed outside libtorch.
    pub fn export_state(&self) -> crate::cpu::AdamState {
        let get = |t: &Tensor| crate::nn::to_vec(&t.detach());
        let params = get(&self.params);
        crate::cpu::AdamState {
            grads: vec![0.0; params.len()],
            params,
            m: get(&self.exp_avg),
            v: get(&self.exp_avg_sq),
            steps: self.steps,
        }
    }

    /// Sets the parameters, moments and step count from `state` (of [`FlatAdam::export_state`]
    /// of this optimiser, or one built alike). Errors when its length differs.
    pub fn import_state(&mut self, state: &crate::cpu::AdamState) -> Result<(), OptimError> {
        let n = self.params.numel();
        if [&state.params, &state.m, &state.v]
            .iter()
            .any(|v| v.len() != n)
        {
            return Err(OptimError::Length {
                got: state.params.len(),
                want: n,
            });
        }
        let dev = self.params.device();
        tch::no_grad(|| {
            for (dst, src) in [
                (&self.params, &state.params),
                (&self.exp_avg, &state.m),
                (&self.exp_avg_sq, &state.v),
            ] {
                dst.shallow_clone()
                    .copy_(&Tensor::from_slice(src).to_device(dev));
            }
        });
        self.steps = state.steps;
        Ok(())
    }

    /// All parameters as one flat tensor (a view of the variables' storage), for updates that
    /// act on every parameter at once, such as [`soft_update_flat`].
    pub fn params(&self) -> &Tensor {
        &self.params
    }

    /// All gradients as one flat tensor.
    pub fn grads(&self) -> &Tensor {
        &self.grads
    }
}

/// The variables of a store that is never trained by an optimiser (a target network) in one
/// flat buffer, so that a soft update is one call; the variables become views of it.
pub struct FlatStore {
    vars: Vec<Tensor>,
    buffer: Tensor,
}

impl FlatStore {
    /// Moves the variables of `vs` into one buffer, keeping their values.
    pub fn new(vs: &VarStore) -> FlatStore {
        let vars = sorted_vars(vs);
        let total: i64 = vars.iter().map(|v| v.numel() as i64).sum();
        let buffer = Tensor::zeros([total], (Kind::Float, vs.device()));
        alias(&vars, &buffer);
        FlatStore { vars, buffer }
    }

    /// All values as one flat tensor, in name order.
    pub fn params(&self) -> &Tensor {
        &self.buffer
    }

    /// Points the variables at the buffer again, keeping their values (see
    /// [`FlatAdam::relink`]).
    pub fn relink(&mut self) {
        alias(&self.vars, &self.buffer);
    }

    /// All values, in name order (as [`FlatStore::params`]), as plain floats.
    pub fn values(&self) -> Vec<f32> {
        crate::nn::to_vec(&self.buffer.detach())
    }

    /// Sets all values from `v` (in the order of [`FlatStore::values`]); errors when its
    /// length differs.
    pub fn set_values(&mut self, v: &[f32]) -> Result<(), OptimError> {
        let n = self.buffer.numel();
        if v.len() != n {
            return Err(OptimError::Length {
                got: v.len(),
                want: n,
            });
        }
        let src = Tensor::from_slice(v).to_device(self.buffer.device());
        tch::no_grad(|| {
            self.buffer.shallow_clone().copy_(&src);
        });
        Ok(())
    }
}

/// Soft update of flat parameters: target = (1 - tau) target + tau source, in one call.
pub fn soft_update_flat(target: &Tensor, source: &Tensor, tau: f64) {
    tch::no_grad(|| {
        let _ = target.shallow_clone().lerp_(source, tau);
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::{seeded_init, Activation, Mlp};
    use mecbench_sdk::SimRng;
    use rand::SeedableRng;
    use tch::nn::{Module, OptimizerConfig};
    use tch::Device;

    fn values(t: &Tensor) -> Vec<f32> {
        crate::nn::to_vec(t)
    }

    /// Every value of `vs`, variables in name order (the flat buffers' layout).
    fn store_values(vs: &VarStore) -> Vec<f32> {
        sorted_vars(vs).iter().flat_map(values).collect()
    }

    fn net(seed: u64) -> (VarStore, Mlp) {
        let vs = VarStore::new(Device::Cpu);
        let mlp = Mlp::new(&(vs.root() / "pi"), 3, &[5, 4], 2, Activation::Tanh);
        seeded_init(&vs, &mut SimRng::seed_from_u64(seed), &[], 1.0);
        (vs, mlp)
    }

    fn loss(mlp: &Mlp) -> Tensor {
        let x = Tensor::from_slice(&[0.5f32, -1.0, 2.0, 0.1, 0.3, -0.7]).view([2, 3]);
        mlp.forward(&x).square().sum(Kind::Float)
    }

    /// First step by hand: m_hat = g and v_hat = g^2, so p1 = p0 - lr g / (|g| + eps).
    #[test]
    fn first_step_by_hand() {
        let vs = VarStore::new(Device::Cpu);
        let p = vs.root().var("p", &[2], tch::nn::Init::Const(1.0));
        let mut opt = FlatAdam::new(&vs, AdamConfig::new(0.1)).unwrap();
        opt.zero_grad();
        (&p * Tensor::from_slice(&[3.0f32, -0.5]))
            .sum(Kind::Float)
            .backward();
        assert_eq!(values(opt.grads()), vec![3.0, -0.5]);
        opt.step();
        let want = [
            1.0 - 0.1 * 3.0 / (3.0 + 1e-8),
            1.0 + 0.1 * 0.5 / (0.5 + 1e-8),
        ];
        for (got, want) in values(&p).iter().zip(want) {
            assert!((*got as f64 - want).abs() < 1e-6, "{got} vs {want}");
        }
    }

    /// The variables and their gradients live in the flat buffers: a backward pass fills the
    /// flat gradient in name order, and a step moves what the module computes with.
    #[test]
    fn variables_and_gradients_are_views_of_the_buffers() {
        let (vs, mlp) = net(3);
        let mut opt = FlatAdam::new(&vs, AdamConfig::new(1e-2)).unwrap();
        opt.zero_grad();
        loss(&mlp).backward();
        let by_var: Vec<f32> = sorted_vars(&vs)
            .iter()
            .flat_map(|t| values(&t.grad()))
            .collect();
        assert_eq!(by_var, values(opt.grads()));
        assert!(by_var.iter().any(|&g| g != 0.0));
        let before = loss(&mlp).double_value(&[]);
        for _ in 0..20 {
            opt.zero_grad();
            loss(&mlp).backward();
            opt.step();
        }
        assert_eq!(store_values(&vs), values(opt.params()));
        assert!(loss(&mlp).double_value(&[]) < before);
    }

    /// Five steps agree with tch's (libtorch's) Adam on the same network.
    #[test]
    fn agrees_with_libtorch_adam() {
        let (vs_a, mlp_a) = net(5);
        let (vs_b, mlp_b) = net(5);
        let mut flat = FlatAdam::new(&vs_a, AdamConfig::new(1e-2)).unwrap();
        let mut reference = tch::nn::Adam::default().build(&vs_b, 1e-2).unwrap();
        for _ in 0..5 {
            flat.zero_grad();
            loss(&mlp_a).backward();
            flat.step();
            reference.zero_grad();
            loss(&mlp_b).backward();
            reference.step();
        }
        let (a, b) = (vs_a.variables(), vs_b.variables());
        for (name, t) in &a {
            for (x, y) in values(t).iter().zip(values(&b[name])) {
                assert!(
                    (x - y).abs() <= 1e-6 * (1.0 + y.abs()),
                    "{name}: {x} vs {y}"
                );
            }
        }
    }

    /// Clipping scales the gradient (3, 4) of norm 5 to norm 1: (0.6, 0.8); a norm under the
    /// bound is left alone.
    #[test]
    fn clips_the_joint_gradient_norm() {
        let vs = VarStore::new(Device::Cpu);
        let a = vs.root().var("a", &[1], tch::nn::Init::Const(0.0));
        let b = vs.root().var("b", &[1], tch::nn::Init::Const(0.0));
        let mut opt = FlatAdam::new(&vs, AdamConfig::new(0.1)).unwrap();
        opt.zero_grad();
        (&a * 3.0 + &b * 4.0).sum(Kind::Float).backward();
        assert!((opt.grad_norm() - 5.0).abs() < 1e-6);
        opt.clip_grad_norm(10.0);
        assert_eq!(values(opt.grads()), vec![3.0, 4.0]);
        opt.clip_grad_norm(1.0);
        let g = values(opt.grads());
        assert!(
            (g[0] - 0.6).abs() < 1e-6 && (g[1] - 0.8).abs() < 1e-6,
            "{g:?}"
        );
    }

    /// Copying or loading values into the variables keeps them in the buffer (after `relink`).
    #[test]
    fn copy_and_load_keep_the_buffer() {
        let (vs_src, _) = net(7);
        let (mut vs, mlp) = net(8);
        let mut opt = FlatAdam::new(&vs, AdamConfig::new(1e-2)).unwrap();
        vs.copy(&vs_src).unwrap();
        assert_eq!(values(opt.params()), store_values(&vs_src));
        let dir = std::env::temp_dir().join(format!("mecbench-optim-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("m.ot");
        let (vs_other, _) = net(9);
        vs_other.save(&file).unwrap();
        vs.load(&file).unwrap();
        opt.relink();
        let other = store_values(&vs_other);
        assert_eq!(values(opt.params()), other);
        opt.zero_grad();
        loss(&mlp).backward();
        opt.step();
        let now = store_values(&vs);
        assert_eq!(now, values(opt.params()));
        assert_ne!(now, other);
        std::fs::remove_dir_all(&dir).ok();
    }

    /// A flattened target store moves by one lerp: (1 - tau) t + tau s.
    #[test]
    fn soft_update_of_a_flat_store() {
        let (src, _) = net(1);
        let (target, _) = net(2);
        let s = FlatStore::new(&src);
        let t = FlatStore::new(&target);
        let (s, t) = (s.params(), t.params());
        let (s0, t0) = (values(s), values(t));
        soft_update_flat(t, s, 0.25);
        for ((x, a), b) in values(t).iter().zip(&t0).zip(&s0) {
            assert!((x - (0.75 * a + 0.25 * b)).abs() < 1e-6);
        }
        assert_eq!(store_values(&target), values(t));
    }
}
