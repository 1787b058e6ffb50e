//! The learner `__NAME__`: REINFORCE with a learned baseline (the vanilla policy gradient), a
//! learner that trains, with no libtorch. A skeleton written by `bench new learner __NAME__
//! --template reinforce`: change the loss, the networks and the parameters to yours, and keep
//! the test's environment of stated optimum as the check that it still learns.
//!
//! The algorithm's update is written once, over the backend interface
//! [`mecbench_backend::ActorCritics`] ([`update`]), with the loss heads of
//! [`mecbench_backend::heads`]; this crate runs it on the CPU backend
//! [`CpuActorCritic`] (`mecbench-kernels`, plain Rust). The backend owns the networks (their
//! forward and backward passes, the gradient clip, Adam); the algorithm owns the rest: the
//! batch, the returns, the advantages and the loss's gradient with respect to the networks'
//! outputs.
//!
//! # The algorithm
//!
//! Each iteration collects `steps_per_iter` env steps with the current policy, then makes one
//! Adam step of the policy and the baseline together on them (Williams 1992, "Simple
//! statistical gradient-following algorithms"; Sutton and Barto, *Reinforcement Learning*, 2nd
//! ed., 13.4):
//!
//! - **Policy**: a diagonal Gaussian `pi(a | s) = N(mu(s), diag(sigma^2))`, `mu` the backend's
//!   actor (a tanh MLP) and `log sigma` its log-std, a learned vector, one value per action.
//!   The env clips a sampled action to `[-1, 1]`; the loss uses the sample as drawn.
//! - **Return**: the scalarised reward `w . r` under the agent's weight, discounted by `gamma`
//!   to the end of the episode ([`returns_to_go`]). An episode cut by the end of the batch, or by
//!   a time limit ([`MoEnv::truncated`](mecbench_sdk::MoEnv::truncated)), takes the baseline's
//!   value of the state where it was cut as the rest of its return.
//! - **Baseline**: the backend's critic `V(s)` (a second tanh MLP, one value: the scalarised
//!   return), fitted to the returns by least squares, `L_V = 1/2 mean (V(s_t) - G_t)^2`.
//! - **Loss**: `L = L_pi + value_coef L_V`, `L_pi = -mean A_t log pi(a_t | s_t)`, the
//!   advantage `A_t = G_t - V(s_t)` normalised over the batch (mean 0, standard deviation 1;
//!   [`advantages`]) and held fixed. Its gradient with respect to the means, the log-std and the
//!   values is [`loss_heads`]: [`Gaussian::log_density`] and [`Gaussian::log_density_grad`]
//!   for `L_pi`, [`squared_error`] for `L_V`; the backend takes it back through both networks
//!   and steps by Adam.
//!
//! Why one joint step and not a policy step and then several baseline steps: the backend keeps
//! one Adam state over both networks, and its step moves every parameter. A baseline-only step
//! would still move the policy, by Adam's momentum from the last policy gradient (an old,
//! off-policy gradient used again), and would count in the bias corrections of both. The
//! joint step does not lose what separate steps give: the two networks share no parameter and
//! Adam scales each parameter's step by its own gradient's moments, so, without a clip, one
//! step of `L_pi + value_coef L_V` is one step of each network on its own loss, whatever
//! `value_coef` (it matters only against Adam's epsilon). A clip (`max_grad_norm`) is of the
//! agent's whole gradient, so there `value_coef` weighs the baseline's error against the
//! policy's: a large error in the returns' scale (hundreds on Pendulum) would shrink the
//! policy's step to nothing. So the clip is off by default.
//!
//! Why REINFORCE and not A2C: with the whole return (bootstrapped only where an episode is
//! cut) it needs no n-step or GAE bookkeeping, and one episode's terms are independent of the
//! baseline's errors, so the smallest correct learner stays short; A2C's bootstrapped targets
//! and PPO's clipped ratio ([`mecbench_backend::heads::clipped_surrogate`]) are a few functions
//! more on the same parts.
//!
//! Every random draw (initial weights, action noise) comes from the agent's [`SimRng`], seeded
//! by [`BuildContext::seed`] (and by the `seed` of [`Agent::child`] and [`Agent::snapshot`]); the
//! harness seeds the environments. The kernels' arithmetic is the process's choice
//! ([`mecbench_kernels::selected`]), so a run in the reproducible mode gives the same bits on
//! every x86-64 CPU.
//!
//! A plugin crate needs four things, all here or done by `bench new`:
//!
//! 1. a configuration struct that serde reads from a suite (its fields are the parameters),
//! 2. an implementation of the plugin trait marked `#[typetag::serde(name = "__NAME__")]`, so
//!    that `kind: __NAME__` in a suite finds it,
//! 3. a [`mecbench_sdk::register_plugin!`] block, so that `bench list` describes it,
//! 4. a `use __ident__ as _;` line in the harness's `src/plugins.rs`, so that it is
//!    linked.
//!
//! A suite names it like any learner: `learner: {kind: __NAME__}`, with a `weight` to train one
//! policy, or without one to train a front in the evolutionary framework.

