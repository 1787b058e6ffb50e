//! The shared core of the off-policy learners (`sac`, `td3`): their common settings, the state
//! besides the networks ([`Core`]: dimensions, weight, RNG, replay buffer, counters), the
//! [`OffPolicy`] trait an algorithm implements, the one [`OffPolicyAgent`] that runs any of them
//! as an [`Agent`], and the one training loop (random warm-up actions, one gradient update per
//! environment step). The replay buffer is in [`crate::replay`], the twin vector critics in
//! [`crate::critic`], save/load in [`crate::checkpoint`]. Each algorithm's exploration and
//! update are written once over [`mecbench_backend::OffPolicyNets`] and run on the agent's
//! backend: the project's CPU kernels ([`CpuOffPolicy`], taken out of the agent's stores by
//! [`crate::fused_off`] for a `train` call; a population trains its agents in parallel, each by
//! that loop) or libtorch's ([`OffPolicy::Pop`], one agent or a lockstep population).
//!
//! Design notes:
//! - Episode ends: a true terminal (the UAV-MEC's last slot, whose index is in the observation)
//!   drops the Bellman bootstrap term; a time-limit truncation the observation does not show
//!   (Pendulum's 200 steps, [`mecbench_sdk::MoEnv::truncated`]) keeps it, with the episode's
//!   final observation ([`VecEnv::final_obs`]) stored as the next one.
//! - Rewards are not rescaled: the UAV-MEC rewards are already divided by D_ref and E_ref, so
//!   the components are commensurate, and a running normaliser would make the rewards stored in
//!   the buffer non-stationary. The weight sums to one, so an entropy bonus added to every
//!   component adds exactly once to w . Q.

use crate::replay::{RawBatch, ReplayBuffer};
use crate::validate::{check_weight, invalid};
use mecbench_backend::OffPolicyNets;
use mecbench_kernels::off_policy::CpuOffPolicy;
use mecbench_nn::nn::Activation;
use mecbench_sdk::rand::Rng;
use mecbench_sdk::{Agent, Backend, BuildContext, PluginError, SimRng, TrainReport, VecEnv};
use std::path::Path;
use tch::{nn, Device, Tensor};

/// The settings both off-policy learners share (copied from their configs).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Settings {
    pub buffer_size: usize,
    pub learning_starts: usize,
    pub batch_size: usize,
    pub gamma: f64,
    pub tau: f64,
    pub learning_rate: f64,
    pub hidden: Vec<usize>,
    pub activation: Activation,
    pub steps_per_iter: usize,
    pub num_envs: usize,
    /// Vectorised steps between trainings (SB3's `train_freq`).
    pub train_freq: usize,
    /// Updates per training; -1: one per env step collected since the last (SB3's
    /// `gradient_steps`).
    pub gradient_steps: i64,
    pub inherit_replay: bool,
    pub backend: Backend,
}

/// What both agents keep besides their networks: dimensions, weight, RNG, buffer, counters.
pub(crate) struct Core {
    pub s: Settings,
    pub obs_dim: usize,
    pub act_dim: usize,
    pub m: usize,
    pub weight: Vec<f64>,
    /// The weight as a `[m]` tensor on `device`.
    pub w: Tensor,
    pub device: Device,
    pub cuda: bool,
    /// Whether it trains by the project's CPU kernels ([`crate::fused_off`], `backend: cpu`)
    /// or by libtorch (`backend: torch`): the learner's `backend` resolved for the device.
    pub fused: bool,
    pub rng: SimRng,
    pub buffer: ReplayBuffer,
    /// Environment steps taken by this agent and its ancestors.
    pub steps: u64,
    /// Gradient updates made by this agent and its ancestors.
    pub updates: u64,
    /// Vectorised steps since the last training (see `train_freq`).
    pub since_train: usize,
}

/// The weight as a `[m]` f32 tensor on `device`.
pub(crate) fn weight_tensor(weight: &[f64], device: Device) -> Tensor {
    let w: Vec<f32> = weight.iter().map(|&x| x as f32).collect();
    Tensor::from_slice(&w).to_device(device)
}

