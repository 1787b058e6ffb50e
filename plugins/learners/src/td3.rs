//! `td3`: multi-objective TD3 (Fujimoto, van Hoof, Meger 2018, "Addressing Function
//! Approximation Error in Actor-Critic Methods") with twin vector critics Q(s, a) in R^m:
//! target policy smoothing, clipped double-Q on the weighted value, delayed actor and target
//! updates; the actor maximises w . Q1.
//!
//! Where the paper's parts are (its Algorithm 1, lines counted from "Initialize critic
//! networks" = 1):
//! - exploration a = pi(s) + eps, eps ~ N(0, sigma) (line 5): [`OffPolicy::explore`] of
//!   [`Td3Agent`]; storing and sampling transitions (lines 6-7): the shared loop
//!   `offpolicy::train`;
//! - target policy smoothing a~ = pi'(s') + eps, eps ~ clip(N(0, sigma~), -c, c) (eq. 15,
//!   line 8): [`mecbench_backend::heads::smoothed_target_action`] in [`update`];
//! - clipped double Q y = r + gamma min_i Q'_i(s', a~) (eq. 10, line 9), the minimum taken on
//!   the weighted value w . Q' ([`crate::critic::twin_min`]); the critics' regression (line 10);
//! - delayed updates (section 5.2, lines 11-13): every `policy_delay` critic updates, the
//!   deterministic policy gradient on w . Q1 (line 12) and the soft target updates
//!   theta' <- tau theta + (1 - tau) theta' (line 13).

use crate::critic::TwinCritic;
use crate::fused_off::{self, OffParts, OffStores};
use crate::offpolicy::{Core, OffPolicy, OffPolicyAgent, Settings};
use crate::offpolicy_lockstep::{self as lockstep, Stack, TorchOff, TorchParts};
use crate::replay::RawBatch;
use crate::validate::hidden_layers;
use mecbench_backend::heads::{
    bellman_target, noisy_action, smoothed_target_action, tanh_backward, td3_actor_loss, twin_min,
    twin_regression,
};
use mecbench_backend::{Blocks, OffDims, OffPolicyNets};
use mecbench_kernels::off_policy::CpuOffPolicy;
use mecbench_nn::cpu::tanh;
use mecbench_nn::nn::{normal_tensor, normal_vec, seeded_init, Activation, Mlp};
use mecbench_nn::optim::{AdamConfig, FlatAdam, FlatStore};
use mecbench_sdk::{
    validate, Backend, BuildContext, Learner, LearnerInstance, LearnerWorkload, PluginError,
    TrainReport, VecEnv,
};
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::Tensor;

/// Multi-objective TD3. Defaults: docs/algorithms.md (replay 1e5, smoothing noise 0.2 clipped
/// at 0.5, actor delay 2, exploration noise 0.1) and the TD3 authors' / stable-baselines3's
/// (lr 3e-4, batch 256, gamma 0.99, tau 0.005, 256-256 ReLU), with 1,000 random warm-up steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Td3 {
    /// Adam step size of actor and critics.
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
    /// Critic updates per actor and target update.
    #[serde(deserialize_with = "validate::at_least_one")]
    pub policy_delay: usize,
    /// Std of the Gaussian noise on the target policy's action.
    #[serde(deserialize_with = "validate::non_negative")]
    pub target_policy_noise: f64,
    /// The target noise is clipped to +-this.
    #[serde(deserialize_with = "validate::non_negative")]
    pub target_noise_clip: f64,
    /// Std of the Gaussian exploration noise on the actor's action.
    #[serde(deserialize_with = "validate::non_negative")]
    pub exploration_noise: f64,
    /// A child task starts with a copy of its parent's replay buffer (the rewards are stored
    /// as vectors, so they hold under any weight); else with an empty one.
    pub inherit_replay: bool,
    /// Which arithmetic trains it: `auto` (the project's CPU kernels on the CPU, libtorch on
    /// CUDA), `cpu` or `torch` ([`mecbench_sdk::Backend`]). Written out only when not `auto`,
    /// so the cells without it keep their hashes.
    #[serde(skip_serializing_if = "Backend::is_auto")]
    pub backend: Backend,
}