#![warn(missing_docs)]

use mecbench_backend::heads::{squared_error, Gaussian};
use mecbench_backend::{AcDims, AcGrads, ActorCritics, AdamStep};
use mecbench_kernels::actor_critic::{stacked_layout, CpuActorCritic, StackedLayout, ACTOR};
use mecbench_kernels::Activation;
use mecbench_sdk::rand::{Rng, SeedableRng};
use mecbench_sdk::{
    Agent, BuildContext, Learner, LearnerInstance, LearnerWorkload, PluginError, SimRng,
    TrainReport, VecEnv,
};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// REINFORCE with a learned baseline: its parameters (see the [crate documentation](crate)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
// `deny_unknown_fields` makes a misspelt parameter an error instead of a silent default;
// `default` lets a suite leave out any parameter (the values of `Default`).
#[serde(deny_unknown_fields, default)]
pub struct __Type__ {
    /// Hidden layer widths of the policy's mean and of the baseline (tanh); empty: linear.
    pub hidden: Vec<usize>,
    /// Adam's step size, both networks.
    #[serde(deserialize_with = "mecbench_sdk::validate::positive")]
    pub lr: f64,
    /// Discount factor of the return, in [0, 1].
    #[serde(deserialize_with = "mecbench_sdk::validate::probability")]
    pub gamma: f64,
    /// Env steps of one iteration, over all env copies (rounded up to a multiple of them).
    #[serde(deserialize_with = "mecbench_sdk::validate::at_least_one")]
    pub steps_per_iter: usize,
    /// Environment copies stepped together.
    #[serde(deserialize_with = "mecbench_sdk::validate::at_least_one")]
    pub num_envs: usize,
    /// The baseline's loss's weight in the joint loss `L_pi + value_coef L_V` (it matters with
    /// a clip only; see the crate documentation).
    #[serde(deserialize_with = "mecbench_sdk::validate::positive")]
    pub value_coef: f64,
    /// The policy's log standard deviation at the start, every action.
    #[serde(deserialize_with = "mecbench_sdk::validate::finite")]
    pub log_std_init: f64,
    /// Clip the step's gradient (both networks' and the log-std's together) to this norm before
    /// Adam; none: no clip.
    pub max_grad_norm: Option<f64>,
}

impl Default for __Type__ {
    fn default() -> Self {
        __Type__ {
            hidden: vec![64, 64],
            lr: 3e-3,
            gamma: 0.99,
            steps_per_iter: 1024,
            num_envs: 1,
            value_coef: 0.5,
            log_std_init: -0.5,
            max_grad_norm: None,
        }
    }
}

// The tag after `kind:` in a suite; unique among the learners.
#[typetag::serde(name = "__NAME__")]
impl Learner for __Type__ {
    /// A trainable agent: the harness trains it under the cell's weight (or the framework's
    /// tasks' weights) and evaluates its deterministic policy.
    fn build(&self, ctx: &BuildContext) -> Result<LearnerInstance, PluginError> {
        let invalid = |param: &str, reason: String| PluginError::InvalidParam {
            plugin: "__NAME__".into(),
            param: param.into(),
            reason,
        };
        if self.hidden.contains(&0) {
            return Err(invalid("hidden", "a hidden layer of 0 units".into()));
        }
        if let Some(c) = self.max_grad_norm.filter(|c| !(c.is_finite() && *c > 0.0)) {
            return Err(invalid(
                "max_grad_norm",
                format!("{c}, not a positive number"),
            ));
        }
        if ctx.weight.len() != ctx.num_objectives {
            return Err(invalid(
                "weight",
                format!(
                    "{} values for {} objectives",
                    ctx.weight.len(),
                    ctx.num_objectives
                ),
            ));
        }
        Ok(LearnerInstance::Agent(Box::new(__Type__Agent::new(
            self.clone(),
            ctx,
        ))))
    }

    /// What the harness checks against its size limits before anything is built.
    fn workload(&self) -> LearnerWorkload {
        LearnerWorkload {
            num_envs: self.num_envs,
            hidden: self.hidden.clone(),
            steps_per_iter: self.steps_per_iter,
            ..LearnerWorkload::default()
        }
    }
}

