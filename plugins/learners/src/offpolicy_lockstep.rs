//! The libtorch backend of the off-policy learners ([`TorchOff`], an
//! [`mecbench_backend::OffPolicyNets`]) and several agents of one learner trained on it in
//! lockstep (the framework's tasks of one generation): their actors, critics, target networks
//! and optimiser states are stacked along a new first dimension ([`Stack`]), so that each layer
//! of all N agents is one batched product (`baddbmm`), when acting and in every forward,
//! backward and optimiser call of the update; the results are copied back into each agent at
//! the end of the call. One agent trained on libtorch is a population of one. The algorithms'
//! exploration and update (`sac.rs`, `td3.rs`) are the same code on this backend and on the
//! CPU's; only the networks' passes, autograd and Adam are libtorch's here.
//!
//! Each agent keeps its own arithmetic: its own weights (member i of every stacked variable;
//! twin critics as members 2i and 2i + 1), its own weight vector w, its own replay buffer and
//! RNG stream (its warm-up actions, exploration noise, minibatch indices and the update's noise
//! are drawn from it in the order its training alone draws them), its own losses (the
//! population's loss is the sum of the agents' losses, so each agent's gradient is its own
//! loss's) and its own Adam state (Adam is elementwise; all agents share the step count and
//! step size); the loss heads run on the host for each agent's rows. What differs from training alone is only the rounding of the batched products
//! and reductions, so an agent trained in the population ends with the weights it gets alone
//! to float tolerance (tested in `sac` and `td3`).
//!
//! Agents train in lockstep only where they can run as one: the same config, twin critics
//! stacked ([`TwinCritic::Stacked`], hidden layers up to 128 units), the same counters
//! (environment steps, updates, steps since the last training, optimiser steps) and replay
//! buffers holding equally many transitions, equal environment copies. Otherwise
//! [`mecbench_sdk::Agent::train_lockstep`] declines and each agent trains alone.

use crate::critic::TwinCritic;
use crate::offpolicy::{Core, OffPolicy, OffPolicyAgent};
use crate::replay::RawBatch;
use mecbench_backend::{Blocks, OffDims, OffPolicyNets};
use mecbench_nn::nn::{self as snn, Activation};
use mecbench_nn::optim::{soft_update_flat, FlatAdam, FlatStore};
use mecbench_sdk::{PluginError, TrainReport, VecEnv};
use std::collections::HashMap;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

/// The variables of N agents' parameter stores of one shape, stacked along a new first
/// dimension in one population store; trained ones with an Adam over them that carries the
/// agents' moments and step count, target ones in one flat buffer (a soft update of the whole
/// population is one call).
pub(crate) struct Stack {
    _vs: VarStore,
    /// The agents' variable names, sorted (the optimisers' order).
    names: Vec<String>,
    /// The stacked variables by the agents' names, `[N, ...]`.
    vars: HashMap<String, Tensor>,
    /// Adam over the stacked variables (trained stores).
    pub opt: Option<FlatAdam>,
    /// The stacked variables in one buffer (target stores).
    pub flat: Option<FlatStore>,
}

fn bad(what: impl std::fmt::Display) -> PluginError {
    PluginError::Training(format!("lockstep: {what}"))
}

fn sorted_names(vs: &VarStore) -> Vec<String> {
    let mut v: Vec<String> = vs.variables().into_keys().collect();
    v.sort();
    v
}

impl Stack {
    /// Stacks `stores` (one per agent, alike); with `opts` (each agent's Adam over its store)
    /// a population Adam with their moments and step count, else a flat target buffer.
    pub fn new(stores: &[&VarStore], opts: Option<&[&FlatAdam]>) -> Result<Stack, PluginError> {
        let first = stores.first().ok_or_else(|| bad("no agents"))?;
        let names = sorted_names(first);
        let vs = VarStore::new(first.device());
        let all: Vec<HashMap<String, Tensor>> = stores.iter().map(|s| s.variables()).collect();
        let mut vars = HashMap::new();
        tch::no_grad(|| -> Result<(), PluginError> {
            for (v, name) in names.iter().enumerate() {
                let mut parts = Vec::with_capacity(all.len());
                for a in &all {
                    let t = a.get(name).ok_or_else(|| bad("the networks differ"))?;
                    parts.push(t.detach());
                }
                if parts.iter().any(|p| p.size() != parts[0].size()) {
                    return Err(bad("the networks differ in shape"));
                }
                let stacked = Tensor::stack(&parts, 0);
                vars.insert(
                    name.clone(),
                    vs.root().var_copy(&format!("v{v:03}"), &stacked),
                );
            }
            Ok(())
        })?;
        let (opt, flat) = match opts {
            Some(opts) => {
                let steps = opts[0].steps();
                if opts.iter().any(|o| o.steps() != steps) {
                    return Err(bad("the optimisers differ"));
                }
                let mut opt = FlatAdam::new(&vs, opts[0].config()).map_err(bad)?;
                opt.set_steps(steps);
                let moments: Vec<(Vec<Tensor>, Vec<Tensor>)> =
                    opts.iter().map(|o| o.moments()).collect();
                let (pm, pv) = opt.moments();
                tch::no_grad(|| {
                    for v in 0..names.len() {
                        let m: Vec<Tensor> =
                            moments.iter().map(|t| t.0[v].shallow_clone()).collect();
                        let s: Vec<Tensor> =
                            moments.iter().map(|t| t.1[v].shallow_clone()).collect();
                        pm[v].shallow_clone().copy_(&Tensor::stack(&m, 0));
                        pv[v].shallow_clone().copy_(&Tensor::stack(&s, 0));
                    }
                });
                (Some(opt), None)
            }
            None => (None, Some(FlatStore::new(&vs))),
        };
        Ok(Stack {
            _vs: vs,
            names,
            vars,
            opt,
            flat,
        })
    }

