//! The shared part of the on-policy learners (`ppo`, `tdl`): the [`OnPolicy`] trait an
//! algorithm implements (its config, exploration sigma and update), the one [`OnPolicyAgent`]
//! that runs any of them as an [`Agent`], and the [`Core`] state they share: the actor-critic
//! with a vector critic ([`crate::policy`]), normalisers ([`crate::normalise`]), the agent's
//! RNG and weight, building a fresh agent and a child, acting, and whether two agents can train
//! in lockstep ([`crate::lockstep`]). Rollouts are in [`crate::rollout`], advantages in
//! [`crate::advantage`], save/load in [`crate::checkpoint`].

use crate::normalise::{Normalisers, OBS_CLIP};
use crate::policy::{ActorCritic, CpuMlp, Dims};
use crate::validate::invalid;
use mecbench_backend::set::SetLayout;
use mecbench_nn::nn::{self as snn, Activation};
use mecbench_nn::optim::FlatAdam;
use mecbench_sdk::{Agent, Backend, BuildContext, PluginError, SimRng, TrainReport, VecEnv};
use std::any::Any;
use std::path::Path;
use tch::nn::VarStore;
use tch::{Device, Tensor};

/// What [`OnPolicyAgent`] needs from an on-policy algorithm. The implementor holds the
/// algorithm's config and whatever state it keeps outside the networks (TDL's sigma); a child
/// task gets a clone of it.
pub(crate) trait OnPolicy: Clone + Send + 'static {
    /// The learner's tag (in messages and saved files).
    const KIND: &'static str;
    /// Environment copies it trains on at once.
    fn num_envs(&self) -> usize;
    /// Checks the settings and builds the shared state for `ctx` (networks initialised).
    fn build_core(&self, ctx: &BuildContext) -> Result<Core, PluginError>;
    /// A fresh Adam over `core`'s parameters.
    fn optimiser(&self, core: &Core) -> Result<FlatAdam, PluginError>;
    /// The exploration standard deviation sigma per action dimension.
    fn sigma(&self, core: &Core) -> Vec<f32>;
    /// One iteration: a rollout on `envs` and the update; returns the losses by name.
    fn iterate(
        &mut self,
        core: &mut Core,
        opt: &mut FlatAdam,
        envs: &mut VecEnv,
    ) -> Result<Vec<(String, f64)>, PluginError>;
    /// Whether an agent of `self` and one of `other` can train in lockstep
    /// ([`OnPolicy::iterate_lockstep`]); false by default.
    fn lockstep_with(&self, _other: &Self) -> bool {
        false
    }
    /// One iteration of every agent of `batch` together, on `envs[k]` for `batch[k]` (agents
    /// that [`OnPolicy::lockstep_with`] accepted, with equal env copies); each agent's losses.
    fn iterate_lockstep(
        _batch: &mut [&mut OnPolicyAgent<Self>],
        _envs: &mut [VecEnv],
    ) -> Result<Vec<Vec<(String, f64)>>, PluginError> {
        Err(PluginError::Training(format!(
            "{}: no lockstep training",
            Self::KIND
        )))
    }
    /// The state saved beyond the shared one (`extra` of `agent.json`).
    fn extra(&self) -> Result<serde_json::Value, PluginError> {
        Ok(serde_json::Value::Null)
    }
    /// Takes back what [`OnPolicy::extra`] saved, read from `dir` into `core`.
    fn restore(
        &mut self,
        _extra: serde_json::Value,
        _core: &Core,
        _dir: &Path,
    ) -> Result<(), PluginError> {
        Ok(())
    }
}

/// The agent of every on-policy learner: the algorithm `A`, the shared [`Core`] and one Adam
/// over all of its parameters.
pub struct OnPolicyAgent<A> {
    pub(crate) algo: A,
    pub(crate) core: Core,
    pub(crate) opt: FlatAdam,
}

