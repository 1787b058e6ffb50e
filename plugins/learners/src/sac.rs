//! `sac`: multi-objective soft actor-critic (Haarnoja et al. 2018, "Soft Actor-Critic
//! Algorithms and Applications", with automatic entropy tuning) with twin vector critics
//! Q(s, a) in R^m; the actor maximises min(w . Q1, w . Q2) - alpha log pi.
//!
//! Where the paper's parts are (one gradient step of its Algorithm 1, in the order of
//! [`update`] here, the one definition every backend runs):
//! - the temperature loss J(alpha) = E[-alpha (log pi(a|s) + H_target)] (eq. 18), minimised
//!   over log alpha, with the log-density of the current policy's fresh sample;
//! - the soft Q loss J_Q(theta) = E[0.5 (Q(s, a) - (r + gamma V'(s')))^2] (eq. 5) with the
//!   soft value V'(s') = min_i Q'_i(s', a') - alpha log pi(a'|s') of a fresh a' ~ pi(.|s')
//!   (eq. 3) from the target critics, per objective, the minimum taken on w . Q';
//! - the policy loss J_pi(phi) = E[alpha log pi(f(eps; s)|s) - Q(s, f(eps; s))] (eq. 9), the
//!   reparameterised a = f(eps; s) = tanh(mu + sigma eps) (eq. 8; the log-density with the
//!   tanh correction of the appendix "Enforcing Action Bounds"), Q the smaller of w . Q1 and
//!   w . Q2;
//! - the soft target update theta' <- tau theta + (1 - tau) theta'.

use crate::critic::TwinCritic;
use crate::fused_off::{self, OffParts, OffStores};
use crate::offpolicy::{Core, OffPolicy, OffPolicyAgent, Settings};
use crate::offpolicy_lockstep::{self as lockstep, Stack, TorchOff, TorchParts};
use crate::replay::RawBatch;
use crate::validate::{finite_opt, hidden_layers};
use mecbench_backend::heads::{
    bellman_target, sac_actor_loss, temperature_loss, twin_min, twin_regression, Squashed,
};
use mecbench_backend::{Blocks, OffDims, OffPolicyNets};
use mecbench_kernels::off_policy::CpuOffPolicy;
use mecbench_nn::cpu::tanh;
use mecbench_nn::nn::{gaussian_log_prob, normal_tensor, normal_vec, seeded_init, Activation, Mlp};
use mecbench_nn::optim::{AdamConfig, FlatAdam, FlatStore};
use mecbench_sdk::{
    validate, Backend, BuildContext, Learner, LearnerInstance, LearnerWorkload, PluginError,
    TrainReport, VecEnv,
};
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

/// Multi-objective SAC. Defaults: docs/algorithms.md (replay 1e5) and stable-baselines3's SAC
/// (lr 3e-4, batch 256, gamma 0.99, tau 0.005, 256-256 ReLU, entropy coefficient "auto" from
/// 1.0 with target entropy -act_dim), with 1,000 random warm-up steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sac {
    /// Adam step size of actor, critics and entropy coefficient.
    #[serde(deserialize_with = "validate::positive")]
    pub learning_rate: f64,
    /// Replay buffer capacity (transitions).
    #[serde(deserialize_with = "validate::at_least_one")]
    pub buffer_size: usize,
    /// Environment steps of uniform random actions before the first update.
    pub learning_starts: usize,
    /// Transitions sampled from the replay buffer for each gradient update.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub batch_size: usize,
    /// Soft target update coefficient.
    #[serde(deserialize_with = "validate::unit_open")]
    pub tau: f64,
    /// Discount factor.
    #[serde(deserialize_with = "validate::probability")]
    pub gamma: f64,
    /// Hidden layer sizes of actor and critics.
    #[serde(deserialize_with = "hidden_layers")]
    pub hidden: Vec<usize>,
    /// Hidden activation.
    pub activation: Activation,
    /// Environment steps per iteration (one gradient update each after `learning_starts`).
    #[serde(deserialize_with = "validate::at_least_one")]
    pub steps_per_iter: usize,
    /// Environment copies stepped together.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub num_envs: usize,
    /// Training happens every `train_freq` vectorised environment steps (Stable-Baselines3's
    /// `train_freq`, in steps), once `learning_starts` steps were taken.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub train_freq: usize,
    /// Gradient updates per training (Stable-Baselines3's `gradient_steps`): -1 (the
    /// default) makes one per environment step collected since the last training, i.e.
    /// `train_freq x num_envs`; today's behaviour, one update per environment step.
    #[serde(deserialize_with = "crate::validate::gradient_steps")]
    pub gradient_steps: i64,
    /// Initial entropy coefficient alpha, tuned automatically from there (formerly
    /// `ent_coef_init`).
    #[serde(alias = "ent_coef_init", deserialize_with = "validate::positive")]
    pub init_ent_coef: f64,
    /// Target entropy of the automatic tuning; -act_dim when absent.
    #[serde(deserialize_with = "finite_opt")]
    pub target_entropy: Option<f64>,
    /// A child task starts with a copy of its parent's replay buffer (the rewards are stored
    /// as vectors, so they hold under any weight); else with an empty one.
    pub inherit_replay: bool,
    /// Which arithmetic trains it: `auto` (the project's CPU kernels on the CPU, libtorch on
    /// CUDA), `cpu` or `torch` ([`mecbench_sdk::Backend`]). Written out only when not `auto`,
    /// so the cells without it keep their hashes.
    #[serde(skip_serializing_if = "Backend::is_auto")]
    pub backend: Backend,
}