    /// The stacked variable of the agents' variable `name`.
    fn var(&self, name: &str) -> Result<&Tensor, PluginError> {
        self.vars
            .get(name)
            .ok_or_else(|| bad(format!("no variable {name}")))
    }

    /// The flat parameters (the optimiser's or the target buffer).
    pub fn params(&self) -> &Tensor {
        match (&self.opt, &self.flat) {
            (Some(o), _) => o.params(),
            (None, Some(f)) => f.params(),
            (None, None) => unreachable!("a stack is trained or a target"),
        }
    }

    /// Copies agent `i`'s part back into its store `vs` and, for a trained stack, its Adam
    /// state into its optimiser `opt`.
    pub fn scatter(&self, i: usize, vs: &VarStore, opt: Option<&mut FlatAdam>) {
        let i = i as i64;
        tch::no_grad(|| {
            let vars = vs.variables();
            for name in &self.names {
                if let (Some(dst), Some(src)) = (vars.get(name), self.vars.get(name)) {
                    dst.shallow_clone().copy_(&src.select(0, i));
                }
            }
            if let (Some(pop), Some(o)) = (&self.opt, opt) {
                let (pm, pv) = pop.moments();
                let (tm, tv) = o.moments();
                for v in 0..tm.len() {
                    tm[v].shallow_clone().copy_(&pm[v].select(0, i));
                    tv[v].shallow_clone().copy_(&pv[v].select(0, i));
                }
                o.set_steps(pop.steps());
            }
        });
    }

    /// `baddbmm` operands of N stacked [`mecbench_nn::nn::Mlp`]s under `prefix` (linear
    /// layers, weights `[N, out, in]`, biases `[N, out]`): weights `[N, in, out]`, biases
    /// `[N, 1, out]`.
    pub fn linear_layers(&self, prefix: &str, depth: usize) -> Result<Layers, PluginError> {
        (0..depth)
            .map(|l| {
                let w = self.var(&format!("{prefix}.l{l}.weight"))?;
                let b = self.var(&format!("{prefix}.l{l}.bias"))?;
                Ok((w.transpose(1, 2), b.unsqueeze(1)))
            })
            .collect()
    }

    /// `baddbmm` operands of N stacked twin critics ([`TwinCritic::Stacked`] under `prefix`,
    /// weights `[N, 2, in, out]`, biases `[N, 2, 1, out]`): members 2i and 2i + 1 are agent
    /// i's twins.
    pub fn twin_layers(&self, prefix: &str, depth: usize) -> Result<Layers, PluginError> {
        (0..depth)
            .map(|l| {
                let flat = |t: &Tensor| {
                    let s = t.size();
                    let mut shape = vec![s[0] * s[1]];
                    shape.extend_from_slice(&s[2..]);
                    t.view(shape.as_slice())
                };
                let w = self.var(&format!("{prefix}.l{l}.weight"))?;
                let b = self.var(&format!("{prefix}.l{l}.bias"))?;
                Ok((flat(w), flat(b)))
            })
            .collect()
    }

    /// The stacked variable `name` as it is (e.g. SAC's log alpha, `[N, 1]`).
    pub fn get(&self, name: &str) -> Result<Tensor, PluginError> {
        self.var(name).map(|t| t.shallow_clone())
    }
}

/// Stacked layers: weights `[k, in, out]`, biases `[k, 1, out]`.
pub(crate) type Layers = Vec<(Tensor, Tensor)>;

/// The same layers without gradient tracking (frozen critics: no parameter gradients), sharing
/// the values.
fn detached(layers: &Layers) -> Layers {
    layers
        .iter()
        .map(|(w, b)| (w.detach(), b.detach()))
        .collect()
}

/// N stacked networks: each agent's observations `[N, B, in]` through its own network.
pub(crate) fn forward(layers: &Layers, x: &Tensor, act: Activation) -> Tensor {
    snn::stacked_forward(layers, x, act)
}