impl<A: OnPolicy> OnPolicyAgent<A> {
    /// A fresh agent of `algo` for `ctx`.
    pub(crate) fn new(algo: A, ctx: &BuildContext) -> Result<Self, PluginError> {
        let core = algo.build_core(ctx)?;
        let opt = algo.optimiser(&core)?;
        Ok(OnPolicyAgent { algo, core, opt })
    }
}

impl<A: OnPolicy> Agent for OnPolicyAgent<A> {
    fn train(&mut self, envs: &mut VecEnv, iterations: usize) -> Result<TrainReport, PluginError> {
        let start = envs.steps();
        let mut losses = Vec::new();
        for _ in 0..iterations {
            losses = self.algo.iterate(&mut self.core, &mut self.opt, envs)?;
        }
        Ok(TrainReport {
            env_steps: envs.steps() - start,
            episode_returns: envs.take_finished(),
            losses,
        })
    }

    fn act(&mut self, obs: &[f32], deterministic: bool, action: &mut [f32]) {
        // The mean alone needs no sigma.
        let sigma = if deterministic {
            Vec::new()
        } else {
            self.algo.sigma(&self.core)
        };
        self.core.act(obs, deterministic, &sigma, action);
    }

    fn child(&self, weight: &[f64], seed: u64) -> Result<Box<dyn Agent>, PluginError> {
        let core = self.core.child(A::KIND, weight, seed)?;
        let opt = self.algo.optimiser(&core)?;
        Ok(Box::new(OnPolicyAgent {
            algo: self.algo.clone(),
            core,
            opt,
        }))
    }

    fn weight(&self) -> &[f64] {
        &self.core.weight
    }

    fn num_envs(&self) -> usize {
        self.algo.num_envs()
    }

    fn save(&self, dir: &Path) -> Result<(), PluginError> {
        self.core.save(A::KIND, dir, self.algo.extra()?)
    }

    fn load(&mut self, dir: &Path) -> Result<(), PluginError> {
        let extra = self.core.load(A::KIND, dir)?;
        self.opt.relink();
        self.algo.restore(extra, &self.core, dir)
    }

    fn as_any_mut(&mut self) -> Option<&mut dyn Any> {
        Some(self)
    }

    /// Libtorch's lockstep path batches the agents; the fused path runs each agent's own
    /// computation (see `train_lockstep`).
    fn lockstep_batches(&self) -> bool {
        !self.core.fused
    }

    fn train_lockstep(
        &mut self,
        others: &mut [Box<dyn Agent>],
        envs: &mut [VecEnv],
        iterations: usize,
    ) -> Option<Result<Vec<TrainReport>, PluginError>> {
        if !self.algo.lockstep_with(&self.algo)
            || envs.len() != others.len() + 1
            || envs.iter().any(|e| e.len() != envs[0].len())
        {
            return None;
        }
        let mut rest: Vec<&mut Self> = Vec::with_capacity(others.len());
        for o in others.iter_mut() {
            let a = o.as_any_mut()?.downcast_mut::<Self>()?;
            let fits = self.algo.lockstep_with(&a.algo)
                && self.core.lockstep_compatible(&a.core)
                && self.opt.steps() == a.opt.steps();
            if !fits {
                return None;
            }
            rest.push(a);
        }
        let mut batch: Vec<&mut Self> = std::iter::once(self).chain(rest).collect();
        let starts: Vec<u64> = envs.iter().map(|e| e.steps()).collect();
        let mut losses = vec![Vec::new(); batch.len()];
        for _ in 0..iterations {
            match A::iterate_lockstep(&mut batch, envs) {
                Ok(l) => losses = l,
                Err(e) => return Some(Err(e)),
            }
        }
        Some(Ok(envs
            .iter_mut()
            .zip(starts)
            .zip(losses)
            .map(|((e, start), losses)| TrainReport {
                env_steps: e.steps() - start,
                episode_returns: e.take_finished(),
                losses,
            })
            .collect()))
    }
}