impl Default for Sac {
    fn default() -> Self {
        Sac {
            learning_rate: 3e-4,
            buffer_size: 100_000,
            learning_starts: 1000,
            batch_size: 256,
            tau: 0.005,
            gamma: 0.99,
            hidden: vec![256, 256],
            activation: Activation::Relu,
            steps_per_iter: 1000,
            num_envs: 1,
            train_freq: 1,
            gradient_steps: -1,
            init_ent_coef: 1.0,
            target_entropy: None,
            inherit_replay: true,
            backend: Backend::Auto,
        }
    }
}

impl Sac {
    fn settings(&self) -> Settings {
        Settings {
            buffer_size: self.buffer_size,
            learning_starts: self.learning_starts,
            batch_size: self.batch_size,
            gamma: self.gamma,
            tau: self.tau,
            learning_rate: self.learning_rate,
            hidden: self.hidden.clone(),
            activation: self.activation,
            steps_per_iter: self.steps_per_iter,
            num_envs: self.num_envs,
            train_freq: self.train_freq,
            gradient_steps: self.gradient_steps,
            inherit_replay: self.inherit_replay,
            backend: self.backend,
        }
    }
}

mecbench_sdk::register_plugin! {
    kind: Learner,
    name: "sac",
    config: Sac,
    summary: "multi-objective SAC: twin vector critics, squashed Gaussian actor, entropy tuning",
    params: [
        "learning_rate" => "Adam step size (actor, critics, entropy coefficient)",
        "buffer_size" => "replay buffer capacity (transitions)",
        "learning_starts" => "env steps of uniform random actions before the first update",
        "batch_size" => "transitions sampled per gradient update (SB3's batch_size; 256)",
        "tau" => "soft target update coefficient",
        "gamma" => "discount factor",
        "hidden" => "hidden layer sizes of actor and critics",
        "activation" => "hidden activation: relu or tanh",
        "steps_per_iter" => "env steps per iteration (one update each)",
        "num_envs" => "environment copies stepped together",
        "train_freq" => "train every train_freq vectorised env steps (SB3's train_freq; 1)",
        "gradient_steps" => "gradient updates per training; -1: one per env step collected (SB3's gradient_steps; -1)",
        "init_ent_coef" => "initial entropy coefficient alpha",
        "target_entropy" => "entropy target of the alpha tuning (-act_dim if absent)",
        "inherit_replay" => "a child task copies its parent's replay buffer",
        "backend" => "auto, cpu (the project's kernels, CPU only) or torch (libtorch) (auto)",
    ],
}

#[typetag::serde(name = "sac")]
impl Learner for Sac {
    fn build(&self, ctx: &BuildContext) -> Result<LearnerInstance, PluginError> {
        Ok(LearnerInstance::Agent(Box::new(SacAgent::new(self, ctx)?)))
    }

    fn workload(&self) -> LearnerWorkload {
        LearnerWorkload {
            num_envs: self.num_envs,
            hidden: self.hidden.clone(),
            replay: self.buffer_size,
            steps_per_iter: self.steps_per_iter,
            gradient_steps: self.gradient_steps,
            train_freq: self.train_freq,
        }
    }
}

/// Splits the actor's output `[B, 2 act_dim]` into the mean and the clamped log-std.
fn split(out: &Tensor, act_dim: usize) -> (Tensor, Tensor) {
    let ad = act_dim as i64;
    (
        out.narrow(-1, 0, ad),
        out.narrow(-1, ad, ad).clamp(-20.0, 2.0),
    )
}

/// Log-density of a = tanh(u) with u ~ N(mu, sigma): log N(u) - sum log(1 - tanh(u)^2), the
/// correction written stably as log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2 u)).
pub(crate) fn squashed_log_prob(u: &Tensor, mean: &Tensor, log_std: &Tensor) -> Tensor {
    let corr = (u.neg() - (u * -2.0).softplus() + std::f64::consts::LN_2) * 2.0;
    gaussian_log_prob(u, mean, log_std) - corr.sum_dim_intlist(-1, false, Kind::Float)
}

/// A reparameterised sample tanh(mu + sigma eps) and its log-density.
fn squashed_sample(mean: &Tensor, log_std: &Tensor, eps: &Tensor) -> (Tensor, Tensor) {
    let u = mean + log_std.exp() * eps;
    let logp = squashed_log_prob(&u, mean, log_std);
    (u.tanh(), logp)
}