impl Default for Td3 {
    fn default() -> Self {
        Td3 {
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
            policy_delay: 2,
            target_policy_noise: 0.2,
            target_noise_clip: 0.5,
            exploration_noise: 0.1,
            inherit_replay: true,
            backend: Backend::Auto,
        }
    }
}

impl Td3 {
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
    name: "td3",
    config: Td3,
    summary: "multi-objective TD3: twin vector critics, target smoothing, delayed actor updates",
    params: [
        "learning_rate" => "Adam step size (actor, critics)",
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
        "policy_delay" => "critic updates per actor and target update",
        "target_policy_noise" => "std of the target action noise (action units, range [-1, 1])",
        "target_noise_clip" => "clip of the target action noise",
        "exploration_noise" => "std of the Gaussian exploration noise (action units)",
        "inherit_replay" => "a child task copies its parent's replay buffer",
        "backend" => "auto, cpu (the project's kernels, CPU only) or torch (libtorch) (auto)",
    ],
}

#[typetag::serde(name = "td3")]
impl Learner for Td3 {
    fn build(&self, ctx: &BuildContext) -> Result<LearnerInstance, PluginError> {
        Ok(LearnerInstance::Agent(Box::new(Td3Agent::new(self, ctx)?)))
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

/// TD3's networks, optimisers and config: the algorithm of the agent [`Td3`] builds.
pub struct Td3Nets {
    cfg: Td3,
    pub(crate) actor_vs: nn::VarStore,
    actor: Mlp,
    pub(crate) actor_target_vs: nn::VarStore,
    pub(crate) critic_vs: nn::VarStore,
    critic: TwinCritic,
    pub(crate) target_vs: nn::VarStore,
    pub(crate) actor_opt: FlatAdam,
    pub(crate) critic_opt: FlatAdam,
    /// The target networks' parameters, each in one buffer (soft updates in one call).
    pub(crate) target_flat: FlatStore,
    pub(crate) actor_target_flat: FlatStore,
    /// Mean of the last actor loss (reported between delayed updates).
    pub(crate) last_actor_loss: f64,
}

/// The agent [`Td3`] builds.
pub type Td3Agent = OffPolicyAgent<Td3Nets>;

impl Td3Nets {
    /// The networks and optimisers for the agent of `core` (parameters not yet initialised).
    fn assemble(cfg: &Td3, core: &Core) -> Result<Td3Nets, PluginError> {
        let (od, ad, m) = (core.obs_dim, core.act_dim, core.m);
        let s = &core.s;
        let actor_vs = nn::VarStore::new(core.device);
        let actor = Mlp::new(&(actor_vs.root() / "pi"), od, &s.hidden, ad, s.activation);
        let actor_target_vs = nn::VarStore::new(core.device);
        Mlp::new(
            &(actor_target_vs.root() / "pi"),
            od,
            &s.hidden,
            ad,
            s.activation,
        );
        let critic_vs = nn::VarStore::new(core.device);
        let critic = TwinCritic::new(&critic_vs.root(), (od, ad, m), s);
        let target_vs = nn::VarStore::new(core.device);
        TwinCritic::new(&target_vs.root(), (od, ad, m), s);
        let opt = |vs: &nn::VarStore| {
            FlatAdam::new(vs, AdamConfig::new(s.learning_rate))
                .map_err(|e| PluginError::Training(format!("td3: optimiser: {e}")))
        };
        Ok(Td3Nets {
            actor_opt: opt(&actor_vs)?,
            critic_opt: opt(&critic_vs)?,
            target_flat: FlatStore::new(&target_vs),
            actor_target_flat: FlatStore::new(&actor_target_vs),
            cfg: cfg.clone(),
            actor_vs,
            actor,
            actor_target_vs,
            critic_vs,
            critic,
            target_vs,
            last_actor_loss: 0.0,
        })
    }

    fn policy(&self, obs: &Tensor) -> Tensor {
        self.actor.forward(obs).tanh()
    }
}

impl OffPolicyAgent<Td3Nets> {
    /// A fresh agent: parameters drawn from the agent's RNG (actor, then critics), targets
    /// copied.
    pub fn new(cfg: &Td3, ctx: &BuildContext) -> Result<Td3Agent, PluginError> {
        let mut core = Core::new("td3", ctx, cfg.settings())?;
        let a = Td3Nets::assemble(cfg, &core)?;
        seeded_init(&a.actor_vs, &mut core.rng, &[], 1.0);
        seeded_init(&a.critic_vs, &mut core.rng, &[], 1.0);
        let err = |e: tch::TchError| PluginError::Training(format!("td3: target copy: {e}"));
        let mut a = a;
        a.actor_target_vs.copy(&a.actor_vs).map_err(err)?;
        a.target_vs.copy(&a.critic_vs).map_err(err)?;
        Ok(OffPolicyAgent { algo: a, core })
    }
}

impl OffPolicy for Td3Nets {
    const NAME: &'static str = "td3";

    fn explore(&mut self, core: &mut Core, obs: &Tensor) -> Tensor {
        let n = obs.size()[0] as usize;
        let noise = normal_tensor(&mut core.rng, n, core.act_dim, core.device);
        (self.policy(obs) + noise * self.cfg.exploration_noise).clamp(-1.0, 1.0)
    }

    fn deterministic(&self, _core: &Core, obs: &Tensor) -> Tensor {
        self.policy(obs)
    }

    /// Copies of all parameters (actor, critics, targets), fresh Adam states.
    fn copy(&self, core: &Core) -> Result<Td3Nets, PluginError> {
        let mut a = Td3Nets::assemble(&self.cfg, core)?;
        let err = |e: tch::TchError| PluginError::Training(format!("td3: child copy: {e}"));
        a.actor_vs.copy(&self.actor_vs).map_err(err)?;
        a.actor_target_vs.copy(&self.actor_target_vs).map_err(err)?;
        a.critic_vs.copy(&self.critic_vs).map_err(err)?;
        a.target_vs.copy(&self.target_vs).map_err(err)?;
        a.last_actor_loss = self.last_actor_loss;
        Ok(a)
    }

    /// `actor.ot`, `actor_target.ot`, `critic.ot`, `critic_target.ot`.
    fn stores(&self) -> Vec<(&'static str, &nn::VarStore)> {
        vec![
            ("actor", &self.actor_vs),
            ("actor_target", &self.actor_target_vs),
            ("critic", &self.critic_vs),
            ("critic_target", &self.target_vs),
        ]
    }

    fn stores_mut(&mut self) -> Vec<(&'static str, &mut nn::VarStore)> {
        vec![
            ("actor", &mut self.actor_vs),
            ("actor_target", &mut self.actor_target_vs),
            ("critic", &mut self.critic_vs),
            ("critic_target", &mut self.target_vs),
        ]
    }

    fn relink(&mut self) {
        self.actor_opt.relink();
        self.critic_opt.relink();
        self.target_flat.relink();
        self.actor_target_flat.relink();
    }

    fn fuse(&self, core: &Core) -> Result<CpuOffPolicy, PluginError> {
        fused_off::take(
            OffStores {
                actor: (&self.actor_vs, &self.actor_opt),
                actor_target: Some(&self.actor_target_flat),
                critic: (&self.critic_vs, &self.critic_opt),
                target: &self.target_flat,
                alpha: None,
            },
            core,
            core.act_dim,
        )
    }

    fn unfuse(&mut self, nets: &CpuOffPolicy) -> Result<(), PluginError> {
        fused_off::put(
            nets,
            OffParts {
                actor: (&self.actor_vs, &mut self.actor_opt),
                actor_target: Some(&mut self.actor_target_flat),
                critic: (&self.critic_vs, &mut self.critic_opt),
                target: &mut self.target_flat,
                alpha: None,
            },
        )
    }

    type Pop = TorchOff;

    fn lockstep_with(&self, core: &Core, other: &Self, other_core: &Core) -> bool {
        self.cfg == other.cfg
            && lockstep::stackable(&self.critic)
            && lockstep::compatible(core, other_core)
            && self.actor_opt.steps() == other.actor_opt.steps()
            && self.critic_opt.steps() == other.critic_opt.steps()
    }

    fn gather(batch: &[&mut Td3Agent]) -> Result<TorchOff, PluginError> {
        let nets: Vec<&Td3Nets> = batch.iter().map(|a| &a.algo).collect();
        let vs =
            |f: &dyn Fn(&Td3Nets) -> &nn::VarStore| nets.iter().map(|n| f(n)).collect::<Vec<_>>();
        let opts =
            |f: &dyn Fn(&Td3Nets) -> &FlatAdam| nets.iter().map(|n| f(n)).collect::<Vec<_>>();
        let parts = TorchParts {
            actor: Stack::new(&vs(&|n| &n.actor_vs), Some(&opts(&|n| &n.actor_opt)))?,
            actor_target: Some(Stack::new(&vs(&|n| &n.actor_target_vs), None)?),
            critic: Stack::new(&vs(&|n| &n.critic_vs), Some(&opts(&|n| &n.critic_opt)))?,
            target: Stack::new(&vs(&|n| &n.target_vs), None)?,
            alpha: None,
        };
        let core = &batch[0].core;
        TorchOff::new(parts, core, core.act_dim)
    }

    fn scatter(pop: &TorchOff, batch: &mut [&mut Td3Agent]) {
        let p = &pop.parts;
        for (i, a) in batch.iter_mut().enumerate() {
            let n = &mut a.algo;
            p.actor.scatter(i, &n.actor_vs, Some(&mut n.actor_opt));
            p.critic.scatter(i, &n.critic_vs, Some(&mut n.critic_opt));
            if let Some(t) = &p.actor_target {
                t.scatter(i, &n.actor_target_vs, None);
            }
            p.target.scatter(i, &n.target_vs, None);
        }
    }

    fn explore_on<N: OffPolicyNets>(
        nets: &mut N,
        batch: &mut [&mut Td3Agent],
        obs: &[&[f32]],
        n: usize,
        out: &mut [&mut [f32]],
    ) {
        let ad = nets.dims().ad;
        let std = batch[0].algo.cfg.exploration_noise as f32;
        let noise: Vec<Vec<f32>> = batch
            .iter_mut()
            .map(|a| normal_vec(&mut a.core.rng, n * ad))
            .collect();
        let y = nets.actor_evaluate(obs, n, false);
        for (i, o) in out.iter_mut().enumerate() {
            noisy_action(&y[i], &noise[i], std, tanh, o);
        }
    }

    fn update_on<N: OffPolicyNets>(
        nets: &mut N,
        batch: &mut [&mut Td3Agent],
        b: &[&RawBatch],
    ) -> Vec<Vec<(&'static str, f64)>> {
        let cfg = batch[0].algo.cfg.clone();
        let mut cores: Vec<&mut Core> = batch.iter_mut().map(|a| &mut a.core).collect();
        let (c_loss, a_loss) = update(&cfg, nets, &mut cores, b);
        batch
            .iter_mut()
            .enumerate()
            .map(|(i, a)| {
                if let Some(l) = &a_loss {
                    a.algo.last_actor_loss = l[i];
                }
                vec![("critic", c_loss[i]), ("actor", a.algo.last_actor_loss)]
            })
            .collect()
    }

    fn train_lockstep(
        batch: &mut [&mut Td3Agent],
        envs: &mut [VecEnv],
        iterations: usize,
    ) -> Result<Vec<TrainReport>, PluginError> {
        lockstep::train(batch, envs, iterations)
    }
}

/// TD3's update, its one definition, on any backend ([`OffPolicyNets`]) and for a population
/// of `nets.agents()` agents (agent i: `cores[i]`, its minibatch `b[i]`; one agent is a
/// population of one), Algorithm 1's lines 8-13: each agent's target noise from its own RNG,
/// the smoothed target action (eq. 15), the clipped double-Q target (eq. 10) from the twin whose
/// w . Q' is smaller, the critics' regression; every `policy_delay` updates the deterministic
/// policy gradient on w . Q1 through the updated, frozen critics and the soft target updates.
/// Every loss head is [`mecbench_backend::heads`]'s. Each agent's critic loss, and its actor
/// loss where the actor stepped.
fn update<N: OffPolicyNets>(
    cfg: &Td3,
    nets: &mut N,
    cores: &mut [&mut Core],
    b: &[&RawBatch],
) -> (Vec<f64>, Option<Vec<f64>>) {
    let OffDims { ad, m, .. } = nets.dims();
    let (k, rows) = (b.len(), b[0].len);
    let noise: Vec<Vec<f32>> = cores
        .iter_mut()
        .map(|c| normal_vec(&mut c.rng, rows * ad))
        .collect();
    let w: Vec<Vec<f32>> = cores
        .iter()
        .map(|c| c.weight.iter().map(|&v| v as f32).collect())
        .collect();
    let rows_of = |f: fn(&RawBatch) -> &Vec<f32>| -> Vec<&[f32]> {
        b.iter().map(|b| f(b).as_slice()).collect()
    };
    let (obs, act, next_obs) = (
        rows_of(|b| &b.obs),
        rows_of(|b| &b.act),
        rows_of(|b| &b.next_obs),
    );

    // Lines 8-9: the smoothed target action and the clipped double-Q target, per objective.
    let (std, clip) = (cfg.target_policy_noise as f32, cfg.target_noise_clip as f32);
    let t = nets.actor_evaluate(&next_obs, rows, true);
    let a2: Blocks = (0..k)
        .map(|i| {
            let mut a = Vec::new();
            smoothed_target_action(&t[i], &noise[i], std, clip, tanh, &mut a);
            a
        })
        .collect();
    let a2r: Vec<&[f32]> = a2.iter().map(Vec::as_slice).collect();
    let tq = nets.target_critics(&next_obs, &a2r, rows);
    let gamma = cores[0].s.gamma as f32;

    // Line 10: both critics regress onto y.
    let q = nets.critic_forward(&obs, &act, rows);
    let mut dq: [Blocks; 2] = [vec![Vec::new(); k], vec![Vec::new(); k]];
    let mut d = [Vec::new(), Vec::new()];
    let mut target = Vec::new();
    let mut c_loss = vec![0f64; k];
    for i in 0..k {
        twin_min(&tq[0][i], &tq[1][i], &w[i], &mut target);
        bellman_target(&mut target, &b[i].rew, &b[i].done, None, gamma, m);
        c_loss[i] = twin_regression([&q[0][i], &q[1][i]], &target, rows, &mut d);
        let [d0, d1] = std::mem::take(&mut d);
        (dq[0][i], dq[1][i]) = (d0, d1);
    }
    nets.critic_step(rows, &dq);

    if cores[0].updates % cfg.policy_delay as u64 != 0 {
        return (c_loss, None);
    }
    // Lines 11-13, delayed: the deterministic policy gradient on w . Q1 (line 12; critics
    // frozen), then the soft target updates of critics and actor (line 13).
    let a: Blocks = nets
        .actor_forward(&obs, rows)
        .into_iter()
        .map(|y| y.into_iter().map(tanh).collect())
        .collect();
    let ar: Vec<&[f32]> = a.iter().map(Vec::as_slice).collect();
    let qf = nets.critic_frozen(&obs, &ar, rows, 1);
    let mut dq1: Blocks = vec![Vec::new(); k];
    let a_loss: Vec<f64> = (0..k)
        .map(|i| td3_actor_loss(&qf[0][i], &w[i], rows, &mut dq1[i]))
        .collect();
    let ga = nets.action_grad(rows, &[dq1]);
    let dy: Blocks = (0..k)
        .map(|i| {
            let mut dy = Vec::new();
            tanh_backward(&ga[i], &a[i], &mut dy);
            dy
        })
        .collect();
    nets.actor_step(&obs, rows, &dy);
    let tau = cores[0].s.tau;
    nets.soft_update_critics(tau);
    nets.soft_update_actor(tau);
    (c_loss, Some(a_loss))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::{bandit_envs, pendulum_envs, pendulum_validation};
    use crate::testutil::{pendulum_ctx, stores_equal};
    use mecbench_sdk::Agent;

    fn small() -> Td3 {
        Td3 {
            learning_starts: 64,
            steps_per_iter: 200,
            batch_size: 32,
            hidden: vec![32, 32],
            ..Td3::default()
        }
    }

    fn trained(seed: u64) -> Td3Agent {
        let mut a = Td3Agent::new(&small(), &pendulum_ctx(seed)).unwrap();
        let mut envs = pendulum_envs(1, 3);
        let rep = a.train(&mut envs, 1).unwrap();
        assert_eq!(rep.env_steps, 200);
        assert_eq!(a.core.updates, 200 - 64 + 1);
        a
    }

    /// A TD3 agent of `cfg` on the two-objective bandit under w = (0.5, 0.5), seed 1, with
    /// libtorch on one thread.
    fn balanced_bandit_agent(cfg: &Td3) -> Td3Agent {
        tch::set_num_threads(1);
        Td3Agent::new(cfg, &crate::testutil::bandit_ctx([0.5, 0.5], 1)).unwrap()
    }

    #[test]
    fn config_defaults_and_validation() {
        let l: Box<dyn Learner> = serde_yaml::from_str("kind: td3").unwrap();
        assert_eq!(l.label(), "td3");
        let t: Td3 = serde_yaml::from_str("policy_delay: 3").unwrap();
        assert_eq!(
            (t.policy_delay, t.target_policy_noise, t.target_noise_clip),
            (3, 0.2, 0.5)
        );
        assert_eq!(t.exploration_noise, 0.1);
        assert!(serde_yaml::from_str::<Td3>("policy_delay: 0").is_err());
        assert!(serde_yaml::from_str::<Td3>("exploration_noise: -0.1").is_err());
        assert!(serde_yaml::from_str::<Td3>("ent_coef_init: 1").is_err());
        assert!(matches!(
            Td3::default().build(&pendulum_ctx(1)),
            Ok(LearnerInstance::Agent(_))
        ));
    }

    #[test]
    fn target_smoothing_clips_noise_and_action() {
        // std 0.2, clip 0.5: noise 3 -> 0.6 -> 0.5, then 0.9 + 0.5 -> 1 (action clip);
        // -1 -> -0.2; -10 -> -2 -> -0.5, -0.2 - 0.5 = -0.7; 0.25 -> 0.05.
        // (The head squashes the target actor's outputs; the identity here.)
        let (a, noise) = ([0.9f32, 0.0, -0.2, 0.0], [3.0f32, -1.0, -10.0, 0.25]);
        let mut s = Vec::new();
        smoothed_target_action(&a, &noise, 0.2, 0.5, |x| x, &mut s);
        let expect = [1.0f32, -0.2, -0.7, 0.05];
        for (x, e) in s.iter().zip(expect) {
            assert!((x - e).abs() < 1e-6, "{s:?} vs {expect:?}");
        }
    }

    #[test]
    fn actor_updates_are_delayed() {
        let cfg = Td3 {
            policy_delay: 2,
            learning_starts: 8,
            batch_size: 8,
            steps_per_iter: 8,
            hidden: vec![8],
            ..Td3::default()
        };
        let mut a = balanced_bandit_agent(&cfg);
        // 8 warm-up steps, then one update (update 1, odd): the actor and targets stay.
        a.train(&mut bandit_envs(), 1).unwrap();
        assert_eq!(a.core.updates, 1);
        assert!(stores_equal(
            &[&a.algo.actor_vs],
            &[&a.algo.actor_target_vs]
        ));
        let before = a.algo.critic_vs.variables()["q.l0.weight"].copy();
        let target_before = a.algo.target_vs.variables()["q.l0.weight"].copy();
        assert!(!before.equal(&target_before));
        assert!(target_before.equal(&a.algo.target_vs.variables()["q.l0.weight"]));
        // The next update (2) moves the actor and both targets.
        let mut envs = bandit_envs();
        let cfg1 = a.core.s.steps_per_iter;
        a.core.s.steps_per_iter = 1;
        a.train(&mut envs, 1).unwrap();
        a.core.s.steps_per_iter = cfg1;
        assert_eq!(a.core.updates, 2);
        assert!(!stores_equal(
            &[&a.algo.actor_vs],
            &[&a.algo.actor_target_vs]
        ));
        assert!(!target_before.equal(&a.algo.target_vs.variables()["q.l0.weight"]));
    }

    #[test]
    fn training_is_deterministic() {
        let (a, b, c) = crate::testutil::trained_twice_and_once_more(trained, 5);
        assert!(stores_equal(&a.stores(), &b.stores()));
        assert!(!stores_equal(&a.stores(), &c.stores()));
        let h: Vec<_> = (0..2).map(|_| std::thread::spawn(|| trained(5))).collect();
        let r: Vec<Td3Agent> = h.into_iter().map(|h| h.join().unwrap()).collect();
        assert!(stores_equal(&a.stores(), &r[0].stores()));
        assert!(stores_equal(&a.stores(), &r[1].stores()));
    }

    #[test]
    fn learns_a_two_objective_bandit() {
        let cfg = Td3 {
            learning_starts: 64,
            batch_size: 64,
            hidden: vec![32, 32],
            learning_rate: 3e-3,
            steps_per_iter: 1500,
            ..Td3::default()
        };
        let mut a = balanced_bandit_agent(&cfg);
        let rep = a.train(&mut bandit_envs(), 1).unwrap();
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
        let mut a = trained(7);
        let dir = std::env::temp_dir().join(format!("mecbench-td3-{}", std::process::id()));
        a.save(&dir).unwrap();
        let mut b = Td3Agent::new(&small(), &pendulum_ctx(99)).unwrap();
        b.load(&dir).unwrap();
        assert!(stores_equal(&a.stores(), &b.stores()));
        for k in 0..5 {
            let obs = [(k as f32).cos(), (k as f32).sin(), k as f32 - 2.0];
            let (mut x, mut y) = ([0f32], [0f32]);
            a.act(&obs, true, &mut x);
            b.act(&obs, true, &mut y);
            assert_eq!(x, y);
        }
        // A SAC agent does not load a TD3 directory.
        let mut s = crate::sac::SacAgent::new(
            &crate::sac::Sac {
                hidden: vec![32, 32],
                ..Default::default()
            },
            &pendulum_ctx(1),
        )
        .unwrap();
        assert!(s.load(&dir).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn child_inherits_parameters_and_takes_the_new_weight() {
        tch::set_num_threads(1);
        let cfg = Td3 {
            hidden: vec![16],
            learning_starts: 10,
            batch_size: 8,
            steps_per_iter: 30,
            ..Td3::default()
        };
        let ctx = crate::testutil::bandit_ctx([1.0, 0.0], 3);
        let mut p = Td3Agent::new(&cfg, &ctx).unwrap();
        p.train(&mut bandit_envs(), 1).unwrap();
        let mut c = p.child_agent(&[0.3, 0.7], 11).unwrap();
        assert!(stores_equal(&p.stores(), &c.stores()));
        assert_eq!(c.weight(), &[0.3, 0.7]);
        assert_eq!(c.core.buffer.len(), p.core.buffer.len());
        let (mut x, mut y) = ([0f32], [0f32]);
        p.act(&[1.0], true, &mut x);
        c.act(&[1.0], true, &mut y);
        assert_eq!(x, y);
        let fresh = Td3 {
            inherit_replay: false,
            ..cfg
        };
        let mut q = Td3Agent::new(&fresh, &ctx).unwrap();
        q.train(&mut bandit_envs(), 1).unwrap();
        assert_eq!(q.child_agent(&[0.5, 0.5], 1).unwrap().core.buffer.len(), 0);
        c.train(&mut bandit_envs(), 1).unwrap();
        assert!(!stores_equal(&p.stores(), &c.stores()));
    }

    /// The real check: TD3 on Pendulum, 20,000 steps, deterministic return every 2,000.
    /// Run: `cargo test --release -p mecbench-learners td3_pendulum -- --ignored --nocapture`
    #[test]
    #[ignore]
    fn td3_pendulum_validation() {
        let mut a = Td3Agent::new(&Td3::default(), &pendulum_ctx(1)).unwrap();
        let last = pendulum_validation("td3", &mut a);
        assert!(last >= -300.0, "final deterministic return {last}");
    }
}