/// N agents' twin critics on their own rows: (Q1, Q2), each `[N, B, m]`.
fn twin_forward(
    layers: &Layers,
    obs: &Tensor,
    act: &Tensor,
    activation: Activation,
) -> (Tensor, Tensor) {
    let x = Tensor::cat(&[obs, act], 2);
    let s = x.size();
    let x = x
        .unsqueeze(1)
        .expand([s[0], 2, s[1], s[2]], false)
        .reshape([2 * s[0], s[1], s[2]]);
    let y = snn::stacked_forward(layers, &x, activation);
    let m = y.size()[2];
    let y = y.view([s[0], 2, s[1], m]);
    (y.select(1, 0), y.select(1, 1))
}

/// Whether agents of two cores can train in lockstep: the same settings, dimensions and
/// device, the same counters and equally full replay buffers.
pub(crate) fn compatible(a: &Core, b: &Core) -> bool {
    a.s == b.s
        && (a.obs_dim, a.act_dim, a.m) == (b.obs_dim, b.act_dim, b.m)
        && a.device == b.device
        && (a.steps, a.updates, a.since_train) == (b.steps, b.updates, b.since_train)
        && a.buffer.len() == b.buffer.len()
}

/// Whether twin critics can be stacked across agents.
pub(crate) fn stackable(c: &TwinCritic) -> bool {
    matches!(c, TwinCritic::Stacked(_))
}

/// Zeroes the gradients of a trained stack, back-propagates the sum of the agents' `losses`
/// and takes one Adam step.
fn step(stack: &mut Stack, losses: &Tensor) {
    if let Some(opt) = stack.opt.as_mut() {
        opt.zero_grad();
        losses.sum(Kind::Float).backward();
        opt.step();
    }
}

/// The twin critics' layers: one stack of 2 N members (agent i's twins 2i and 2i + 1), or,
/// for one agent whose critics are two networks ([`TwinCritic::Pair`]), each twin's own.
enum Twin {
    Stacked(Layers),
    Pair(Layers, Layers),
}

impl Twin {
    fn of(stack: &Stack, depth: usize) -> Result<Twin, PluginError> {
        if stack.vars.contains_key("q.l0.weight") {
            Ok(Twin::Stacked(stack.twin_layers("q", depth)?))
        } else {
            Ok(Twin::Pair(
                stack.linear_layers("q1", depth)?,
                stack.linear_layers("q2", depth)?,
            ))
        }
    }

    fn detached(&self) -> Twin {
        match self {
            Twin::Stacked(l) => Twin::Stacked(detached(l)),
            Twin::Pair(a, b) => Twin::Pair(detached(a), detached(b)),
        }
    }

    /// (Q1, Q2) of each agent's rows, `[N, B, m]` each.
    fn forward(&self, obs: &Tensor, act: &Tensor, a: Activation) -> (Tensor, Tensor) {
        match self {
            Twin::Stacked(l) => twin_forward(l, obs, act, a),
            Twin::Pair(l1, l2) => {
                let x = Tensor::cat(&[obs, act], 2);
                (forward(l1, &x, a), forward(l2, &x, a))
            }
        }
    }
}

/// The stacked stores [`TorchOff::new`] trains: the actor, its target (TD3), the twin critics,
/// their target, the log-temperature (SAC).
pub(crate) struct TorchParts {
    pub actor: Stack,
    pub actor_target: Option<Stack>,
    pub critic: Stack,
    pub target: Stack,
    pub alpha: Option<Stack>,
}

/// The libtorch backend of [`OffPolicyNets`]: N agents' networks stacked ([`Stack`]), each
/// layer of all of them one batched product, on the CPU or CUDA; backward by libtorch's
/// autograd from the heads' output gradients (the surrogate loss sum(out * dout) per agent has
/// exactly those gradients), and the action gradient through the frozen critics by autograd
/// with respect to the action input. One agent is a population of one (its critics may then
/// be two networks).
pub(crate) struct TorchOff {
    n: usize,
    dims: OffDims,
    act: Activation,
    device: Device,
    /// The stacked stores (copied back into the agents by the algorithms' `scatter`).
    pub parts: TorchParts,
    actor_l: Layers,
    actor_target_l: Option<Layers>,
    critic_l: Twin,
    critic_frozen: Twin,
    target_l: Twin,
    /// `[N, 1]`.
    log_alpha: Option<Tensor>,
    /// The outputs of the last training forward passes, with their graphs.
    last_actor: Option<Tensor>,
    last_critic: Option<(Tensor, Tensor)>,
    /// The frozen critics' action input (a leaf) and outputs.
    last_frozen: Option<(Tensor, Vec<Tensor>)>,
}

