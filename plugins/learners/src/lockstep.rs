//! Several on-policy agents of one learner trained in lockstep (the framework's tasks of one
//! generation): [`PopNet`] stacks their actor-critics, log-stds and Adam states so that each
//! layer of all N agents is one batched product (`baddbmm` over 2 N members), forward, backward
//! and in the optimiser, and copies the results back into each agent afterwards.
//!
//! Each agent keeps its own arithmetic: its own weights (member 2i is agent i's actor, 2i + 1
//! its critic), its own inputs (its rollout, its minibatch order from its own RNG), its own
//! loss (the population's loss is the sum of the agents' losses, so each agent's gradient is
//! its own loss's), its own gradient-norm clip ([`FlatAdam::clip_grad_norm_members`]) and its
//! own step size ([`FlatAdam::step_members`]); Adam is elementwise. What differs from training
//! alone is only the rounding of reductions (the per-agent gradient norm), so an agent trained
//! in the population ends with the weights it gets alone to float tolerance (tested in
//! `ppo` and `tdl`).
//!
//! Rollouts are plain Rust per agent (the CPU actor copy steps each agent's own environments)
//! and run on the thread pool; the evaluation of all rollouts is one batched call.

use crate::onpolicy::{Core, OnPolicy, OnPolicyAgent};
use crate::policy::{ActorCritic, Dims};
use crate::rollout::Rollout;
use mecbench_backend::{AcDims, AcGrads, AcOutputs, ActorCritics, AdamStep};
use mecbench_nn::nn::{self as snn, Activation};
use mecbench_nn::optim::FlatAdam;
use mecbench_sdk::{PluginError, VecEnv};
use rayon::prelude::*;
use std::collections::HashMap;
use tch::nn::VarStore;
use tch::{Device, Kind, Tensor};

/// The stacked parameters and optimiser state of N agents (see the module docs).
pub(crate) struct PopNet {
    /// Agents.
    pub n: usize,
    /// The population's variables, `[N, ...]` of each agent variable, named `v00`, `v01`...
    /// in the agents' (name) order.
    _vs: VarStore,
    /// Adam over the population's variables.
    pub opt: FlatAdam,
    /// Layer weights `[2 N, in, out]` and biases `[2 N, 1, out]` (views of the variables).
    layers: Vec<(Tensor, Tensor)>,
    /// PPO's log-stds, `[N, 1, ad]`.
    pub log_std: Option<Tensor>,
    act: Activation,
    dims: Dims,
    out: i64,
    /// The device.
    pub device: Device,
    /// The means and values of the last training forward ([`ActorCritics::forward`]), with
    /// their autograd graph, for the next step's backward pass.
    last: Option<(Tensor, Option<Tensor>)>,
}

impl PopNet {
    /// Stacks the networks of `cores` and the states of `opts` (agents of one learner, the
    /// same shapes and Adam step count). Errors when they differ.
    pub(crate) fn gather(cores: &[&Core], opts: &[&FlatAdam]) -> Result<PopNet, PluginError> {
        let bad = |what: &str| PluginError::Training(format!("lockstep: {what}"));
        let first = cores.first().ok_or_else(|| bad("no agents"))?;
        let n = cores.len();
        let steps = opts[0].steps();
        if opts
            .iter()
            .any(|o| o.steps() != steps || o.vars().len() != opts[0].vars().len())
        {
            return Err(bad("the optimisers differ"));
        }
        let names: Vec<String> = {
            let mut v: Vec<String> = first.vs.variables().into_keys().collect();
            v.sort();
            v
        };
        let device = first.device;
        let vs = VarStore::new(device);
        let mut by_name: HashMap<&str, Tensor> = HashMap::new();
        tch::no_grad(|| -> Result<(), PluginError> {
            for (v, name) in names.iter().enumerate() {
                let parts: Vec<Tensor> = opts.iter().map(|o| o.vars()[v].detach()).collect();
                if parts.iter().any(|p| p.size() != parts[0].size()) {
                    return Err(bad("the networks differ in shape"));
                }
                let stacked = Tensor::stack(&parts, 0);
                by_name.insert(name, vs.root().var_copy(&format!("v{v:03}"), &stacked));
            }
            Ok(())
        })?;
        let mut opt = FlatAdam::new(&vs, opts[0].config()).map_err(|e| bad(&e.to_string()))?;
        opt.set_steps(steps);
        // The moments, stacked as the parameters are.
        let task_moments: Vec<(Vec<Tensor>, Vec<Tensor>)> =
            opts.iter().map(|o| o.moments()).collect();
        let (pm, pv) = opt.moments();
        tch::no_grad(|| {
            for v in 0..names.len() {
                let m: Vec<Tensor> = task_moments
                    .iter()
                    .map(|t| t.0[v].shallow_clone())
                    .collect();
                let s: Vec<Tensor> = task_moments
                    .iter()
                    .map(|t| t.1[v].shallow_clone())
                    .collect();
                pm[v].shallow_clone().copy_(&Tensor::stack(&m, 0));
                pv[v].shallow_clone().copy_(&Tensor::stack(&s, 0));
            }
        });
        let depth = first.hidden.len() + 1;
        let mut layers = Vec::with_capacity(depth);
        for l in 0..depth {
            let get = |what: &str| {
                let key = format!("{}.l{l}.{what}", ActorCritic::PREFIX);
                by_name
                    .get(key.as_str())
                    .map(|t| {
                        let s = t.size();
                        let mut shape = vec![s[0] * s[1]];
                        shape.extend_from_slice(&s[2..]);
                        t.view(shape.as_slice())
                    })
                    .ok_or_else(|| bad(&format!("no variable {key}")))
            };
            layers.push((get("weight")?, get("bias")?));
        }
        let log_std = by_name.get("log_std").map(|t| t.unsqueeze(1));
        let out = first.net.ad.max(first.net.m) as i64;
        Ok(PopNet {
            n,
            _vs: vs,
            opt,
            layers,
            log_std,
            act: first.activation,
            dims: first.net,
            out,
            device,
            last: None,
        })
    }