/// One agent's batch, as [`update`] takes it: `rows` rows of observations (`rows x od`,
/// row-major), the actions as drawn (`rows x ad`) and their returns (`rows`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Batch {
    /// The observations.
    pub obs: Vec<f32>,
    /// The actions as drawn (before the env's clip).
    pub actions: Vec<f32>,
    /// The discounted returns ([`returns_to_go`]).
    pub returns: Vec<f64>,
}

/// One agent's losses in an [`update`], before its step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Losses {
    /// `L_pi = -mean A log pi` (log pi without its constant).
    pub policy: f64,
    /// `L_V = 1/2 mean (V - G)^2`.
    pub baseline: f64,
}

/// REINFORCE's update, its one definition over any backend ([`ActorCritics`]) and for a
/// population of `pop.agents()` agents (agent i: `batches[i]`, its step size `lr[i]`; one
/// agent is a population of one): the networks' outputs on each batch, the advantages and the
/// loss heads ([`loss_heads`]: forward and gradient), then the backend's step (backward from
/// the heads' gradients, the clip, Adam). The backend's critic gives one value (`m = 1`, the
/// scalarised return) and its agents have a log-std. Returns each agent's losses.
pub fn update<P: ActorCritics>(
    pop: &mut P,
    batches: &[Batch],
    lr: &[f64],
    value_coef: f64,
    max_grad_norm: Option<f64>,
) -> Result<Vec<Losses>, PluginError> {
    let AcDims { ad, m, .. } = pop.dims();
    if m != 1 || batches.len() != pop.agents() || lr.len() != pop.agents() {
        return Err(PluginError::Training(format!(
            "__NAME__: {} batches and {} step sizes for {} agents with {m} values, not 1",
            batches.len(),
            lr.len(),
            pop.agents()
        )));
    }
    let rows = batches[0].returns.len();
    let x: Vec<&[f32]> = batches.iter().map(|b| b.obs.as_slice()).collect();
    let out = pop.forward(&x, rows, true);
    let log_std = pop
        .log_std()
        .ok_or_else(|| PluginError::Training("__NAME__: the backend has no log-std".into()))?;
    let na = batches.len();
    let (mut dmean, mut dvalue, mut dls) = (
        vec![vec![0f32; rows * ad]; na],
        vec![vec![0f32; rows]; na],
        vec![vec![0f32; ad]; na],
    );
    let mut losses = Vec::with_capacity(na);
    for (i, b) in batches.iter().enumerate() {
        let adv = advantages(&b.returns, &out.values[i]);
        losses.push(loss_heads(
            b,
            &adv,
            (&out.means[i], &out.values[i], &log_std[i]),
            value_coef,
            (&mut dmean[i], &mut dvalue[i], &mut dls[i]),
        ));
    }
    let grads = AcGrads {
        dmean: &dmean,
        dvalue: Some(&dvalue),
        dlog_std: Some(&dls),
    };
    pop.step(&x, rows, &grads, &AdamStep { lr, max_grad_norm });
    Ok(losses)
}

/// The advantages `A_t = G_t - V(s_t)` of a batch's returns `g` under its values `v`,
/// normalised over the batch (mean 0, standard deviation 1, in f64).
pub fn advantages(g: &[f64], v: &[f32]) -> Vec<f32> {
    let rows = g.len() as f64;
    let adv: Vec<f64> = g.iter().zip(v).map(|(g, &v)| g - f64::from(v)).collect();
    let mean = adv.iter().sum::<f64>() / rows;
    let sd = (adv.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / rows).sqrt();
    adv.iter()
        .map(|a| ((a - mean) / (sd + 1e-8)) as f32)
        .collect()
}

/// REINFORCE's loss heads on one agent's batch of `N` rows given its networks' outputs (`mean`,
/// `N x ad`; `value`, `N`), its log-std and the advantages `adv` (held fixed): the loss `L =
/// L_pi + value_coef L_V` with `L_pi = -1/N sum_t A_t log pi(a_t | s_t)` (the Gaussian's
/// [`Gaussian::log_density`], without its constant) and `L_V = 1/(2N) sum_t (V_t - G_t)^2`
/// ([`squared_error`]). Writes `dL/d mean` (by [`Gaussian::log_density_grad`]: `d log pi / d
/// mean_j = z_j / sigma_j`, `d log pi / d log sigma_j = z_j^2 - 1`, `z_j = (a_j - mean_j) /
/// sigma_j`), `dL/d log_std` and `dL/dV` (`value_coef (V_t - G_t) / N`), and returns `L_pi` and
/// `L_V`.
pub fn loss_heads(
    batch: &Batch,
    adv: &[f32],
    (mean, value, log_std): (&[f32], &[f32], &[f32]),
    value_coef: f64,
    (dmean, dvalue, dls): (&mut [f32], &mut [f32], &mut [f32]),
) -> Losses {
    let (rows, ad) = (adv.len(), log_std.len());
    let inv_n = 1.0 / rows as f32;
    let g = Gaussian::new(log_std);
    dls.fill(0.0);
    let mut z = vec![0f32; ad];
    let (mut pl, mut sse) = (0f32, 0f32);
    for (r, &a) in adv.iter().enumerate() {
        let ra = r * ad..(r + 1) * ad;
        let logp = g.log_density(&batch.actions[ra.clone()], &mean[ra.clone()], &mut z);
        pl -= a * logp;
        g.log_density_grad(-a * inv_n, &z, &mut dmean[ra], dls);
        squared_error(
            &value[r..r + 1],
            &[batch.returns[r] as f32],
            value_coef as f32 * inv_n,
            &mut dvalue[r..r + 1],
            &mut sse,
        );
    }
    Losses {
        policy: f64::from(pl * inv_n),
        baseline: f64::from(0.5 * sse * inv_n),
    }
}