impl TorchOff {
    /// The backend over `parts` for agents like `core` whose actors give `actor_out` values a
    /// row.
    pub fn new(parts: TorchParts, core: &Core, actor_out: usize) -> Result<TorchOff, PluginError> {
        let depth = core.s.hidden.len() + 1;
        let critic_l = Twin::of(&parts.critic, depth)?;
        let n = parts
            .actor
            .vars
            .values()
            .next()
            .map_or(0, |t| t.size()[0] as usize);
        Ok(TorchOff {
            n,
            dims: OffDims {
                od: core.obs_dim,
                ad: core.act_dim,
                m: core.m,
                actor_out,
            },
            act: core.s.activation,
            device: core.device,
            actor_l: parts.actor.linear_layers("pi", depth)?,
            actor_target_l: match &parts.actor_target {
                Some(t) => Some(t.linear_layers("pi", depth)?),
                None => None,
            },
            critic_frozen: critic_l.detached(),
            critic_l,
            target_l: Twin::of(&parts.target, depth)?,
            log_alpha: match &parts.alpha {
                Some(a) => Some(a.get("log_alpha")?),
                None => None,
            },
            parts,
            last_actor: None,
            last_critic: None,
            last_frozen: None,
        })
    }

    /// Each agent's rows `x[i]` (`rows x w`) as one `[N, rows, w]` tensor on the device.
    fn rows(&self, x: &[&[f32]], rows: usize, w: usize) -> Tensor {
        let all: Vec<f32> = x.iter().flat_map(|r| r.iter().copied()).collect();
        Tensor::from_slice(&all)
            .view([x.len() as i64, rows as i64, w as i64])
            .to_device(self.device)
    }

    /// Host blocks, one per agent, as an `[N, rows, w]` tensor on the device.
    fn blocks(&self, g: &[Vec<f32>], rows: usize, w: usize) -> Tensor {
        let x: Vec<&[f32]> = g.iter().map(Vec::as_slice).collect();
        self.rows(&x, rows, w)
    }

    /// A `[N, ...]` tensor as one host block per agent.
    fn per_agent(t: &Tensor) -> Blocks {
        (0..t.size()[0])
            .map(|i| snn::to_vec(&t.select(0, i)))
            .collect()
    }

    fn inputs(&self, obs: &[&[f32]], act: &[&[f32]], rows: usize) -> (Tensor, Tensor) {
        let OffDims { od, ad, .. } = self.dims;
        (self.rows(obs, rows, od), self.rows(act, rows, ad))
    }
}

/// Each agent's sum of `y * dy` over its rows and columns: `[N]`.
fn surrogate(y: &Tensor, dy: &Tensor) -> Tensor {
    (y * dy).sum_dim_intlist(&[1i64, 2][..], false, Kind::Float)
}

impl OffPolicyNets for TorchOff {
    fn agents(&self) -> usize {
        self.n
    }

    fn dims(&self) -> OffDims {
        self.dims
    }

    fn actor_forward(&mut self, obs: &[&[f32]], rows: usize) -> Blocks {
        let y = forward(&self.actor_l, &self.rows(obs, rows, self.dims.od), self.act);
        let out = Self::per_agent(&y);
        self.last_actor = Some(y);
        out
    }

    fn actor_evaluate(&mut self, obs: &[&[f32]], rows: usize, target: bool) -> Blocks {
        let layers = if target {
            self.actor_target_l
                .as_ref()
                .expect("this agent has no target actor")
        } else {
            &self.actor_l
        };
        tch::no_grad(|| {
            Self::per_agent(&forward(
                layers,
                &self.rows(obs, rows, self.dims.od),
                self.act,
            ))
        })
    }

    fn actor_step(&mut self, _obs: &[&[f32]], rows: usize, dy: &[Vec<f32>]) {
        if let Some(y) = self.last_actor.take() {
            let loss = surrogate(&y, &self.blocks(dy, rows, self.dims.actor_out));
            step(&mut self.parts.actor, &loss);
        }
    }

    fn target_critics(&mut self, obs: &[&[f32]], act: &[&[f32]], rows: usize) -> [Blocks; 2] {
        tch::no_grad(|| {
            let (o, a) = self.inputs(obs, act, rows);
            let (q1, q2) = self.target_l.forward(&o, &a, self.act);
            [Self::per_agent(&q1), Self::per_agent(&q2)]
        })
    }

    fn critic_forward(&mut self, obs: &[&[f32]], act: &[&[f32]], rows: usize) -> [Blocks; 2] {
        let (o, a) = self.inputs(obs, act, rows);
        let (q1, q2) = self.critic_l.forward(&o, &a, self.act);
        let out = [Self::per_agent(&q1), Self::per_agent(&q2)];
        self.last_critic = Some((q1, q2));
        out
    }