impl Core {
    /// The state of a fresh agent for `ctx`.
    pub fn new(kind: &str, ctx: &BuildContext, s: Settings) -> Result<Core, PluginError> {
        if ctx.obs_dim == 0 || ctx.act_dim == 0 || ctx.num_objectives == 0 {
            return Err(invalid(
                kind,
                "env",
                format!(
                    "needs obs_dim, act_dim, num_objectives >= 1, got {}, {}, {}",
                    ctx.obs_dim, ctx.act_dim, ctx.num_objectives
                ),
            ));
        }
        check_weight(kind, &ctx.weight, ctx.num_objectives)?;
        if s.batch_size > s.buffer_size {
            return Err(invalid(
                kind,
                "batch_size",
                format!("{} exceeds buffer_size {}", s.batch_size, s.buffer_size),
            ));
        }
        let fused = s
            .backend
            .resolve(ctx.cuda)
            .map_err(|e| invalid(kind, "backend", e))?
            == Backend::Cpu;
        let device = mecbench_nn::nn::device(ctx.cuda)
            .map_err(|e| invalid(kind, "device", e.to_string()))?;
        Ok(Core {
            buffer: ReplayBuffer::new(s.buffer_size, ctx.obs_dim, ctx.act_dim, ctx.num_objectives),
            s,
            obs_dim: ctx.obs_dim,
            act_dim: ctx.act_dim,
            m: ctx.num_objectives,
            w: weight_tensor(&ctx.weight, device),
            weight: ctx.weight.clone(),
            device,
            cuda: ctx.cuda,
            fused,
            rng: mecbench_sdk::rng::stream_rng(ctx.seed, "agent", 0),
            steps: 0,
            updates: 0,
            since_train: 0,
        })
    }

    /// A child's state: the new weight and RNG stream; counters (so no second random warm-up)
    /// and, with `inherit_replay` and `replay`, a copy of the replay buffer (`replay` is false
    /// for a snapshot, which is never trained).
    pub fn child(
        &self,
        kind: &str,
        weight: &[f64],
        seed: u64,
        replay: bool,
    ) -> Result<Core, PluginError> {
        check_weight(kind, weight, self.m)?;
        Ok(Core {
            s: self.s.clone(),
            obs_dim: self.obs_dim,
            act_dim: self.act_dim,
            m: self.m,
            weight: weight.to_vec(),
            w: weight_tensor(weight, self.device),
            device: self.device,
            cuda: self.cuda,
            fused: self.fused,
            rng: mecbench_sdk::rng::stream_rng(seed, "agent", 0),
            buffer: if replay && self.s.inherit_replay {
                self.buffer.clone()
            } else {
                ReplayBuffer::new(self.s.buffer_size, self.obs_dim, self.act_dim, self.m)
            },
            steps: self.steps,
            updates: self.updates,
            since_train: 0,
        })
    }

    /// `n` uniform random actions in [-1, 1] (the warm-up before `learning_starts`).
    pub fn random_actions(&mut self, out: &mut [f32]) {
        for a in out.iter_mut() {
            *a = self.rng.random_range(-1.0f32..=1.0);
        }
    }
}