/// The initial parameters of an agent in `layout`'s order ([`stacked_layout`]), drawn from
/// `rng` layer by layer, actor then critic: each weight uniform in `+-1 / sqrt(in)` (the bound
/// of PyTorch's `nn.Linear`), the actor's last layer's scaled by 0.01 so that the first actions
/// are near 0 in every direction; every bias 0; the log-std `log_std_init`. (The critic's last
/// layer is as wide as the actor's; only its first output is the value, the others are never
/// read.)
pub fn initial_params(layout: &StackedLayout, log_std_init: f32, rng: &mut SimRng) -> Vec<f32> {
    let mut p = vec![0f32; layout.len];
    let last = layout.layers.len() - 1;
    for (l, at) in layout.layers.iter().enumerate() {
        let bound = 1.0 / (at.inp as f32).sqrt();
        for member in 0..2 {
            let scale = if l == last && member == ACTOR {
                0.01
            } else {
                1.0
            };
            for w in &mut p[layout.weights(l, member)] {
                *w = rng.random_range(-bound..bound) * scale;
            }
        }
    }
    if let Some(at) = layout.log_std_at {
        p[at..at + layout.dims.ad].fill(log_std_init);
    }
    p
}

/// One standard normal draw (Box-Muller: `sqrt(-2 ln u1) cos(2 pi u2)`, `u1` in (0, 1]).
fn normal(rng: &mut SimRng) -> f32 {
    let u1 = 1.0 - rng.random::<f64>();
    let u2 = rng.random::<f64>();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// The discounted returns of a batch of steps of `n = tail.len()` env copies (row `t * n + i`
/// is copy `i` at step `t`): `G_t = r_t + gamma * (if done_t { end_t } else { G_{t+1} })`,
/// where `end_t` is the value of the state an episode ended in (0 at a true end; the
/// baseline's value where a time limit cut it), and after the last step `G = tail[i]`, the
/// baseline's value of the state copy `i` is in.
pub fn returns_to_go(
    rewards: &[f64],
    dones: &[bool],
    end: &[f64],
    tail: &[f64],
    gamma: f64,
) -> Vec<f64> {
    let n = tail.len();
    let mut g = vec![0.0; rewards.len()];
    let mut next = tail.to_vec();
    // Backwards in time; each copy's column on its own.
    for (k, (&r, &done)) in rewards.iter().zip(dones).enumerate().rev() {
        let i = k % n;
        let rest = if done { end[k] } else { next[i] };
        g[k] = r + gamma * rest;
        next[i] = g[k];
    }
    g
}

/// The agent [`__Type__`] builds: its networks on the CPU backend (the policy's mean and
/// log-std, the baseline, Adam's state over them), the weight and the RNG.
#[derive(Clone, Debug)]
pub struct __Type__Agent {
    cfg: __Type__,
    obs_dim: usize,
    act_dim: usize,
    weight: Vec<f64>,
    rng: SimRng,
    /// The actor (the policy's mean, `obs -> act`) with its log-std, and the critic (the
    /// baseline, `obs -> 1`), one flat parameter buffer in [`stacked_layout`]'s order.
    ac: CpuActorCritic,
}

/// What [`Agent::save`] writes (`__NAME__.json`): the parameters, as f64 so that they read back
/// to the same f32 bits.
#[derive(Serialize, Deserialize)]
struct Saved {
    obs_dim: usize,
    act_dim: usize,
    params: Vec<f64>,
}

impl __Type__Agent {
    /// A fresh agent for `ctx`: the networks drawn from its seed ([`initial_params`]), Adam with
    /// PyTorch's default betas and epsilon.
    pub fn new(cfg: __Type__, ctx: &BuildContext) -> __Type__Agent {
        let mut rng = SimRng::seed_from_u64(ctx.seed);
        let (od, ad) = (ctx.obs_dim, ctx.act_dim);
        let layout = stacked_layout(AcDims { od, ad, m: 1 }, &cfg.hidden, true);
        let params = initial_params(&layout, cfg.log_std_init as f32, &mut rng);
        let ac = CpuActorCritic::fresh(layout, Activation::Tanh, params, (0.9, 0.999, 1e-8));
        __Type__Agent {
            cfg,
            obs_dim: od,
            act_dim: ad,
            weight: ctx.weight.clone(),
            rng,
            ac,
        }
    }

    /// The policy's log standard deviation, one value per action.
    pub fn log_std(&self) -> Vec<f32> {
        self.ac
            .log_std()
            .map(|mut l| l.remove(0))
            .unwrap_or_default()
    }

    /// The policy's means of `rows` observations `x` (`rows x act_dim`).
    fn means(&mut self, x: &[f32], rows: usize) -> Vec<f32> {
        self.ac.evaluate(&[x], rows, true, false).means.remove(0)
    }

    /// The baseline's values of `rows` observations `x`.
    fn values(&mut self, x: &[f32], rows: usize) -> Vec<f64> {
        let v = self.ac.evaluate(&[x], rows, false, true).values.remove(0);
        v.into_iter().map(f64::from).collect()
    }

    /// One iteration: a batch of steps, its returns, then [`update`]. Returns its losses.
    fn iterate(&mut self, envs: &mut VecEnv) -> Result<Losses, PluginError> {
        let (od, ad, n) = (self.obs_dim, self.act_dim, envs.len());
        let m = envs.num_objectives();
        let t_len = self.cfg.steps_per_iter.div_ceil(n);
        let rows = t_len * n;
        let mut batch = Batch {
            obs: Vec::with_capacity(rows * od),
            actions: vec![0f32; rows * ad],
            returns: Vec::new(),
        };
        let mut rewards = vec![0f64; rows];
        let mut dones = vec![false; rows];
        // Where a time limit cut an episode: the row and the state it was cut in.
        let mut cut_rows = Vec::new();
        let mut cut_obs = Vec::new();
        let (mut clipped, mut r_vec, mut done) =
            (vec![0f32; n * ad], vec![0f64; n * m], vec![false; n]);
        let sigma: Vec<f32> = self.log_std().iter().map(|l| l.exp()).collect();
        for t in 0..t_len {
            batch.obs.extend_from_slice(envs.obs());
            let mean = self.means(envs.obs(), n);
            let a = &mut batch.actions[t * n * ad..(t + 1) * n * ad];
            for (k, (a, mu)) in a.iter_mut().zip(mean).enumerate() {
                *a = mu + sigma[k % ad] * normal(&mut self.rng);
                clipped[k] = a.clamp(-1.0, 1.0);
            }
            envs.step_into(&clipped, &mut r_vec, &mut done);
            for i in 0..n {
                let k = t * n + i;
                rewards[k] = (0..m).map(|j| self.weight[j] * r_vec[i * m + j]).sum();
                dones[k] = done[i];
                if done[i] && envs.truncated()[i] {
                    cut_rows.push(k);
                    cut_obs.extend_from_slice(&envs.final_obs()[i * od..(i + 1) * od]);
                }
            }
        }
        // The baseline's values where each copy stands now and where episodes were cut.
        let tail = self.values(envs.obs(), n);
        let mut end = vec![0f64; rows];
        if !cut_rows.is_empty() {
            let v = self.values(&cut_obs, cut_rows.len());
            for (&k, v) in cut_rows.iter().zip(v) {
                end[k] = v;
            }
        }
        batch.returns = returns_to_go(&rewards, &dones, &end, &tail, self.cfg.gamma);
        let (coef, clip) = (self.cfg.value_coef, self.cfg.max_grad_norm);
        let losses = update(&mut self.ac, &[batch], &[self.cfg.lr], coef, clip)?[0];
        if !(losses.policy.is_finite() && losses.baseline.is_finite()) {
            return Err(PluginError::Training(format!(
                "__NAME__: a loss is not finite (policy {}, baseline {})",
                losses.policy, losses.baseline
            )));
        }
        Ok(losses)
    }

    fn state_file(dir: &Path) -> std::path::PathBuf {
        dir.join("__NAME__.json")
    }
}

impl Agent for __Type__Agent {
    fn train(&mut self, envs: &mut VecEnv, iterations: usize) -> Result<TrainReport, PluginError> {
        let start = envs.steps();
        let mut losses = Losses {
            policy: 0.0,
            baseline: 0.0,
        };
        for _ in 0..iterations {
            losses = self.iterate(envs)?;
        }
        let log_std = self.log_std();
        let std = log_std.iter().map(|l| f64::from(l.exp())).sum::<f64>() / self.act_dim as f64;
        Ok(TrainReport {
            env_steps: envs.steps() - start,
            episode_returns: envs.take_finished(),
            losses: vec![
                ("policy".into(), losses.policy),
                ("baseline".into(), losses.baseline),
                ("std".into(), std),
            ],
        })
    }

    fn act(&mut self, obs: &[f32], deterministic: bool, action: &mut [f32]) {
        let mean = self.means(obs, 1);
        let log_std = self.log_std();
        for (j, (a, mu)) in action.iter_mut().zip(mean).enumerate() {
            let noise = if deterministic {
                0.0
            } else {
                log_std[j].exp() * normal(&mut self.rng)
            };
            *a = (mu + noise).clamp(-1.0, 1.0);
        }
    }

    fn child(&self, weight: &[f64], seed: u64) -> Result<Box<dyn Agent>, PluginError> {
        let mut child = self.clone();
        child.weight = weight.to_vec();
        child.rng = SimRng::seed_from_u64(seed);
        Ok(Box::new(child))
    }

    fn weight(&self) -> &[f64] {
        &self.weight
    }

    fn num_envs(&self) -> usize {
        self.cfg.num_envs
    }

    fn save(&self, dir: &Path) -> Result<(), PluginError> {
        let saved = Saved {
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            params: self.ac.st.params.iter().map(|&x| f64::from(x)).collect(),
        };
        let path = Self::state_file(dir);
        let text = serde_json::to_string(&saved).map_err(|e| PluginError::Format {
            context: format!("__NAME__: save to {}", path.display()),
            source: Box::new(e),
        })?;
        std::fs::create_dir_all(dir)
            .and_then(|()| std::fs::write(&path, text))
            .map_err(|e| PluginError::io("__NAME__: save to ", &path, e))
    }

    fn load(&mut self, dir: &Path) -> Result<(), PluginError> {
        let path = Self::state_file(dir);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| PluginError::io("__NAME__: load from ", &path, e))?;
        let saved: Saved = serde_json::from_str(&text).map_err(|e| PluginError::Format {
            context: format!("__NAME__: load from {}", path.display()),
            source: Box::new(e),
        })?;
        let params = &mut self.ac.st.params;
        if (saved.obs_dim, saved.act_dim) != (self.obs_dim, self.act_dim)
            || saved.params.len() != params.len()
        {
            return Err(PluginError::Mismatch(format!(
                "__NAME__: {} holds an agent of {} observations and {} actions with {} \
                 parameters, not this one's {} and {} with {}",
                path.display(),
                saved.obs_dim,
                saved.act_dim,
                saved.params.len(),
                self.obs_dim,
                self.act_dim,
                params.len()
            )));
        }
        params
            .iter_mut()
            .zip(&saved.params)
            .for_each(|(t, &f)| *t = f as f32);
        Ok(())
    }
}