    fn critic_step(&mut self, rows: usize, dq: &[Blocks; 2]) {
        if let Some((q1, q2)) = self.last_critic.take() {
            let m = self.dims.m;
            let loss = surrogate(&q1, &self.blocks(&dq[0], rows, m))
                + surrogate(&q2, &self.blocks(&dq[1], rows, m));
            step(&mut self.parts.critic, &loss);
        }
    }

    fn critic_frozen(
        &mut self,
        obs: &[&[f32]],
        act: &[&[f32]],
        rows: usize,
        twins: usize,
    ) -> Vec<Blocks> {
        let (o, a) = self.inputs(obs, act, rows);
        let a = a.set_requires_grad(true);
        let (q1, q2) = self.critic_frozen.forward(&o, &a, self.act);
        let mut qs = vec![q1, q2];
        qs.truncate(twins);
        let out = qs.iter().map(Self::per_agent).collect();
        self.last_frozen = Some((a, qs));
        out
    }

    fn action_grad(&mut self, rows: usize, dq: &[Blocks]) -> Blocks {
        let Some((a, qs)) = self.last_frozen.take() else {
            return Vec::new();
        };
        let m = self.dims.m;
        let loss = qs
            .iter()
            .zip(dq)
            .map(|(q, d)| surrogate(q, &self.blocks(d, rows, m)).sum(Kind::Float))
            .reduce(|x, y| x + y)
            .expect("one twin at least");
        let g = Tensor::run_backward(&[loss], &[&a], false, false);
        Self::per_agent(&g[0])
    }

    fn soft_update_critics(&mut self, tau: f64) {
        soft_update_flat(self.parts.target.params(), self.parts.critic.params(), tau);
    }

    fn soft_update_actor(&mut self, tau: f64) {
        if let Some(t) = &self.parts.actor_target {
            soft_update_flat(t.params(), self.parts.actor.params(), tau);
        }
    }

    fn log_alpha(&self) -> Vec<f32> {
        self.log_alpha.as_ref().map(snn::to_vec).unwrap_or_default()
    }

    fn alpha_step(&mut self, grad: &[f32]) {
        if let (Some(la), Some(alpha)) = (&self.log_alpha, self.parts.alpha.as_mut()) {
            let g = Tensor::from_slice(grad)
                .view([grad.len() as i64, 1])
                .to_device(self.device);
            step(
                alpha,
                &(la * g).sum_dim_intlist(&[1i64][..], false, Kind::Float),
            );
        }
    }
}