/// SAC's networks, optimisers and config: the algorithm of the agent [`Sac`] builds.
pub struct SacNets {
    cfg: Sac,
    act_dim: usize,
    target_entropy: f64,
    pub(crate) actor_vs: nn::VarStore,
    actor: Mlp,
    pub(crate) critic_vs: nn::VarStore,
    critic: TwinCritic,
    pub(crate) target_vs: nn::VarStore,
    pub(crate) alpha_vs: nn::VarStore,
    pub(crate) actor_opt: FlatAdam,
    pub(crate) critic_opt: FlatAdam,
    pub(crate) alpha_opt: FlatAdam,
    /// The target critics' parameters in one buffer (soft updates in one call).
    pub(crate) target_flat: FlatStore,
}

/// The agent [`Sac`] builds.
pub type SacAgent = OffPolicyAgent<SacNets>;

impl SacNets {
    /// The networks and optimisers for the agent of `core` (parameters not yet initialised).
    fn assemble(cfg: &Sac, core: &Core) -> Result<SacNets, PluginError> {
        let (od, ad, m) = (core.obs_dim, core.act_dim, core.m);
        let s = &core.s;
        let actor_vs = nn::VarStore::new(core.device);
        let actor = Mlp::new(
            &(actor_vs.root() / "pi"),
            od,
            &s.hidden,
            2 * ad,
            s.activation,
        );
        let critic_vs = nn::VarStore::new(core.device);
        let critic = TwinCritic::new(&critic_vs.root(), (od, ad, m), s);
        let target_vs = nn::VarStore::new(core.device);
        TwinCritic::new(&target_vs.root(), (od, ad, m), s);
        let alpha_vs = nn::VarStore::new(core.device);
        // The store owns the variable; the backends read it from there.
        let _log_alpha =
            alpha_vs
                .root()
                .var("log_alpha", &[1], nn::Init::Const(cfg.init_ent_coef.ln()));
        let opt = |vs: &nn::VarStore| {
            FlatAdam::new(vs, AdamConfig::new(s.learning_rate))
                .map_err(|e| PluginError::Training(format!("sac: optimiser: {e}")))
        };
        Ok(SacNets {
            actor_opt: opt(&actor_vs)?,
            critic_opt: opt(&critic_vs)?,
            alpha_opt: opt(&alpha_vs)?,
            target_flat: FlatStore::new(&target_vs),
            target_entropy: cfg.target_entropy.unwrap_or(-(ad as f64)),
            cfg: cfg.clone(),
            act_dim: ad,
            actor_vs,
            actor,
            critic_vs,
            critic,
            target_vs,
            alpha_vs,
        })
    }

    fn dist(&self, obs: &Tensor) -> (Tensor, Tensor) {
        split(&self.actor.forward(obs), self.act_dim)
    }
}

impl OffPolicyAgent<SacNets> {
    /// A fresh agent: parameters drawn from the agent's RNG (actor, then critics), targets
    /// copied from the critics.
    pub fn new(cfg: &Sac, ctx: &BuildContext) -> Result<SacAgent, PluginError> {
        let mut core = Core::new("sac", ctx, cfg.settings())?;
        let mut a = SacNets::assemble(cfg, &core)?;
        seeded_init(&a.actor_vs, &mut core.rng, &[], 1.0);
        seeded_init(&a.critic_vs, &mut core.rng, &[], 1.0);
        a.target_vs
            .copy(&a.critic_vs)
            .map_err(|e| PluginError::Training(format!("sac: target copy: {e}")))?;
        Ok(OffPolicyAgent { algo: a, core })
    }
}

impl OffPolicy for SacNets {
    const NAME: &'static str = "sac";

    fn explore(&mut self, core: &mut Core, obs: &Tensor) -> Tensor {
        let n = obs.size()[0] as usize;
        let eps = normal_tensor(&mut core.rng, n, core.act_dim, core.device);
        let (mu, ls) = self.dist(obs);
        squashed_sample(&mu, &ls, &eps).0
    }

    fn deterministic(&self, _core: &Core, obs: &Tensor) -> Tensor {
        self.dist(obs).0.tanh()
    }

    /// Copies of all parameters (actor, critics, targets, alpha), fresh Adam states.
    fn copy(&self, core: &Core) -> Result<SacNets, PluginError> {
        let a = SacNets::assemble(&self.cfg, core)?;
        let err = |e: tch::TchError| PluginError::Training(format!("sac: child copy: {e}"));
        let mut a = a;
        a.actor_vs.copy(&self.actor_vs).map_err(err)?;
        a.critic_vs.copy(&self.critic_vs).map_err(err)?;
        a.target_vs.copy(&self.target_vs).map_err(err)?;
        a.alpha_vs.copy(&self.alpha_vs).map_err(err)?;
        a.target_entropy = self.target_entropy;
        Ok(a)
    }