/// The set policy's features per GD row (`observation.gd_set`: relative x, relative y, head
/// task age, buffered bits, inside the coverage disc, the current target).
pub(crate) const SET_ROW: usize = mecbench_sdk::env::GD_SET_ROW;
/// The set policy's global features: the observation's first 5 values (x, y, t, queue, CPU).
pub(crate) const SET_HEAD: usize = 5;
/// The set policy's actions after the scores: the speed and the upload share.
pub(crate) const SET_EXTRA: usize = 2;

/// Ties the observation statistics of the set policy's GD rows: each feature's mean and
/// variance become those of the rows pooled over the GDs (every GD's row has seen as many
/// samples, so the pool's mean is the mean of the means and its variance the mean of
/// var_i + mean_i^2 less the pooled mean squared). Every GD is then normalised alike, so a
/// renaming of the GDs renames the normalised rows and the set policy stays equivariant.
pub(crate) fn tie_rows(rms: &mut mecbench_nn::nn::RunningMeanStd, l: &SetLayout) {
    let start = l.od - l.gds * l.row;
    let n = l.gds as f64;
    for k in 0..l.row {
        let at = |i: usize| start + i * l.row + k;
        let mean = (0..l.gds).map(|i| rms.mean[at(i)]).sum::<f64>() / n;
        let sq = (0..l.gds)
            .map(|i| rms.var[at(i)] + rms.mean[at(i)] * rms.mean[at(i)])
            .sum::<f64>()
            / n;
        let var = (sq - mean * mean).max(0.0);
        for i in 0..l.gds {
            rms.mean[at(i)] = mean;
            rms.var[at(i)] = var;
        }
    }
}

/// The state both on-policy agents share: the actor (mean) and vector critic ([`ActorCritic`]),
/// normalisers, the agent's RNG and weight.
pub(crate) struct Core {
    pub device: Device,
    /// Whether it trains by the project's CPU kernels (the fused update, `backend: cpu`) or by
    /// libtorch (`backend: torch`): the learner's `backend` resolved for the device.
    pub fused: bool,
    pub vs: VarStore,
    pub ac: ActorCritic,
    /// PPO's state-independent log-std (a trainable variable); TDL keeps its sigma outside.
    pub log_std: Option<Tensor>,
    pub cpu_actor: CpuMlp,
    pub norm: Normalisers,
    /// Discounted return per env copy and objective, for the return normaliser.
    pub ret_acc: Vec<f64>,
    pub rng: SimRng,
    pub weight: Vec<f64>,
    /// The problem's dimensions (observations, actions, objectives).
    pub dims: Dims,
    /// The networks' dimensions: `dims`, or under the set policy the rows of
    /// [`SetLayout::inner_dims`].
    pub net: Dims,
    /// The set policy's layout (`policy: set`), if it is one.
    pub set: Option<SetLayout>,
    pub hidden: Vec<usize>,
    pub activation: Activation,
    /// Policy updates done so far (a child continues its parent's count).
    pub iteration: u64,
}