/// What the shared agent and training loop need from an off-policy algorithm. The implementor
/// holds the algorithm's config, its networks, their target copies and optimisers; the state
/// besides them is the agent's [`Core`].
pub(crate) trait OffPolicy: Send + Sized + 'static {
    /// The learner's tag, for messages and saved files.
    const NAME: &'static str;
    /// Exploration actions (`[n, act_dim]`, in [-1, 1]) for observations `[n, obs_dim]`, by
    /// libtorch without gradient tracking: [`Agent::act`]'s (training explores by
    /// [`OffPolicy::explore_on`]).
    fn explore(&mut self, core: &mut Core, obs: &Tensor) -> Tensor;
    /// The deterministic actions for observations `[n, obs_dim]` (without gradient tracking).
    fn deterministic(&self, core: &Core, obs: &Tensor) -> Tensor;
    /// A copy of the networks (parameters; fresh optimiser states) for the agent of `core`.
    fn copy(&self, core: &Core) -> Result<Self, PluginError>;
    /// The parameter stores saved, by file name, in a fixed order.
    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)>;
    /// The same, to load into.
    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)>;
    /// Points the optimisers and flat target buffers at the variables again (after a load).
    fn relink(&mut self);
    /// The state saved beyond the shared one (`extra` of `state.json`).
    fn extra(&self) -> serde_json::Value {
        serde_json::json!({})
    }
    /// Takes back what [`OffPolicy::extra`] saved.
    fn restore(&mut self, _extra: &serde_json::Value) {}
    /// Reads the networks and optimiser states into the CPU backend for a `train` call.
    fn fuse(&self, core: &Core) -> Result<CpuOffPolicy, PluginError>;
    /// Writes the CPU backend's trained state back.
    fn unfuse(&mut self, nets: &CpuOffPolicy) -> Result<(), PluginError>;
    /// The libtorch backend: the networks of N agents stacked ([`crate::offpolicy_lockstep`]).
    type Pop: OffPolicyNets;
    /// Whether the agent of `self` and `core` and that of `other` and `other_core` can train
    /// in lockstep (the same config and counters, stackable networks).
    fn lockstep_with(&self, core: &Core, other: &Self, other_core: &Core) -> bool;
    /// The stacked networks and optimiser states of `batch` (one agent, or agents
    /// [`OffPolicy::lockstep_with`] accepted).
    fn gather(batch: &[&mut OffPolicyAgent<Self>]) -> Result<Self::Pop, PluginError>;
    /// Copies the trained population back into `batch` (the order of [`OffPolicy::gather`]).
    fn scatter(pop: &Self::Pop, batch: &mut [&mut OffPolicyAgent<Self>]);
    /// The algorithm's exploration for every agent of `batch` on any backend (`nets`, the
    /// agents' networks): actions `n x act_dim` in [-1, 1] for each agent's observations
    /// `obs[i]` (`n x obs_dim`) into `out[i]`, each agent's noise from its own RNG.
    fn explore_on<N: OffPolicyNets>(
        nets: &mut N,
        batch: &mut [&mut OffPolicyAgent<Self>],
        obs: &[&[f32]],
        n: usize,
        out: &mut [&mut [f32]],
    );
    /// The algorithm's one gradient update of every agent of `batch` on its own minibatch
    /// `b[i]`, on any backend; each agent's losses by name.
    fn update_on<N: OffPolicyNets>(
        nets: &mut N,
        batch: &mut [&mut OffPolicyAgent<Self>],
        b: &[&RawBatch],
    ) -> Vec<Vec<(&'static str, f64)>>;
    /// Libtorch's training of `batch` in lockstep (agents [`OffPolicy::lockstep_with`]
    /// accepted), `iterations` iterations on `envs[k]` for `batch[k]`; each agent's report. The
    /// algorithms run [`crate::offpolicy_lockstep::train`], which builds on this module.
    fn train_lockstep(
        batch: &mut [&mut OffPolicyAgent<Self>],
        envs: &mut [VecEnv],
        iterations: usize,
    ) -> Result<Vec<TrainReport>, PluginError>;
}

/// The agent of every off-policy learner: the algorithm `A` (config, networks, optimisers) and
/// the shared [`Core`].
pub struct OffPolicyAgent<A> {
    pub(crate) algo: A,
    pub(crate) core: Core,
}

impl<A: OffPolicy> OffPolicyAgent<A> {
    /// A child: copies of all parameters, fresh Adam states, the new weight and RNG stream,
    /// the parent's counters and (with `inherit_replay`) replay buffer.
    pub(crate) fn child_agent(&self, weight: &[f64], seed: u64) -> Result<Self, PluginError> {
        self.copy_agent(weight, seed, true)
    }

    /// A copy of the agent; its replay buffer only with `replay` (and `inherit_replay`).
    fn copy_agent(&self, weight: &[f64], seed: u64, replay: bool) -> Result<Self, PluginError> {
        let core = self.core.child(A::NAME, weight, seed, replay)?;
        let algo = self.algo.copy(&core)?;
        Ok(OffPolicyAgent { algo, core })
    }