    /// Each agent's rows `x[i]` (`rows x od`) as one `[N, rows, od]` tensor on the device.
    fn rows(&self, x: &[&[f32]], rows: usize) -> Tensor {
        let all: Vec<f32> = x.iter().flat_map(|r| r.iter().copied()).collect();
        Tensor::from_slice(&all)
            .view([x.len() as i64, rows as i64, self.dims.od as i64])
            .to_device(self.device)
    }

    /// A `[N, ...]` tensor as one host block per agent.
    fn per_agent(t: &Tensor) -> Vec<Vec<f32>> {
        (0..t.size()[0])
            .map(|i| snn::to_vec(&t.select(0, i)))
            .collect()
    }

    /// Host blocks (one per agent) as an `[N, rows, w]` tensor on the device.
    fn blocks(&self, g: &[Vec<f32>], rows: usize, w: usize) -> Tensor {
        let all: Vec<f32> = g.iter().flat_map(|r| r.iter().copied()).collect();
        Tensor::from_slice(&all)
            .view([g.len() as i64, rows as i64, w as i64])
            .to_device(self.device)
    }

    /// Means `[N, B, ad]` and values `[N, B, m]` of each agent's observations `[N, B, od]`.
    pub(crate) fn forward_stacked(&self, obs: &Tensor) -> (Tensor, Tensor) {
        let s = obs.size();
        let n = self.n as i64;
        let x = obs
            .unsqueeze(1)
            .expand([n, 2, s[1], s[2]], false)
            .reshape([2 * n, s[1], s[2]]);
        let y = snn::stacked_forward(&self.layers, &x, self.act).view([n, 2, s[1], self.out]);
        let take = |k: i64, w: usize| {
            let t = y.select(1, k);
            if w as i64 == self.out {
                t
            } else {
                t.narrow(2, 0, w as i64)
            }
        };
        (take(0, self.dims.ad), take(1, self.dims.m))
    }

    /// Zeroes the gradients, back-propagates the sum of the agents' `losses` (`[N]`), clips
    /// each agent's gradient to `max_grad_norm` (when given) and steps each agent by its own
    /// step size `lr`.
    pub(crate) fn step_losses(&mut self, losses: &Tensor, max_grad_norm: Option<f64>, lr: &[f64]) {
        self.opt.zero_grad();
        losses.sum(Kind::Float).backward();
        if let Some(max) = max_grad_norm {
            self.opt.clip_grad_norm_members(self.n as i64, max);
        }
        self.opt.step_members(lr);
    }

    /// Copies each agent's parameters and Adam state back into `cores` / `opts` (the order of
    /// [`PopNet::gather`]).
    pub(crate) fn scatter(&self, opts: &mut [&mut FlatAdam]) {
        let (pm, pv) = self.opt.moments();
        tch::no_grad(|| {
            for (i, o) in opts.iter_mut().enumerate() {
                let (tm, tv) = o.moments();
                for (v, var) in o.vars().iter().enumerate() {
                    let i = i as i64;
                    var.shallow_clone().copy_(&self.opt.vars()[v].select(0, i));
                    tm[v].shallow_clone().copy_(&pm[v].select(0, i));
                    tv[v].shallow_clone().copy_(&pv[v].select(0, i));
                }
                o.set_steps(self.opt.steps());
            }
        });
    }
}