impl Core {
    /// Builds the networks for `ctx`, initialised from the agent's RNG
    /// (`stream_rng(ctx.seed, "agent", 0)`); `log_std_init` adds PPO's log-std variable;
    /// `set`: the set policy over the GDs ([`mecbench_backend::set`]) instead of one flat
    /// network.
    pub(crate) fn new(
        kind: &str,
        ctx: &BuildContext,
        hidden: &[usize],
        activation: Activation,
        log_std_init: Option<f64>,
        backend: Backend,
        set: bool,
    ) -> Result<Self, PluginError> {
        if ctx.weight.len() != ctx.num_objectives {
            return Err(invalid(
                kind,
                "weight",
                format!(
                    "has {} entries for {} objectives",
                    ctx.weight.len(),
                    ctx.num_objectives
                ),
            ));
        }
        if ctx.obs_dim == 0 || ctx.act_dim == 0 || ctx.num_objectives == 0 {
            return Err(invalid(
                kind,
                "env",
                "needs observations, actions and objectives",
            ));
        }
        let fused = backend
            .resolve(ctx.cuda)
            .map_err(|e| invalid(kind, "backend", e))?
            == Backend::Cpu;
        let device = snn::device(ctx.cuda).map_err(|e| invalid(kind, "device", e.to_string()))?;
        let dims = Dims {
            od: ctx.obs_dim,
            ad: ctx.act_dim,
            m: ctx.num_objectives,
        };
        let set = if set {
            let l = SetLayout::new(dims.od, dims.ad, SET_ROW, SET_HEAD, SET_EXTRA)
                .map_err(|e| invalid(kind, "policy", format!("set: {e}")))?;
            Some(l)
        } else {
            None
        };
        let rng = mecbench_sdk::rng::stream_rng(ctx.seed, "agent", 0);
        let mut core = Self::empty(
            device,
            fused,
            (dims, set),
            hidden,
            activation,
            log_std_init,
            rng,
            ctx.weight.clone(),
        )?;
        let depth = hidden.len() + 1;
        snn::seeded_init(&core.vs, &mut core.rng, &[], 1.0);
        // The actor's last layer starts 100 times smaller (a near-zero initial mean action).
        let last = format!("{}.weight", snn::last_layer(ActorCritic::PREFIX, depth));
        if let Some(w) = core.vs.variables().get(&last) {
            tch::no_grad(|| {
                let _ = w.select(0, 0).g_mul_scalar_(0.01);
            });
        }
        core.refresh_cpu()?;
        Ok(core)
    }

    /// The networks with PyTorch's creation values (overwritten by the caller).
    #[allow(clippy::too_many_arguments)]
    fn empty(
        device: Device,
        fused: bool,
        (dims, set): (Dims, Option<SetLayout>),
        hidden: &[usize],
        activation: Activation,
        log_std_init: Option<f64>,
        rng: SimRng,
        weight: Vec<f64>,
    ) -> Result<Self, PluginError> {
        let net = set.map_or(dims, |l| {
            let d = l.inner_dims(dims.m);
            Dims {
                od: d.od,
                ad: d.ad,
                m: d.m,
            }
        });
        let vs = VarStore::new(device);
        let root = vs.root();
        let ac = ActorCritic::new(&vs, net, hidden, activation);
        let log_std = log_std_init
            .map(|v| root.var_copy("log_std", &Tensor::from_slice(&vec![v as f32; net.ad])));
        let cpu_actor = Self::cpu_copy(&vs, net, hidden, activation, fused)?;
        Ok(Core {
            device,
            fused,
            vs,
            ac,
            log_std,
            cpu_actor,
            norm: Normalisers::new(dims),
            ret_acc: Vec::new(),
            rng,
            weight,
            dims,
            net,
            set,
            hidden: hidden.to_vec(),
            activation,
            iteration: 0,
        })
    }

    /// Re-reads the CPU copy of the actor after its parameters changed.
    pub(crate) fn refresh_cpu(&mut self) -> Result<(), PluginError> {
        self.cpu_actor = Self::cpu_copy(
            &self.vs,
            self.net,
            &self.hidden,
            self.activation,
            self.fused,
        )?;
        Ok(())
    }

    /// The actor member of the stacked network as a [`CpuMlp`].
    fn cpu_copy(
        vs: &VarStore,
        dims: Dims,
        hidden: &[usize],
        activation: Activation,
        fused: bool,
    ) -> Result<CpuMlp, PluginError> {
        CpuMlp::from_stacked(
            vs,
            ActorCritic::PREFIX,
            0,
            hidden.len() + 1,
            dims.ad,
            activation,
            fused,
        )
    }