    /// The parameter stores, in a fixed order (tests compare them).
    #[cfg(test)]
    pub(crate) fn stores(&self) -> Vec<&nn::VarStore> {
        self.algo.stores().into_iter().map(|(_, s)| s).collect()
    }
}

impl<A: OffPolicy> Agent for OffPolicyAgent<A> {
    fn train(&mut self, envs: &mut VecEnv, iterations: usize) -> Result<TrainReport, PluginError> {
        train(self, envs, iterations)
    }

    fn act(&mut self, obs: &[f32], deterministic: bool, action: &mut [f32]) {
        let (od, ad, dev) = (self.core.obs_dim, self.core.act_dim, self.core.device);
        let x = mecbench_nn::nn::matrix(&obs[..od], 1, od, dev);
        let a = tch::no_grad(|| {
            if deterministic {
                self.algo.deterministic(&self.core, &x)
            } else {
                self.algo.explore(&mut self.core, &x)
            }
        });
        action[..ad].copy_from_slice(&mecbench_nn::nn::to_vec(&a));
    }

    fn child(&self, weight: &[f64], seed: u64) -> Result<Box<dyn Agent>, PluginError> {
        Ok(Box::new(self.child_agent(weight, seed)?))
    }

    /// A copy without the replay buffer: a snapshot is evaluated and archived, never trained.
    fn snapshot(&self, seed: u64) -> Result<Box<dyn Agent>, PluginError> {
        Ok(Box::new(self.copy_agent(&self.core.weight, seed, false)?))
    }

    fn weight(&self) -> &[f64] {
        &self.core.weight
    }

    fn num_envs(&self) -> usize {
        self.core.s.num_envs
    }

    /// The algorithm's parameter stores (one `<name>.ot` each) and `state.json` (weight,
    /// counters, the algorithm's extra state). Not saved: the replay buffer, Adam states, the
    /// RNG.
    fn save(&self, dir: &Path) -> Result<(), PluginError> {
        self.core
            .save(A::NAME, dir, &self.algo.stores(), self.algo.extra())
    }

    fn load(&mut self, dir: &Path) -> Result<(), PluginError> {
        let extra = self.core.load(A::NAME, dir, &mut self.algo.stores_mut())?;
        self.algo.restore(&extra);
        self.algo.relink();
        Ok(())
    }

    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(self)
    }

    /// Libtorch's lockstep path batches the agents; the fused path runs each agent's own
    /// computation (see `train_lockstep`).
    fn lockstep_batches(&self) -> bool {
        !self.core.fused
    }

    /// The agents in lockstep ([`crate::offpolicy_lockstep`]) where they can run as one (the
    /// same config and counters, stacked twin critics, equal environment copies, at least two
    /// agents); else `None`.
    fn train_lockstep(
        &mut self,
        others: &mut [Box<dyn Agent>],
        envs: &mut [VecEnv],
        iterations: usize,
    ) -> Option<Result<Vec<TrainReport>, PluginError>> {
        if others.is_empty()
            || envs.len() != others.len() + 1
            || envs.iter().any(|e| e.len() != envs[0].len())
            || !self.algo.lockstep_with(&self.core, &self.algo, &self.core)
        {
            return None;
        }
        let mut rest: Vec<&mut Self> = Vec::with_capacity(others.len());
        for o in others.iter_mut() {
            let a = o.as_any_mut()?.downcast_mut::<Self>()?;
            if !self.algo.lockstep_with(&self.core, &a.algo, &a.core) {
                return None;
            }
            rest.push(a);
        }
        let mut batch: Vec<&mut Self> = std::iter::once(self).chain(rest).collect();
        if batch[0].core.fused {
            // Each agent's fused training is its own computation: the population runs them
            // on the thread pool, and each ends as it would alone.
            use rayon::prelude::*;
            return Some(
                batch
                    .par_iter_mut()
                    .zip(envs.par_iter_mut())
                    .map(|(a, e)| train_by(a, e, iterations, true))
                    .collect(),
            );
        }
        Some(A::train_lockstep(&mut batch, envs, iterations))
    }
}