// What `bench list` prints: `config` is the type above, its `Default` gives the defaults; each
// parameter as `"field" => "meaning (unit)"`.
mecbench_sdk::register_plugin! {
    kind: Learner,
    name: "__NAME__",
    config: __Type__,
    summary: "REINFORCE with a learned baseline, a Gaussian policy over the backend interface, on the CPU kernels (a bench new skeleton)",
    params: [
        "hidden" => "hidden layer widths of the policy's mean and the baseline (tanh)",
        "lr" => "Adam's step size, both networks",
        "gamma" => "discount factor of the return, in [0, 1]",
        "steps_per_iter" => "env steps of one iteration, over all env copies",
        "num_envs" => "environment copies stepped together",
        "value_coef" => "the baseline's loss's weight in the joint loss (matters with a clip only)",
        "log_std_init" => "the policy's log standard deviation at the start",
        "max_grad_norm" => "clip the joint gradient to this norm before Adam; null: no clip",
    ],
}

#[cfg(test)]
mod tests {
    use super::*;
    use mecbench_sdk::{EnvFactory, MoEnv};
    use std::sync::Arc;

    /// A one-step task of two objectives with a stated optimum. The observation is one value
    /// `o`, uniform in [-1, 1], drawn at reset from the episode's seed; the action `a` (one
    /// value, clipped to [-1, 1]) earns `r = (-(a - t1)^2, -(a - t2)^2)` with the targets
    /// `t1 = 0.5 + 0.4 o` and `t2 = -0.5 + 0.4 o`. Under the weight `(w1, w2)` (summing to 1)
    /// the scalarised reward `-w1 (a - t1)^2 - w2 (a - t2)^2` is greatest at the weighted mean
    /// of the targets, `a*(o) = w1 t1 + w2 t2 = 0.4 o + 0.5 (w1 - w2)`, where it is
    /// `-w1 w2 (t1 - t2)^2 = -w1 w2`: for `w = (0.75, 0.25)`, `a* = 0.4 o + 0.25` and the
    /// optimal return `-0.1875`, for every `o`.
    struct Targets {
        o: f32,
    }