/// The libtorch backend: the population's networks stacked (each layer of all agents one
/// batched product), on the CPU or CUDA; backward by autograd from the heads' output gradients
/// (the surrogate loss sum(mean * dmean) + sum(value * dvalue) + sum(log_std * dlog_std) per
/// agent has exactly those gradients), each agent clipped and stepped by its own size.
impl ActorCritics for PopNet {
    fn agents(&self) -> usize {
        self.n
    }

    fn dims(&self) -> AcDims {
        let Dims { od, ad, m } = self.dims;
        AcDims { od, ad, m }
    }

    fn evaluate(&mut self, x: &[&[f32]], rows: usize, actor: bool, critic: bool) -> AcOutputs {
        tch::no_grad(|| {
            let (means, values) = self.forward_stacked(&self.rows(x, rows));
            AcOutputs {
                means: if actor {
                    Self::per_agent(&means)
                } else {
                    Vec::new()
                },
                values: if critic {
                    Self::per_agent(&values)
                } else {
                    Vec::new()
                },
            }
        })
    }

    fn forward(&mut self, x: &[&[f32]], rows: usize, critic: bool) -> AcOutputs {
        let (means, values) = self.forward_stacked(&self.rows(x, rows));
        let out = AcOutputs {
            means: Self::per_agent(&means),
            values: if critic {
                Self::per_agent(&values)
            } else {
                Vec::new()
            },
        };
        self.last = Some((means, critic.then_some(values)));
        out
    }

    fn log_std(&self) -> Option<Vec<Vec<f32>>> {
        self.log_std.as_ref().map(Self::per_agent)
    }

    fn step(&mut self, _x: &[&[f32]], rows: usize, grads: &AcGrads<'_>, step: &AdamStep<'_>) {
        let Dims { ad, m, .. } = self.dims;
        let Some((means, values)) = self.last.take() else {
            return;
        };
        let dims: &[i64] = &[1, 2];
        let mut loss =
            (means * self.blocks(grads.dmean, rows, ad)).sum_dim_intlist(dims, false, Kind::Float);
        if let (Some(v), Some(dv)) = (values, grads.dvalue) {
            loss += (v * self.blocks(dv, rows, m)).sum_dim_intlist(dims, false, Kind::Float);
        }
        if let (Some(ls), Some(dls)) = (&self.log_std, grads.dlog_std) {
            loss += (ls * self.blocks(dls, 1, ad)).sum_dim_intlist(dims, false, Kind::Float);
        }
        self.step_losses(&loss, step.max_grad_norm, step.lr);
    }
}

/// Collects `steps` steps on each agent's own environments (`envs[i]` for `batch[i]`, with its
/// exploration `sigmas[i]`), the agents in parallel on the thread pool.
pub(crate) fn collect_all<A: OnPolicy>(
    batch: &mut [&mut OnPolicyAgent<A>],
    envs: &mut [VecEnv],
    steps: usize,
    sigmas: &[Vec<f32>],
    gamma: f64,
) -> Vec<Rollout> {
    batch
        .par_iter_mut()
        .zip(envs.par_iter_mut())
        .zip(sigmas.par_iter())
        .map(|((a, e), s)| a.core.collect(e, steps, s, gamma))
        .collect()
}

/// The stacked networks and Adam states of `batch`.
pub(crate) fn gather<A: OnPolicy>(batch: &[&mut OnPolicyAgent<A>]) -> Result<PopNet, PluginError> {
    let cores: Vec<&Core> = batch.iter().map(|a| &a.core).collect();
    let opts: Vec<&FlatAdam> = batch.iter().map(|a| &a.opt).collect();
    PopNet::gather(&cores, &opts)
}

/// Copies the trained population back into `batch`: parameters, Adam states, the CPU actor.
pub(crate) fn scatter<A: OnPolicy>(
    pop: &PopNet,
    batch: &mut [&mut OnPolicyAgent<A>],
) -> Result<(), PluginError> {
    let mut opts: Vec<&mut FlatAdam> = batch.iter_mut().map(|a| &mut a.opt).collect();
    pop.scatter(&mut opts);
    for a in batch.iter_mut() {
        a.core.iteration += 1;
        a.core.refresh_cpu()?;
    }
    Ok(())
}