    /// `actor.ot`, `critic.ot`, `critic_target.ot`, `log_alpha.ot`.
    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        vec![
            ("actor", &self.actor_vs),
            ("critic", &self.critic_vs),
            ("critic_target", &self.target_vs),
            ("log_alpha", &self.alpha_vs),
        ]
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![
            ("actor", &mut self.actor_vs),
            ("critic", &mut self.critic_vs),
            ("critic_target", &mut self.target_vs),
            ("log_alpha", &mut self.alpha_vs),
        ]
    }

    fn relink(&mut self) {
        self.actor_opt.relink();
        self.critic_opt.relink();
        self.alpha_opt.relink();
        self.target_flat.relink();
    }

    fn extra(&self) -> serde_json::Value {
        serde_json::json!({ "target_entropy": self.target_entropy })
    }

    fn restore(&mut self, extra: &serde_json::Value) {
        if let Some(te) = extra.get("target_entropy").and_then(|v| v.as_f64()) {
            self.target_entropy = te;
        }
    }

    fn fuse(&self, core: &Core) -> Result<CpuOffPolicy, PluginError> {
        fused_off::take(
            OffStores {
                actor: (&self.actor_vs, &self.actor_opt),
                actor_target: None,
                critic: (&self.critic_vs, &self.critic_opt),
                target: &self.target_flat,
                alpha: Some(&self.alpha_opt),
            },
            core,
            2 * self.act_dim,
        )
    }

    fn unfuse(&mut self, nets: &CpuOffPolicy) -> Result<(), PluginError> {
        fused_off::put(
            nets,
            OffParts {
                actor: (&self.actor_vs, &mut self.actor_opt),
                actor_target: None,
                critic: (&self.critic_vs, &mut self.critic_opt),
                target: &mut self.target_flat,
                alpha: Some(&mut self.alpha_opt),
            },
        )
    }

    type Pop = TorchOff;

    fn lockstep_with(&self, core: &Core, other: &Self, other_core: &Core) -> bool {
        self.cfg == other.cfg
            && self.target_entropy == other.target_entropy
            && lockstep::stackable(&self.critic)
            && lockstep::compatible(core, other_core)
            && self.actor_opt.steps() == other.actor_opt.steps()
            && self.critic_opt.steps() == other.critic_opt.steps()
            && self.alpha_opt.steps() == other.alpha_opt.steps()
    }

    fn gather(batch: &[&mut SacAgent]) -> Result<TorchOff, PluginError> {
        let nets: Vec<&SacNets> = batch.iter().map(|a| &a.algo).collect();
        let vs =
            |f: &dyn Fn(&SacNets) -> &nn::VarStore| nets.iter().map(|n| f(n)).collect::<Vec<_>>();
        let opts =
            |f: &dyn Fn(&SacNets) -> &FlatAdam| nets.iter().map(|n| f(n)).collect::<Vec<_>>();
        let parts = TorchParts {
            actor: Stack::new(&vs(&|n| &n.actor_vs), Some(&opts(&|n| &n.actor_opt)))?,
            actor_target: None,
            critic: Stack::new(&vs(&|n| &n.critic_vs), Some(&opts(&|n| &n.critic_opt)))?,
            target: Stack::new(&vs(&|n| &n.target_vs), None)?,
            alpha: Some(Stack::new(
                &vs(&|n| &n.alpha_vs),
                Some(&opts(&|n| &n.alpha_opt)),
            )?),
        };
        TorchOff::new(parts, &batch[0].core, 2 * nets[0].act_dim)
    }

    fn scatter(pop: &TorchOff, batch: &mut [&mut SacAgent]) {
        let p = &pop.parts;
        for (i, a) in batch.iter_mut().enumerate() {
            let n = &mut a.algo;
            p.actor.scatter(i, &n.actor_vs, Some(&mut n.actor_opt));
            p.critic.scatter(i, &n.critic_vs, Some(&mut n.critic_opt));
            p.target.scatter(i, &n.target_vs, None);
            if let Some(alpha) = &p.alpha {
                alpha.scatter(i, &n.alpha_vs, Some(&mut n.alpha_opt));
            }
        }
    }

    fn explore_on<N: OffPolicyNets>(
        nets: &mut N,
        batch: &mut [&mut SacAgent],
        obs: &[&[f32]],
        n: usize,
        out: &mut [&mut [f32]],
    ) {
        let mut cores: Vec<&mut Core> = batch.iter_mut().map(|a| &mut a.core).collect();
        explore(nets, &mut cores, obs, n, out);
    }

    fn update_on<N: OffPolicyNets>(
        nets: &mut N,
        batch: &mut [&mut SacAgent],
        b: &[&RawBatch],
    ) -> Vec<Vec<(&'static str, f64)>> {
        let target_entropy = batch[0].algo.target_entropy;
        let mut cores: Vec<&mut Core> = batch.iter_mut().map(|a| &mut a.core).collect();
        update(nets, &mut cores, b, target_entropy)
    }

    fn train_lockstep(
        batch: &mut [&mut SacAgent],
        envs: &mut [VecEnv],
        iterations: usize,
    ) -> Result<Vec<TrainReport>, PluginError> {
        lockstep::train(batch, envs, iterations)
    }
}

/// Each agent's weight as `f32`.
fn weights(cores: &[&mut Core]) -> Vec<Vec<f32>> {
    cores
        .iter()
        .map(|c| c.weight.iter().map(|&v| v as f32).collect())
        .collect()
}

/// Each agent's rows of one field of its minibatch.
fn field<'a>(b: &[&'a RawBatch], f: fn(&RawBatch) -> &Vec<f32>) -> Vec<&'a [f32]> {
    b.iter().map(|b| f(b).as_slice()).collect()
}