    impl Targets {
        /// The rewards of action `a` at observation `o`.
        fn rewards(o: f32, a: f32) -> [f64; 2] {
            let (o, a) = (f64::from(o), f64::from(a.clamp(-1.0, 1.0)));
            let (t1, t2) = (0.5 + 0.4 * o, -0.5 + 0.4 * o);
            [-(a - t1).powi(2), -(a - t2).powi(2)]
        }
    }

    impl MoEnv for Targets {
        fn obs_dim(&self) -> usize {
            1
        }
        fn act_dim(&self) -> usize {
            1
        }
        fn num_objectives(&self) -> usize {
            2
        }
        fn reset(&mut self, seed: u64, obs: &mut [f32]) {
            self.o = SimRng::seed_from_u64(seed).random_range(-1.0..=1.0);
            obs[0] = self.o;
        }
        fn step(&mut self, action: &[f32], obs: &mut [f32], reward: &mut [f64]) -> bool {
            reward.copy_from_slice(&Targets::rewards(self.o, action[0]));
            obs[0] = self.o;
            true
        }
    }

    const W: [f64; 2] = [0.75, 0.25];

    /// An agent of the defaults but for a smaller network and batch (a test in the debug
    /// profile must be quick).
    fn agent(seed: u64) -> Box<dyn Agent> {
        let cfg = __Type__ {
            hidden: vec![16],
            steps_per_iter: 128,
            ..__Type__::default()
        };
        let ctx = BuildContext {
            obs_dim: 1,
            act_dim: 1,
            num_objectives: 2,
            weight: W.to_vec(),
            seed,
            cuda: false,
        };
        match cfg.build(&ctx) {
            Ok(LearnerInstance::Agent(a)) => a,
            other => panic!("an agent, not {other:?}"),
        }
    }