/// [`crate::offpolicy::train`] for every agent of `batch` together, agent k on `envs[k]` (see
/// the module docs): the same loop, with acting and each update one batched call per layer.
pub(crate) fn train<A: OffPolicy>(
    batch: &mut [&mut OffPolicyAgent<A>],
    envs: &mut [VecEnv],
    iterations: usize,
) -> Result<Vec<TrainReport>, PluginError> {
    let k = batch.len();
    let n = envs[0].len();
    let (od, ad, m) = {
        let c = &batch[0].core;
        (c.obs_dim, c.act_dim, c.m)
    };
    if envs
        .iter()
        .any(|e| (e.len(), e.obs_dim(), e.act_dim(), e.num_objectives()) != (n, od, ad, m))
    {
        return Err(PluginError::Training(format!(
            "{}: the environments differ from the agents' dimensions",
            A::NAME
        )));
    }
    let mut pop = A::gather(batch)?;
    let s = batch[0].core.s.clone();
    let mut raws = vec![RawBatch::default(); k];
    let mut reports = vec![TrainReport::default(); k];
    let mut obs = vec![0f32; k * n * od];
    let mut actions = vec![0f32; k * n * ad];
    let mut rewards = vec![0f64; n * m];
    let mut dones = vec![false; n];
    for _ in 0..iterations {
        let mut sums: Vec<Vec<(&'static str, f64)>> = vec![Vec::new(); k];
        let mut count = 0usize;
        let mut taken = 0usize;
        while taken < s.steps_per_iter {
            for (i, e) in envs.iter().enumerate() {
                obs[i * n * od..(i + 1) * n * od].copy_from_slice(e.obs());
            }
            if batch[0].core.steps < s.learning_starts as u64 {
                for (i, a) in batch.iter_mut().enumerate() {
                    a.core
                        .random_actions(&mut actions[i * n * ad..(i + 1) * n * ad]);
                }
            } else {
                let x: Vec<&[f32]> = obs.chunks_exact(n * od).collect();
                let mut out: Vec<&mut [f32]> = actions.chunks_exact_mut(n * ad).collect();
                A::explore_on(&mut pop, batch, &x, n, &mut out);
            }
            for (i, (a, e)) in batch.iter_mut().zip(envs.iter_mut()).enumerate() {
                let (o, act) = (
                    &obs[i * n * od..(i + 1) * n * od],
                    &actions[i * n * ad..(i + 1) * n * ad],
                );
                e.step_into(act, &mut rewards, &mut dones);
                let c = &mut a.core;
                for j in 0..n {
                    let (next, terminal) = if dones[j] {
                        (e.final_obs(), !e.truncated()[j])
                    } else {
                        (e.obs(), false)
                    };
                    c.buffer.push(
                        &o[j * od..(j + 1) * od],
                        &act[j * ad..(j + 1) * ad],
                        &rewards[j * m..(j + 1) * m],
                        &next[j * od..(j + 1) * od],
                        terminal,
                    );
                }
                c.steps += n as u64;
                c.since_train += 1;
                reports[i].env_steps += n as u64;
            }
            taken += n;
            let since = batch[0].core.since_train;
            if since < s.train_freq {
                continue;
            }
            for a in batch.iter_mut() {
                a.core.since_train = 0;
            }
            let c = &batch[0].core;
            if c.steps < s.learning_starts as u64 || c.buffer.len() < s.batch_size {
                continue;
            }
            let updates = if s.gradient_steps < 0 {
                since * n
            } else {
                s.gradient_steps as usize
            };
            for _ in 0..updates {
                for a in batch.iter_mut() {
                    a.core.updates += 1;
                }
                // Every agent's minibatch, from its own buffer with its own RNG (as alone).
                for (a, raw) in batch.iter_mut().zip(raws.iter_mut()) {
                    let c = &mut a.core;
                    let idx = c.buffer.sample_indices(&mut c.rng, c.s.batch_size);
                    c.buffer.gather_raw(&idx, raw);
                }
                let b: Vec<&RawBatch> = raws.iter().collect();
                let losses = A::update_on(&mut pop, batch, &b);
                let updates = batch[0].core.updates;
                for (sum, l) in sums.iter_mut().zip(losses) {
                    if let Some((name, v)) = l.iter().find(|(_, v)| !v.is_finite()) {
                        return Err(PluginError::Training(format!(
                            "{}: {name} loss is {v} at update {updates}",
                            A::NAME
                        )));
                    }
                    if sum.is_empty() {
                        *sum = l;
                    } else {
                        for (s, (_, v)) in sum.iter_mut().zip(l) {
                            s.1 += v;
                        }
                    }
                }
                count += 1;
            }
        }
        if count > 0 {
            for (r, sum) in reports.iter_mut().zip(sums) {
                r.losses = sum
                    .into_iter()
                    .map(|(name, v)| (name.to_string(), v / count as f64))
                    .collect();
            }
        }
    }
    A::scatter(&pop, batch);
    for (r, e) in reports.iter_mut().zip(envs.iter_mut()) {
        r.episode_returns = e.take_finished();
    }
    Ok(reports)
}

#[cfg(test)]
mod tests {
    use crate::sac::{Sac, SacAgent};
    use crate::td3::{Td3, Td3Agent};
    use crate::testutil::{bandit_ctx, bandit_envs, max_param_diff, pendulum_ctx, pendulum_envs};
    use mecbench_sdk::{Agent, BuildContext, TrainReport, VecEnv};

    /// Trains `make(ctx_k)` for each context alone and, from the same start, all together in
    /// lockstep, `iters` calls of one iteration; returns the largest parameter difference over
    /// all agents and stores, and checks the counters and reports agree.
    fn alone_vs_lockstep<A: Agent + 'static>(
        make: &dyn Fn(&BuildContext) -> Box<dyn Agent>,
        stores: &dyn Fn(&mut Box<dyn Agent>) -> Vec<tch::nn::VarStore>,
        ctxs: &[BuildContext],
        envs: &dyn Fn(u64) -> VecEnv,
        iters: usize,
    ) -> f64 {
        tch::set_num_threads(1);
        let mut alone: Vec<Box<dyn Agent>> = ctxs.iter().map(make).collect();
        let mut pop: Vec<Box<dyn Agent>> = ctxs.iter().map(make).collect();
        let mut alone_envs: Vec<VecEnv> = (0..ctxs.len() as u64).map(envs).collect();
        let mut pop_envs: Vec<VecEnv> = (0..ctxs.len() as u64).map(envs).collect();
        let mut alone_reps: Vec<TrainReport> = Vec::new();
        let mut pop_reps: Vec<TrainReport> = Vec::new();
        for _ in 0..iters {
            alone_reps = alone
                .iter_mut()
                .zip(alone_envs.iter_mut())
                .map(|(a, e)| a.train(e, 1).unwrap())
                .collect();
            let (first, rest) = pop.split_first_mut().unwrap();
            pop_reps = first
                .train_lockstep(rest, &mut pop_envs, 1)
                .expect("lockstep accepted")
                .unwrap();
        }
        let mut worst = 0f64;
        for (k, (a, p)) in alone.iter_mut().zip(pop.iter_mut()).enumerate() {
            let (ra, rp) = (&alone_reps[k], &pop_reps[k]);
            assert_eq!(ra.env_steps, rp.env_steps);
            assert_eq!(ra.episode_returns.len(), rp.episode_returns.len());
            let names = |r: &TrainReport| r.losses.iter().map(|l| l.0.clone()).collect::<Vec<_>>();
            assert_eq!(names(ra), names(rp));
            for (x, y) in ra.losses.iter().zip(&rp.losses) {
                assert!(
                    (x.1 - y.1).abs() <= 1e-3 * (1.0 + x.1.abs()),
                    "{x:?} vs {y:?}"
                );
            }
            let _ = std::any::type_name::<A>();
            for (sa, sp) in stores(a).iter().zip(stores(p).iter()) {
                worst = worst.max(max_param_diff(sa, sp));
            }
        }
        worst
    }

    /// A copy of each parameter store of an agent (through save and load: the agent is
    /// behind `dyn Agent`).
    fn saved(a: &mut Box<dyn Agent>, names: &[&str]) -> Vec<tch::nn::VarStore> {
        let dir = crate::testutil::scratch(&format!("lockstep-{:p}", a.as_ref()));
        a.save(&dir).unwrap();
        let out = names
            .iter()
            .map(|n| {
                let mut vs = tch::nn::VarStore::new(tch::Device::Cpu);
                for (name, t) in tch::Tensor::load_multi(dir.join(format!("{n}.ot"))).unwrap() {
                    let _ = vs.root().var_copy(&name.replace('.', "_"), &t);
                }
                let _ = &mut vs;
                vs
            })
            .collect();
        std::fs::remove_dir_all(&dir).ok();
        out
    }

    fn bandit_ctxs() -> Vec<BuildContext> {
        [[1.0, 0.0], [0.5, 0.5], [0.2, 0.8]]
            .iter()
            .enumerate()
            .map(|(k, w)| bandit_ctx(*w, 10 + k as u64))
            .collect()
    }

    fn pendulum_ctxs() -> Vec<BuildContext> {
        (0..3).map(|k| pendulum_ctx(20 + k)).collect()
    }

    /// Agents of different weights and seeds trained together in lockstep end as they end
    /// trained alone, to float tolerance: the two-objective bandit (three weights, one env
    /// copy) and Pendulum (three seeds, two env copies), two calls of an iteration each (the
    /// population stacked and copied back twice), past the warm-up.
    #[test]
    fn sac_in_lockstep_trains_as_alone() {
        let names = ["actor", "critic", "critic_target", "log_alpha"];
        let cfg = Sac {
            hidden: vec![16, 16],
            batch_size: 16,
            learning_starts: 20,
            steps_per_iter: 60,
            ..Sac::default()
        };
        let make =
            |ctx: &BuildContext| Box::new(SacAgent::new(&cfg, ctx).unwrap()) as Box<dyn Agent>;
        let d = alone_vs_lockstep::<SacAgent>(
            &make,
            &|a| saved(a, &names),
            &bandit_ctxs(),
            &|_| bandit_envs(),
            2,
        );
        assert!(d < 1e-4, "bandit: largest difference {d}");
        let cfg = Sac { num_envs: 2, ..cfg };
        let make =
            |ctx: &BuildContext| Box::new(SacAgent::new(&cfg, ctx).unwrap()) as Box<dyn Agent>;
        let d = alone_vs_lockstep::<SacAgent>(
            &make,
            &|a| saved(a, &names),
            &pendulum_ctxs(),
            &|k| pendulum_envs(2, 5 + k),
            2,
        );
        assert!(d < 1e-4, "pendulum: largest difference {d}");
    }

    /// The same for TD3 (its delayed actor updates included).
    #[test]
    fn td3_in_lockstep_trains_as_alone() {
        let names = ["actor", "actor_target", "critic", "critic_target"];
        let cfg = Td3 {
            hidden: vec![16, 16],
            batch_size: 16,
            learning_starts: 20,
            steps_per_iter: 61,
            ..Td3::default()
        };
        let make =
            |ctx: &BuildContext| Box::new(Td3Agent::new(&cfg, ctx).unwrap()) as Box<dyn Agent>;
        let d = alone_vs_lockstep::<Td3Agent>(
            &make,
            &|a| saved(a, &names),
            &bandit_ctxs(),
            &|_| bandit_envs(),
            2,
        );
        assert!(d < 1e-4, "bandit: largest difference {d}");
        let cfg = Td3 { num_envs: 2, ..cfg };
        let make =
            |ctx: &BuildContext| Box::new(Td3Agent::new(&cfg, ctx).unwrap()) as Box<dyn Agent>;
        let d = alone_vs_lockstep::<Td3Agent>(
            &make,
            &|a| saved(a, &names),
            &pendulum_ctxs(),
            &|k| pendulum_envs(2, 5 + k),
            2,
        );
        assert!(d < 1e-4, "pendulum: largest difference {d}");
    }

    /// Agents that cannot run as one are declined (each then trains alone): other settings,
    /// wide (unstacked) critics, different counters, or a single agent.
    #[test]
    fn lockstep_declines_what_cannot_run_as_one() {
        tch::set_num_threads(1);
        let base = Sac {
            hidden: vec![8],
            batch_size: 8,
            learning_starts: 10,
            steps_per_iter: 20,
            ..Sac::default()
        };
        let ctx = bandit_ctx([0.5, 0.5], 1);
        let two = |a: Sac, b: Sac| -> bool {
            let mut x: Box<dyn Agent> = Box::new(SacAgent::new(&a, &ctx).unwrap());
            let mut rest: Vec<Box<dyn Agent>> = vec![Box::new(SacAgent::new(&b, &ctx).unwrap())];
            let mut envs = vec![bandit_envs(), bandit_envs()];
            x.train_lockstep(&mut rest, &mut envs, 1).is_some()
        };
        assert!(two(base.clone(), base.clone()));
        assert!(!two(
            base.clone(),
            Sac {
                gamma: 0.9,
                ..base.clone()
            }
        ));
        let wide = Sac {
            hidden: vec![129],
            ..base.clone()
        };
        assert!(!two(wide.clone(), wide));
        // One agent alone, and agents whose counters differ.
        let mut x: Box<dyn Agent> = Box::new(SacAgent::new(&base, &ctx).unwrap());
        assert!(x.train_lockstep(&mut [], &mut [bandit_envs()], 1).is_none());
        let mut trained = SacAgent::new(&base, &ctx).unwrap();
        trained.train(&mut bandit_envs(), 1).unwrap();
        let mut rest: Vec<Box<dyn Agent>> = vec![Box::new(trained)];
        assert!(x
            .train_lockstep(&mut rest, &mut [bandit_envs(), bandit_envs()], 1)
            .is_none());
        // TD3 agents are not SAC agents.
        let t = Td3 {
            hidden: vec![8],
            ..Td3::default()
        };
        let mut rest: Vec<Box<dyn Agent>> = vec![Box::new(Td3Agent::new(&t, &ctx).unwrap())];
        assert!(x
            .train_lockstep(&mut rest, &mut [bandit_envs(), bandit_envs()], 1)
            .is_none());
    }
}