/// SAC's exploration, its one definition, on any backend: the squashed Gaussian's sample
/// ([`Squashed::sample`]) of each agent's actor on its observations `obs[i]` (`n` rows), the
/// noise drawn from the agent's RNG before the actor runs, into `out[i]`.
fn explore<N: OffPolicyNets>(
    nets: &mut N,
    cores: &mut [&mut Core],
    obs: &[&[f32]],
    n: usize,
    out: &mut [&mut [f32]],
) {
    let ad = nets.dims().ad;
    let eps: Vec<Vec<f32>> = cores
        .iter_mut()
        .map(|c| normal_vec(&mut c.rng, n * ad))
        .collect();
    let y = nets.actor_evaluate(obs, n, false);
    for (i, o) in out.iter_mut().enumerate() {
        o[..n * ad].copy_from_slice(&Squashed::sample(&y[i], &eps[i], ad, n, tanh).a);
    }
}

/// SAC's update, its one definition, on any backend ([`OffPolicyNets`]) and for a population
/// of `nets.agents()` agents (agent i: `cores[i]`, its minibatch `b[i]`; one agent is a
/// population of one), in the order of the module docs: each agent's two noise draws from its
/// own RNG, the temperature step, the critics' regression onto the soft Bellman target, the
/// actor's step through the updated, frozen critics, the soft target update. Every loss head is
/// [`mecbench_backend::heads`]'s. Each agent's losses.
fn update<N: OffPolicyNets>(
    nets: &mut N,
    cores: &mut [&mut Core],
    b: &[&RawBatch],
    target_entropy: f64,
) -> Vec<Vec<(&'static str, f64)>> {
    let OffDims { ad, m, .. } = nets.dims();
    let (k, rows) = (b.len(), b[0].len);
    let (eps, eps_next): (Vec<Vec<f32>>, Vec<Vec<f32>>) = cores
        .iter_mut()
        .map(|c| {
            let e = normal_vec(&mut c.rng, rows * ad);
            (e, normal_vec(&mut c.rng, rows * ad))
        })
        .unzip();
    let w = weights(cores);
    let (obs, act) = (field(b, |b| &b.obs), field(b, |b| &b.act));
    let next_obs = field(b, |b| &b.next_obs);

    // The current policy's actions on obs (kept for the actor loss).
    let y = nets.actor_forward(&obs, rows);
    let pi: Vec<Squashed> = (0..k)
        .map(|i| Squashed::sample(&y[i], &eps[i], ad, rows, tanh))
        .collect();

    // Temperature (eq. 18): alpha used below is the value before this step.
    let log_alpha = nets.log_alpha();
    let alpha: Vec<f32> = log_alpha.iter().map(|l| l.exp()).collect();
    let (alpha_loss, alpha_grad): (Vec<f64>, Vec<f32>) = (0..k)
        .map(|i| temperature_loss(log_alpha[i], &pi[i].logp, target_entropy))
        .unzip();
    nets.alpha_step(&alpha_grad);

    // Critics (eq. 5 with the soft value of eq. 3): the soft Bellman target with the weighted
    // twin minimum of the target critics at a fresh a' ~ pi(.|s').
    let yn = nets.actor_evaluate(&next_obs, rows, false);
    let next: Vec<Squashed> = (0..k)
        .map(|i| Squashed::sample(&yn[i], &eps_next[i], ad, rows, tanh))
        .collect();
    let next_a: Vec<&[f32]> = next.iter().map(|s| s.a.as_slice()).collect();
    let tq = nets.target_critics(&next_obs, &next_a, rows);
    let gamma = cores[0].s.gamma as f32;
    let mut dq: [Blocks; 2] = [vec![Vec::new(); k], vec![Vec::new(); k]];
    let mut d = [Vec::new(), Vec::new()];
    let mut c_loss = vec![0f64; k];
    let mut target = Vec::new();
    let q = nets.critic_forward(&obs, &act, rows);
    for i in 0..k {
        twin_min(&tq[0][i], &tq[1][i], &w[i], &mut target);
        let entropy = Some((alpha[i], next[i].logp.as_slice()));
        bellman_target(&mut target, &b[i].rew, &b[i].done, entropy, gamma, m);
        c_loss[i] = twin_regression([&q[0][i], &q[1][i]], &target, rows, &mut d);
        let [d0, d1] = std::mem::take(&mut d);
        (dq[0][i], dq[1][i]) = (d0, d1);
    }
    nets.critic_step(rows, &dq);

    // Actor (eq. 9): maximise min(w . Q1, w . Q2) - alpha log pi through the updated, frozen
    // critics.
    let pi_a: Vec<&[f32]> = pi.iter().map(|s| s.a.as_slice()).collect();
    let qf = nets.critic_frozen(&obs, &pi_a, rows, 2);
    let mut a_loss = vec![0f64; k];
    let mut dqa: Vec<Blocks> = vec![vec![Vec::new(); k], vec![Vec::new(); k]];
    for i in 0..k {
        a_loss[i] = sac_actor_loss([&qf[0][i], &qf[1][i]], &w[i], &pi[i].logp, alpha[i], &mut d);
        let [d0, d1] = std::mem::take(&mut d);
        (dqa[0][i], dqa[1][i]) = (d0, d1);
    }
    let ga = nets.action_grad(rows, &dqa);
    let scale = 1.0 / rows as f32;
    let dy: Blocks = (0..k)
        .map(|i| {
            let mut dy = Vec::new();
            pi[i].grad(&ga[i], alpha[i] * scale, &eps[i], ad, rows, &mut dy);
            dy
        })
        .collect();
    nets.actor_step(&obs, rows, &dy);

    // The target critics follow: theta' <- tau theta + (1 - tau) theta'.
    nets.soft_update_critics(cores[0].s.tau);
    (0..k)
        .map(|i| {
            vec![
                ("critic", c_loss[i]),
                ("actor", a_loss[i]),
                ("ent_coef_loss", alpha_loss[i]),
                ("ent_coef", f64::from(alpha[i])),
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{bandit_envs, pendulum_envs, pendulum_validation};
    use crate::testutil::{pendulum_ctx, stores_equal};
    use mecbench_sdk::{Agent, VecEnv};

    fn small() -> Sac {
        Sac {
            learning_starts: 64,
            steps_per_iter: 200,
            batch_size: 32,
            hidden: vec![32, 32],
            ..Sac::default()
        }
    }

    fn trained(seed: u64) -> SacAgent {
        let mut a = SacAgent::new(&small(), &pendulum_ctx(seed)).unwrap();
        let mut envs = pendulum_envs(1, 3);
        let rep = a.train(&mut envs, 1).unwrap();
        assert_eq!(rep.env_steps, 200);
        assert_eq!(a.core.updates, 200 - 64 + 1);
        a
    }

    #[test]
    fn time_limit_ends_keep_the_bootstrap_and_the_final_observation() {
        // A clock that shows t and ends after 3 steps, by truncation (not shown) or as a
        // terminal: the third transition stores next obs 3 (the final one, not the reset's 0),
        // done 0 when truncated and 1 when terminal.
        use crate::testutil::clock;
        for truncates in [true, false] {
            let cfg = Sac {
                learning_starts: 1000,
                steps_per_iter: 3,
                hidden: vec![8],
                ..Sac::default()
            };
            let ctx = crate::testutil::bandit_ctx([0.5, 0.5], 1);
            let mut a = SacAgent::new(&cfg, &ctx).unwrap();
            let mut envs = VecEnv::new(&clock(3, truncates), 1, 1);
            a.train(&mut envs, 1).unwrap();
            let mut b = RawBatch::default();
            a.core.buffer.gather_raw(&[0, 1, 2], &mut b);
            assert_eq!(b.obs, vec![0.0, 1.0, 2.0]);
            assert_eq!(b.next_obs, vec![1.0, 2.0, 3.0]);
            let done = if truncates { 0.0 } else { 1.0 };
            assert_eq!(b.done, vec![0.0, 0.0, done]);
            assert_eq!(envs.obs(), &[0.0]);
        }
    }

    /// Stable-Baselines3's update-to-data knobs, counted by hand on 200 steps with
    /// `learning_starts` 64 (ready from env step 64 on). Default (train_freq 1, gradient_steps
    /// -1): one update per step, 137. train_freq 4 trains at steps 4, 8, ..., 200, of which the
    /// 35 from 64 on are ready: 70 updates with gradient_steps 2, 140 with -1 (4 collected
    /// each). Two envs (100 vectorised steps of 2): ready at 64, 66, ..., 200, 69 trainings: 69
    /// updates with gradient_steps 1, 138 with -1.
    #[test]
    fn update_to_data_knobs_count_updates() {
        let count = |num_envs: usize, train_freq: usize, gradient_steps: i64| {
            let cfg = Sac {
                num_envs,
                train_freq,
                gradient_steps,
                hidden: vec![8],
                ..small()
            };
            let mut a = SacAgent::new(&cfg, &pendulum_ctx(1)).unwrap();
            let mut envs = pendulum_envs(num_envs, 3);
            assert_eq!(a.train(&mut envs, 1).unwrap().env_steps, 200);
            a.core.updates
        };
        assert_eq!(count(1, 1, -1), 137);
        assert_eq!(count(1, 1, 1), 137);
        assert_eq!(count(1, 4, 2), 70);
        assert_eq!(count(1, 4, -1), 140);
        assert_eq!(count(2, 1, 1), 69);
        assert_eq!(count(2, 1, -1), 138);
        let d = Sac::default();
        assert_eq!((d.train_freq, d.gradient_steps, d.batch_size), (1, -1, 256));
        assert!(serde_yaml::from_str::<Sac>("gradient_steps: 0").is_err());
        assert!(serde_yaml::from_str::<Sac>("train_freq: 0").is_err());
        assert!(serde_yaml::from_str::<crate::Td3>("gradient_steps: -2").is_err());
    }

    /// SB3's knobs trade update frequency for updates per training at the same update count:
    /// with `learning_starts` 65 on 200 steps, the default trains at steps 65..=200 (136
    /// updates) and `train_freq: 2, gradient_steps: 2` at the even steps 66..=200 (68
    /// trainings of 2 updates: 136), for SAC and TD3 alike. `gradient_steps: 0` and
    /// `batch_size: 0` are errors that say what is allowed.
    #[test]
    fn fewer_trainings_of_more_updates_keep_the_update_count() {
        tch::set_num_threads(1);
        let sac = |train_freq: usize, gradient_steps: i64| {
            let cfg = Sac {
                train_freq,
                gradient_steps,
                learning_starts: 65,
                hidden: vec![8],
                ..small()
            };
            let mut a = SacAgent::new(&cfg, &pendulum_ctx(1)).unwrap();
            a.train(&mut pendulum_envs(1, 3), 1).unwrap();
            a.core.updates
        };
        let td3 = |train_freq: usize, gradient_steps: i64| {
            let cfg = crate::Td3 {
                train_freq,
                gradient_steps,
                learning_starts: 65,
                batch_size: 32,
                steps_per_iter: 200,
                hidden: vec![8],
                ..crate::Td3::default()
            };
            let mut a = crate::td3::Td3Agent::new(&cfg, &pendulum_ctx(1)).unwrap();
            a.train(&mut pendulum_envs(1, 3), 1).unwrap();
            a.core.updates
        };
        assert_eq!(sac(1, -1), 136);
        assert_eq!(sac(2, 2), 136);
        assert_eq!(td3(1, -1), 136);
        assert_eq!(td3(2, 2), 136);
        // The message says what is allowed and what was given; the suite reader adds the
        // file, line and key (tests/bad_input.rs).
        for (yaml, allowed) in [
            (
                "kind: sac\ngradient_steps: 0",
                "must be -1 (one update per collected env step) or at least 1, got 0",
            ),
            (
                "kind: td3\ngradient_steps: 0",
                "must be -1 (one update per collected env step) or at least 1, got 0",
            ),
            ("kind: sac\nbatch_size: 0", "must be at least 1, got 0"),
            ("kind: td3\nbatch_size: 0", "must be at least 1, got 0"),
        ] {
            let e = serde_yaml::from_str::<Box<dyn Learner>>(yaml)
                .err()
                .unwrap_or_else(|| panic!("{yaml} was accepted"))
                .to_string();
            assert!(e.contains(allowed), "{yaml}: {e}");
        }
    }

    #[test]
    fn config_defaults_and_validation() {
        let l: Box<dyn Learner> = serde_yaml::from_str("kind: sac").unwrap();
        assert_eq!(l.label(), "sac");
        let s: Sac = serde_yaml::from_str("batch_size: 64\nhidden: [64, 64]").unwrap();
        assert_eq!((s.batch_size, s.buffer_size, s.gamma), (64, 100_000, 0.99));
        assert!(serde_yaml::from_str::<Sac>("tau: 0").is_err());
        assert!(serde_yaml::from_str::<Sac>("hidden: []").is_err());
        assert!(serde_yaml::from_str::<Sac>("lr: 0.1").is_err());
        // Today's name keeps working: `ent_coef_init` sets `init_ent_coef`.
        let old: Sac = serde_yaml::from_str("ent_coef_init: 0.2").unwrap();
        assert_eq!(old.init_ent_coef, 0.2);
        assert_eq!(
            old,
            serde_yaml::from_str::<Sac>("init_ent_coef: 0.2").unwrap()
        );
        assert!(serde_yaml::from_str::<Sac>("target_entropy: .nan").is_err());
        let bad = Sac {
            batch_size: 10,
            buffer_size: 5,
            ..Sac::default()
        };
        assert!(matches!(
            bad.build(&pendulum_ctx(1)),
            Err(PluginError::InvalidParam { .. })
        ));
        let mut ctx = pendulum_ctx(1);
        ctx.weight = vec![0.5, 0.5];
        assert!(Sac::default().build(&ctx).is_err());
        assert!(matches!(
            Sac::default().build(&pendulum_ctx(1)),
            Ok(LearnerInstance::Agent(_))
        ));
    }

    #[test]
    fn tanh_corrected_log_prob_by_hand() {
        // mu = 0, log sigma = 0, u = 0.5: log N = -0.125 - 0.5 ln(2 pi);
        // log(1 - tanh(0.5)^2) = -2 ln cosh(0.5).
        let u = Tensor::from_slice(&[0.5f32]).view([1, 1]);
        let zero = Tensor::zeros([1, 1], (Kind::Float, tch::Device::Cpu));
        let lp = squashed_log_prob(&u, &zero, &zero).double_value(&[0]);
        let expect = -0.125 - 0.5 * (2.0 * std::f64::consts::PI).ln() + 2.0 * 0.5f64.cosh().ln();
        assert!((lp - expect).abs() < 1e-5, "{lp} vs {expect}");
        // Two dimensions, mu = (0.1, -0.3), log sigma = (ln 2, ln 0.5), u = (1.5, -2):
        // sum of the per-dimension Gaussian terms minus sum of log(1 - tanh^2).
        let u = Tensor::from_slice(&[1.5f32, -2.0]).view([1, 2]);
        let mu = Tensor::from_slice(&[0.1f32, -0.3]).view([1, 2]);
        let ls = Tensor::from_slice(&[2f32.ln(), 0.5f32.ln()]).view([1, 2]);
        let lp = squashed_log_prob(&u, &mu, &ls).double_value(&[0]);
        let term = |u: f64, m: f64, s: f64| {
            -0.5 * ((u - m) / s).powi(2)
                - s.ln()
                - 0.5 * (2.0 * std::f64::consts::PI).ln()
                - (1.0 - u.tanh().powi(2)).ln()
        };
        let expect = term(1.5, 0.1, 2.0) + term(-2.0, -0.3, 0.5);
        assert!((lp - expect).abs() < 1e-4, "{lp} vs {expect}");
    }

    #[test]
    fn log_std_is_clamped() {
        let out = Tensor::from_slice(&[0.0f32, 50.0, 0.0, -50.0]).view([2, 2]);
        let (_, ls) = split(&out, 1);
        assert_eq!(mecbench_nn::nn::to_vec(&ls), vec![2.0, -20.0]);
    }

    #[test]
    fn training_is_deterministic() {
        let (a, b, c) = crate::testutil::trained_twice_and_once_more(trained, 5);
        assert!(stores_equal(&a.stores(), &b.stores()));
        assert!(!stores_equal(&a.stores(), &c.stores()));
        // The same on two threads at once.
        let h: Vec<_> = (0..2).map(|_| std::thread::spawn(|| trained(5))).collect();
        let r: Vec<SacAgent> = h.into_iter().map(|h| h.join().unwrap()).collect();
        assert!(stores_equal(&a.stores(), &r[0].stores()));
        assert!(stores_equal(&a.stores(), &r[1].stores()));
    }

    #[test]
    fn learns_a_two_objective_bandit() {
        tch::set_num_threads(1);
        let cfg = Sac {
            learning_starts: 64,
            batch_size: 64,
            hidden: vec![32, 32],
            learning_rate: 3e-3,
            steps_per_iter: 1500,
            ..Sac::default()
        };
        let ctx = crate::testutil::bandit_ctx([0.5, 0.5], 1);
        let mut a = SacAgent::new(&cfg, &ctx).unwrap();
        let rep = a.train(&mut bandit_envs(), 1).unwrap();
        assert_eq!(rep.episode_returns.len(), 1500);
        let mut act = [0f32];
        a.act(&[1.0], true, &mut act);
        assert!(
            (act[0] - 0.5).abs() < 0.1,
            "deterministic action {} (want 0.5), {rep:?}",
            act[0]
        );
    }

    #[test]
    fn save_load_round_trip() {
        tch::set_num_threads(1);
        let a = trained(7);
        let dir = std::env::temp_dir().join(format!("mecbench-sac-{}", std::process::id()));
        a.save(&dir).unwrap();
        let mut b = SacAgent::new(&small(), &pendulum_ctx(99)).unwrap();
        b.load(&dir).unwrap();
        assert!(stores_equal(&a.stores(), &b.stores()));
        let mut a = a;
        for k in 0..5 {
            let obs = [(k as f32).cos(), (k as f32).sin(), k as f32 - 2.0];
            let (mut x, mut y) = ([0f32], [0f32]);
            a.act(&obs, true, &mut x);
            b.act(&obs, true, &mut y);
            assert_eq!(x, y);
        }
        assert_eq!(b.core.steps, 200);
        std::fs::remove_dir_all(&dir).ok();
        // A directory without a saved agent is an error.
        let mut c = SacAgent::new(&small(), &pendulum_ctx(1)).unwrap();
        assert!(c
            .load(&std::env::temp_dir().join("mecbench-sac-missing"))
            .is_err());
    }

    #[test]
    fn child_inherits_parameters_and_takes_the_new_weight() {
        tch::set_num_threads(1);
        let cfg = Sac {
            hidden: vec![16],
            learning_starts: 10,
            batch_size: 8,
            steps_per_iter: 30,
            ..Sac::default()
        };
        let ctx = crate::testutil::bandit_ctx([1.0, 0.0], 3);
        let mut p = SacAgent::new(&cfg, &ctx).unwrap();
        p.train(&mut bandit_envs(), 1).unwrap();
        let mut c = p.child_agent(&[0.3, 0.7], 11).unwrap();
        assert!(stores_equal(&p.stores(), &c.stores()));
        assert_eq!(c.weight(), &[0.3, 0.7]);
        assert_eq!(mecbench_nn::nn::to_vec(&c.core.w), vec![0.3, 0.7]);
        assert_eq!(c.core.buffer.len(), p.core.buffer.len());
        let (mut x, mut y) = ([0f32], [0f32]);
        p.act(&[1.0], true, &mut x);
        c.act(&[1.0], true, &mut y);
        assert_eq!(x, y);
        assert!(p.child(&[0.5], 1).is_err());
        // Training the child leaves the parent alone.
        c.train(&mut bandit_envs(), 1).unwrap();
        assert!(!stores_equal(&p.stores(), &c.stores()));
    }

    /// The real check: SAC on Pendulum, 20,000 steps, deterministic return every 2,000.
    /// Run: `cargo test --release -p mecbench-learners sac_pendulum -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn sac_pendulum_validation() {
        let mut a = SacAgent::new(&Sac::default(), &pendulum_ctx(1)).unwrap();
        let last = pendulum_validation("sac", &mut a);
        assert!(last >= -300.0, "final deterministic return {last}");
    }
}