    /// The deterministic policy's mean scalarised return at 101 evenly spread observations,
    /// and its largest distance from `a*`. The return is the optimum less the mean square
    /// distance from `a*`: `-w1 (a - t1)^2 - w2 (a - t2)^2 = -(a - a*)^2 - w1 w2 (t1 - t2)^2`.
    fn judge(agent: &mut dyn Agent) -> (f64, f64) {
        let (mut ret, mut worst) = (0.0, 0.0f64);
        for k in 0..=100 {
            let o = -1.0 + k as f32 / 50.0;
            let mut a = [0f32];
            agent.act(&[o], true, &mut a);
            let r = Targets::rewards(o, a[0]);
            ret += (W[0] * r[0] + W[1] * r[1]) / 101.0;
            worst = worst.max((f64::from(a[0]) - (0.4 * f64::from(o) + 0.25)).abs());
        }
        (ret, worst)
    }

    #[test]
    fn learns_the_weighted_target_of_a_one_step_task() {
        let factory: EnvFactory = Arc::new(|| Box::new(Targets { o: 0.0 }) as Box<dyn MoEnv>);
        let mut envs = VecEnv::new(&factory, 1, 3);
        let mut agent = agent(7);
        // At the start the actions are near 0, so the return is about the optimum less the
        // mean of (0.4 o + 0.25)^2 over the 101 observations, 0.0625 + 0.16 * 0.34 = 0.117:
        // -0.304.
        let (before, _) = judge(agent.as_mut());
        assert!((before + 0.304).abs() < 0.01, "{before}");
        // 300 iterations of 128 one-step episodes (about 0.7 s in the debug profile).
        let report = agent.train(&mut envs, 300).expect("trains");
        assert_eq!(report.env_steps, 300 * 128);
        assert_eq!(report.episode_returns.len(), 300 * 128);
        let (after, worst) = judge(agent.as_mut());
        // Within 0.05 of a* in root mean square (within 0.05^2 of the optimum's return), and
        // within 0.1 everywhere. (These seeds give 0.020 and 0.030; twelve other pairs of agent
        // and env seeds gave 0.009 to 0.028 and 0.020 to 0.055.)
        assert!(
            after > -0.1875 - 0.0025,
            "mean return {after}, optimum -0.1875"
        );
        assert!(worst < 0.1, "the action is up to {worst} from a*");
    }