/// Timing of one iteration of three 64-64 SAC / TD3 agents (batch 256, Pendulum) trained alone
/// one after the other against the same three in lockstep, on one thread. Not a benchmark of
/// record (the framework's steps/s are): a quick look at where the lockstep path stands.
/// Run: `cargo test --release -p mecbench-learners lockstep_timing -- --ignored --nocapture`
#[cfg(test)]
mod timing {
    use crate::sac::{Sac, SacAgent};
    use crate::td3::{Td3, Td3Agent};
    use crate::testutil::{pendulum_ctx, pendulum_envs};
    use mecbench_sdk::{Agent, BuildContext};
    use std::time::Instant;

    fn time(make: &dyn Fn(&BuildContext) -> Box<dyn Agent>, name: &str) {
        tch::set_num_threads(1);
        let ctxs: Vec<BuildContext> = (0..3).map(|k| pendulum_ctx(30 + k)).collect();
        for round in 0..2 {
            let mut alone: Vec<Box<dyn Agent>> = ctxs.iter().map(make).collect();
            let mut envs: Vec<_> = (0..3).map(|k| pendulum_envs(1, k)).collect();
            let t = Instant::now();
            for (a, e) in alone.iter_mut().zip(envs.iter_mut()) {
                a.train(e, 1).unwrap();
            }
            let t_alone = t.elapsed().as_secs_f64();
            let mut pop: Vec<Box<dyn Agent>> = ctxs.iter().map(make).collect();
            let mut envs: Vec<_> = (0..3).map(|k| pendulum_envs(1, k)).collect();
            let t = Instant::now();
            let (first, rest) = pop.split_first_mut().unwrap();
            first.train_lockstep(rest, &mut envs, 1).unwrap().unwrap();
            let t_pop = t.elapsed().as_secs_f64();
            println!(
                "{name} round {round}: 3 agents x 800 steps: alone {t_alone:.2} s, lockstep \
                 {t_pop:.2} s, ratio {:.2}",
                t_alone / t_pop
            );
        }
    }

    #[test]
    #[ignore]
    fn lockstep_timing() {
        let sac = Sac {
            hidden: vec![64, 64],
            learning_starts: 256,
            steps_per_iter: 800,
            ..Sac::default()
        };
        time(&|c| Box::new(SacAgent::new(&sac, c).unwrap()), "sac");
        let td3 = Td3 {
            hidden: vec![64, 64],
            learning_starts: 256,
            steps_per_iter: 800,
            ..Td3::default()
        };
        time(&|c| Box::new(Td3Agent::new(&td3, c).unwrap()), "td3");
    }
}