    /// A copy for a child task: the same parameters (`VarStore::copy`), normalisers and
    /// iteration count, a new weight, an RNG from `seed`.
    pub(crate) fn child(&self, kind: &str, weight: &[f64], seed: u64) -> Result<Self, PluginError> {
        if weight.len() != self.dims.m {
            return Err(invalid(
                kind,
                "weight",
                format!(
                    "has {} entries for {} objectives",
                    weight.len(),
                    self.dims.m
                ),
            ));
        }
        let rng = mecbench_sdk::rng::stream_rng(seed, "agent", 0);
        let init = self.log_std.as_ref().map(|_| 0.0);
        let mut c = Self::empty(
            self.device,
            self.fused,
            (self.dims, self.set),
            &self.hidden,
            self.activation,
            init,
            rng,
            weight.to_vec(),
        )?;
        c.vs.copy(&self.vs)
            .map_err(|e| PluginError::Training(format!("copying parameters: {e}")))?;
        c.norm = self.norm.clone();
        c.iteration = self.iteration;
        c.refresh_cpu()?;
        Ok(c)
    }

    /// The action for one observation: mean (deterministic) or mean + sigma y, clipped to
    /// [-1, 1]; the observation is normalised with the current statistics (not updated).
    pub(crate) fn act(
        &mut self,
        obs: &[f32],
        deterministic: bool,
        sigma: &[f32],
        action: &mut [f32],
    ) {
        let mut x = obs.to_vec();
        self.norm.obs.normalise(&mut x, OBS_CLIP);
        let mut mean = Vec::new();
        self.actor_means(&x, 1, &mut mean);
        for (j, a) in action.iter_mut().enumerate().take(self.dims.ad) {
            let mut v = mean[j];
            if !deterministic {
                v += sigma[j] * snn::normal(&mut self.rng) as f32;
            }
            *a = v.clamp(-1.0, 1.0);
        }
    }

    /// The actor's means (`rows x ad`) of `rows` normalised observations `x`: the flat
    /// network's, or the set policy's readout of its network rows.
    pub(crate) fn actor_means(&self, x: &[f32], rows: usize, out: &mut Vec<f32>) {
        match &self.set {
            None => self.cpu_actor.forward(x, rows, out),
            Some(l) => {
                let mut ex = Vec::new();
                l.expand(x, rows, &mut ex);
                let mut inner = Vec::new();
                self.cpu_actor.forward(&ex, rows * l.gds, &mut inner);
                *out = l.means(&inner, rows);
            }
        }
    }

    /// The exploration sigma of every action dimension from the network's log-std (`net.ad`
    /// values): the set policy's score sigma repeated for every GD.
    pub(crate) fn expand_sigma(&self, inner: Vec<f32>) -> Vec<f32> {
        match &self.set {
            None => inner,
            Some(l) => l.log_std(&inner),
        }
    }

    /// Whether this core and `other` can train in lockstep ([`crate::lockstep`]): the same
    /// dimensions, networks and device.
    pub(crate) fn lockstep_compatible(&self, other: &Core) -> bool {
        self.dims == other.dims
            && self.set == other.set
            && self.hidden == other.hidden
            && self.activation == other.activation
            && self.device == other.device
            && self.log_std.is_some() == other.log_std.is_some()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil;

    /// Only the actor's last layer starts small: its weights are 0.01 times a draw of the
    /// critic's range, the critic's are not scaled.
    #[test]
    fn actor_last_layer_starts_small() {
        let env = testutil::clock(3, false)();
        let ctx = BuildContext {
            obs_dim: env.obs_dim(),
            act_dim: env.act_dim(),
            num_objectives: env.num_objectives(),
            weight: vec![1.0; env.num_objectives()],
            seed: 4,
            cuda: false,
        };
        let core = Core::new(
            "ppo",
            &ctx,
            &[8, 8],
            Activation::Tanh,
            Some(0.0),
            Backend::Auto,
            false,
        )
        .unwrap();
        let w = &core.vs.variables()["ac.l2.weight"];
        let max = |k: i64| w.select(0, k).abs().max().double_value(&[]);
        // Uniform in +-sqrt(1/8) = +-0.354 (critic), +-0.00354 (actor).
        assert!(max(0) <= 0.01 * (1.0f64 / 8.0).sqrt() + 1e-7, "{}", max(0));
        assert!(max(1) > 0.1, "{}", max(1));
    }
}