    #[test]
    fn the_returns_by_hand() {
        // Two copies, three steps, gamma 0.5. Copy 0 ends at step 1 (a true end) and starts
        // again; copy 1 is cut by a time limit at step 0 (the state's value 4), then runs on.
        // The baseline gives 10 (copy 0) and 20 (copy 1) after the batch.
        let rewards = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let dones = [false, true, true, false, false, false];
        let end = [0.0, 4.0, 0.0, 0.0, 0.0, 0.0];
        let g = returns_to_go(&rewards, &dones, &end, &[10.0, 20.0], 0.5);
        // Copy 0: G_2 = 5 + 0.5 10 = 10, G_1 = 3 (the end), G_0 = 1 + 0.5 3 = 2.5.
        // Copy 1: G_2 = 6 + 0.5 20 = 16, G_1 = 4 + 0.5 16 = 12, G_0 = 2 + 0.5 4 = 4.
        assert_eq!(g, vec![2.5, 4.0, 3.0, 12.0, 10.0, 16.0]);
    }

    #[test]
    fn the_policy_gradient_matches_finite_differences() {
        // Two rows of two actions; the loss's slope in each mean, log std and value, by central
        // differences of the loss itself (the advantages held fixed, as the update does).
        let batch = Batch {
            obs: vec![0.0; 2],
            actions: vec![0.3, -0.2, 0.9, 0.1],
            returns: vec![0.4, -1.2],
        };
        let mean = [0.1f32, 0.2, 0.5, -0.4];
        let log_std = [-0.5f32, 0.2];
        let value = [0.1f32, -0.5];
        let adv = [1.5f32, -0.7];
        let coef = 0.5;
        let (mut dm, mut ds, mut dv) = ([0f32; 4], [0f32; 2], [0f32; 2]);
        loss_heads(
            &batch,
            &adv,
            (&mean, &value, &log_std),
            coef,
            (&mut dm, &mut dv, &mut ds),
        );
        let loss = |mean: &[f32], value: &[f32], log_std: &[f32]| {
            let (mut a, mut b, mut c) = ([0f32; 4], [0f32; 2], [0f32; 2]);
            let l = loss_heads(
                &batch,
                &adv,
                (mean, value, log_std),
                coef,
                (&mut a, &mut b, &mut c),
            );
            l.policy + coef * l.baseline
        };
        let h = 1e-3f32;
        let check = |what: &str, k: usize, fd: f64, d: f32| {
            assert!(
                (fd - f64::from(d)).abs() < 1e-3,
                "{what} {k}: {fd} against {d}"
            );
        };
        for k in 0..4 {
            let (mut up, mut down) = (mean, mean);
            up[k] += h;
            down[k] -= h;
            let fd =
                (loss(&up, &value, &log_std) - loss(&down, &value, &log_std)) / f64::from(2.0 * h);
            check("mean", k, fd, dm[k]);
        }
        for j in 0..2 {
            let (mut up, mut down) = (log_std, log_std);
            up[j] += h;
            down[j] -= h;
            let fd = (loss(&mean, &value, &up) - loss(&mean, &value, &down)) / f64::from(2.0 * h);
            check("log std", j, fd, ds[j]);
        }
        for r in 0..2 {
            let (mut up, mut down) = (value, value);
            up[r] += h;
            down[r] -= h;
            let fd =
                (loss(&mean, &up, &log_std) - loss(&mean, &down, &log_std)) / f64::from(2.0 * h);
            check("value", r, fd, dv[r]);
        }
        // dL/dV by hand: value_coef (V - G) / N.
        assert!((dv[0] - 0.5 * (0.1 - 0.4) / 2.0).abs() < 1e-7, "{dv:?}");
    }

    #[test]
    fn save_and_load_give_the_same_policy_and_a_child_takes_its_weight() {
        let factory: EnvFactory = Arc::new(|| Box::new(Targets { o: 0.0 }) as Box<dyn MoEnv>);
        let mut envs = VecEnv::new(&factory, 1, 5);
        let mut trained = agent(1);
        trained.train(&mut envs, 3).expect("trains");
        let dir = std::env::temp_dir().join(format!("__NAME__-test-{}", std::process::id()));
        trained.save(&dir).expect("saves");
        let mut loaded = agent(2);
        loaded.load(&dir).expect("loads");
        std::fs::remove_dir_all(&dir).expect("cleans up");
        for o in [-1.0f32, -0.3, 0.0, 0.6, 1.0] {
            let (mut x, mut y) = ([0f32], [0f32]);
            trained.act(&[o], true, &mut x);
            loaded.act(&[o], true, &mut y);
            assert_eq!(x[0].to_bits(), y[0].to_bits(), "at {o}");
        }
        let child = trained.child(&[0.5, 0.5], 9).expect("a child");
        assert_eq!(child.weight(), &[0.5, 0.5]);
        assert_eq!(trained.weight(), &W);
    }
}