/// The off-policy training loop: `iterations` x `steps_per_iter` environment steps (rounded up
/// to whole vectorised steps); uniform random actions until `learning_starts` steps were taken,
/// then the algorithm's exploration; after `learning_starts`, every `train_freq` vectorised
/// steps, `gradient_steps` gradient updates (by default one per environment step collected) on
/// uniform minibatches of `batch_size` (once the buffer holds a batch).
pub(crate) fn train<A: OffPolicy>(
    agent: &mut OffPolicyAgent<A>,
    envs: &mut VecEnv,
    iterations: usize,
) -> Result<TrainReport, PluginError> {
    let fused = agent.core.fused;
    train_by(agent, envs, iterations, fused)
}

/// [`train`] on the CPU backend (`fused`: [`crate::fused_off`]) or on libtorch's (the agent a
/// population of one): the networks are taken out of the agent's stores for the call and
/// written back at its end, also when it fails.
pub(crate) fn train_by<A: OffPolicy>(
    agent: &mut OffPolicyAgent<A>,
    envs: &mut VecEnv,
    iterations: usize,
    fused: bool,
) -> Result<TrainReport, PluginError> {
    if fused {
        let mut nets = agent.algo.fuse(&agent.core)?;
        let out = train_loop(agent, envs, iterations, &mut nets);
        agent.algo.unfuse(&nets)?;
        out
    } else {
        let mut pop = A::gather(&[&mut *agent])?;
        let out = train_loop(agent, envs, iterations, &mut pop);
        A::scatter(&pop, &mut [&mut *agent]);
        out
    }
}

fn train_loop<A: OffPolicy, N: OffPolicyNets>(
    agent: &mut OffPolicyAgent<A>,
    envs: &mut VecEnv,
    iterations: usize,
    nets: &mut N,
) -> Result<TrainReport, PluginError> {
    let mut raw = RawBatch::default();
    let n = envs.len();
    let (od, ad, m) = (envs.obs_dim(), envs.act_dim(), envs.num_objectives());
    {
        let c = &agent.core;
        if (od, ad, m) != (c.obs_dim, c.act_dim, c.m) {
            return Err(PluginError::Training(format!(
                "{}: environment dims (obs {od}, act {ad}, objectives {m}) differ from the \
                 agent's ({}, {}, {})",
                A::NAME,
                c.obs_dim,
                c.act_dim,
                c.m
            )));
        }
    }
    let mut report = TrainReport::default();
    let mut obs = vec![0f32; n * od];
    let mut actions = vec![0f32; n * ad];
    let mut rewards = vec![0f64; n * m];
    let mut dones = vec![false; n];
    for _ in 0..iterations {
        let mut sums: Vec<(&'static str, f64)> = Vec::new();
        let mut count = 0usize;
        let mut taken = 0usize;
        let steps_per_iter = agent.core.s.steps_per_iter;
        while taken < steps_per_iter {
            obs.copy_from_slice(envs.obs());
            let warm = agent.core.steps < agent.core.s.learning_starts as u64;
            if warm {
                agent.core.random_actions(&mut actions);
            } else {
                A::explore_on(nets, &mut [&mut *agent], &[&obs], n, &mut [&mut actions]);
            }
            envs.step_into(&actions, &mut rewards, &mut dones);
            let c = &mut agent.core;
            for i in 0..n {
                // A time-limit end (truncation) is not terminal: store the episode's final
                // observation as the next one and keep the bootstrap term.
                let (next, terminal) = if dones[i] {
                    (envs.final_obs(), !envs.truncated()[i])
                } else {
                    (envs.obs(), false)
                };
                c.buffer.push(
                    &obs[i * od..(i + 1) * od],
                    &actions[i * ad..(i + 1) * ad],
                    &rewards[i * m..(i + 1) * m],
                    &next[i * od..(i + 1) * od],
                    terminal,
                );
            }
            c.steps += n as u64;
            taken += n;
            report.env_steps += n as u64;
            // Train every `train_freq` vectorised steps (SB3's `train_freq`), `gradient_steps`
            // updates, or one per env step collected since the last training when it is -1.
            c.since_train += 1;
            if c.since_train < c.s.train_freq {
                continue;
            }
            let collected = c.since_train * n;
            c.since_train = 0;
            let ready = c.steps >= c.s.learning_starts as u64 && c.buffer.len() >= c.s.batch_size;
            if !ready {
                continue;
            }
            let updates = if c.s.gradient_steps < 0 {
                collected
            } else {
                c.s.gradient_steps as usize
            };
            for _ in 0..updates {
                let c = &mut agent.core;
                c.updates += 1;
                let updates = c.updates;
                let idx = c.buffer.sample_indices(&mut c.rng, c.s.batch_size);
                c.buffer.gather_raw(&idx, &mut raw);
                let losses = A::update_on(nets, &mut [&mut *agent], &[&raw])
                    .pop()
                    .unwrap_or_default();
                for (name, v) in &losses {
                    if !v.is_finite() {
                        return Err(PluginError::Training(format!(
                            "{}: {name} loss is {v} at update {updates}",
                            A::NAME
                        )));
                    }
                }
                if sums.is_empty() {
                    sums = losses;
                } else {
                    for (s, (_, v)) in sums.iter_mut().zip(losses) {
                        s.1 += v;
                    }
                }
                count += 1;
            }
        }
        if count > 0 {
            report.losses = sums
                .into_iter()
                .map(|(k, v)| (k.to_string(), v / count as f64))
                .collect();
        }
    }
    report.episode_returns = envs.take_finished();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use crate::testutil::{bandit_ctx, bandit_envs, pendulum_ctx, pendulum_envs, scratch};
    use mecbench_sdk::{BuildContext, Learner, LearnerInstance, VecEnv};

    /// A fingerprint of an agent's saved parameters (every `.ot` file of `dir`, variables by
    /// name): the sum of all values and a position-weighted sum, in f64.
    fn fingerprint(dir: &std::path::Path) -> Vec<f64> {
        let mut files: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "ot"))
            .collect();
        files.sort();
        let mut out = Vec::new();
        for f in files {
            let mut named = tch::Tensor::load_multi(&f).unwrap();
            named.sort_by(|a, b| a.0.cmp(&b.0));
            let (mut s, mut ws) = (0f64, 0f64);
            for (_, t) in named {
                let v = mecbench_nn::nn::to_vec(&t.flatten(0, -1));
                for (k, x) in v.iter().enumerate() {
                    s += *x as f64;
                    ws += *x as f64 * (k % 13 + 1) as f64;
                }
            }
            out.push(s);
            out.push(ws);
        }
        out
    }

    /// Trains the learner of `yaml` for two iterations on `envs` under `ctx`: the parameter
    /// fingerprint, the sum of the episode returns and the last losses.
    fn run(yaml: &str, ctx: &BuildContext, mut envs: VecEnv) -> (Vec<f64>, f64, Vec<f64>) {
        tch::set_num_threads(1);
        let l: Box<dyn Learner> = serde_yaml::from_str(yaml).unwrap();
        let LearnerInstance::Agent(mut a) = l.build(ctx).unwrap() else {
            panic!("not an agent")
        };
        let mut ret = 0.0;
        let mut losses = Vec::new();
        for _ in 0..2 {
            // By the CPU backend, whose numbers these are (libtorch's agrees to float
            // tolerance: `fused_off`'s and `backends`' tests).
            let any = a.as_any_mut().unwrap();
            let rep = if any.is::<crate::sac::SacAgent>() {
                let s = any.downcast_mut::<crate::sac::SacAgent>().unwrap();
                super::train_by(s, &mut envs, 1, true)
            } else {
                let t = any.downcast_mut::<crate::td3::Td3Agent>().unwrap();
                super::train_by(t, &mut envs, 1, true)
            }
            .unwrap();
            ret += rep.episode_returns.iter().flatten().sum::<f64>();
            losses = rep.losses.iter().map(|l| l.1).collect();
        }
        let dir = scratch(&format!("golden-{}", yaml.len()));
        a.save(&dir).unwrap();
        let fp = fingerprint(&dir);
        std::fs::remove_dir_all(&dir).ok();
        (fp, ret, losses)
    }

    /// SAC and TD3 on Pendulum (two env copies) and on the two-objective bandit (w = (0.3,
    /// 0.7)), fixed seeds, on the CPU backend: the numbers that show a refactoring changes no
    /// arithmetic. First printed by libtorch's update (commit 01c370e, before the learners shared
    /// one agent type); since issue 35 (one update per algorithm over the backends) by the CPU
    /// backend, whose every record that change left bit for bit (the same suite run by the
    /// binaries before and after it). They are exact on the CPU they were printed on; another
    /// CPU's kernels (outside the reproducible mode) round differently, by a few 1e-9 relative
    /// as measured for libtorch's. So each value is compared to 1e-7 relative plus 1e-9
    /// absolute.
    #[test]
    fn sac_and_td3_train_as_before_the_shared_agent() {
        let cases = [
            "kind: sac\nhidden: [16, 16]\nbatch_size: 32\nlearning_starts: 64\nsteps_per_iter: 150\nnum_envs: 2",
            "kind: td3\nhidden: [16, 16]\nbatch_size: 32\nlearning_starts: 64\nsteps_per_iter: 150\nnum_envs: 2",
            "kind: sac\nhidden: [8]\nbatch_size: 16\nlearning_starts: 20\nsteps_per_iter: 60",
            "kind: td3\nhidden: [8]\nbatch_size: 16\nlearning_starts: 20\nsteps_per_iter: 60",
        ];
        // (parameter fingerprint per saved file, sum of episode returns, last losses)
        let expected: [(Vec<f64>, f64, Vec<f64>); 4] = [
            (
                vec![
                    3.65441025135533,
                    25.78049312400617,
                    29.131954980955925,
                    196.01709525979823,
                    15.229226352181286,
                    98.53016755799763,
                    -0.07150565832853317,
                    -0.07150565832853317,
                ],
                0.0,
                vec![
                    30.202720739993346,
                    0.8203854033785561,
                    -0.08180518590717678,
                    0.9524032179514567,
                ],
            ),
            (
                vec![
                    5.062202587432694,
                    36.87251049792394,
                    4.333724025636911,
                    31.066283302614465,
                    27.413044235145207,
                    216.81646465917584,
                    11.263300854625413,
                    104.31698625991703,
                ],
                0.0,
                vec![41.906263994904776, 0.5575781397463289],
            ),
            (
                vec![
                    0.6988843586295843,
                    8.720789420418441,
                    0.13191950088366866,
                    -10.004337970167398,
                    0.6886606097687036,
                    -7.1986589001026005,
                    -0.030327647924423218,
                    -0.030327647924423218,
                ],
                -142.94217222392206,
                vec![
                    2.053774537010655,
                    -0.5059293580202696,
                    -0.03457301595346653,
                    0.9791200617949168,
                ],
            ),
            (
                vec![
                    0.7771095968782902,
                    5.469272080808878,
                    0.5989096597768366,
                    4.489370431401767,
                    0.882827646099031,
                    12.730288815684617,
                    1.5702517312020063,
                    16.51917956606485,
                ],
                -54.462671273988924,
                vec![0.4701703586576465, -0.014791687702139218],
            ),
        ];
        for (i, yaml) in cases.iter().enumerate() {
            let got = if i < 2 {
                run(yaml, &pendulum_ctx(4), pendulum_envs(2, 9))
            } else {
                run(yaml, &bandit_ctx([0.3, 0.7], 4), bandit_envs())
            };
            let (want, g) = (&expected[i], &got);
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-7 * a.abs().max(b.abs()) + 1e-9;
            let same = want.0.len() == g.0.len()
                && want.2.len() == g.2.len()
                && want.0.iter().zip(&g.0).all(|(a, b)| close(*a, *b))
                && close(want.1, g.1)
                && want.2.iter().zip(&g.2).all(|(a, b)| close(*a, *b));
            assert!(same, "case {i}: {yaml}\n got {g:?}\nwant {want:?}");
        }
    }
}
