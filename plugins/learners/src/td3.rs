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
//!   line 8): [`smoothed_target_action`];
//! - clipped double Q y = r + gamma min_i Q'_i(s', a~) (eq. 10, line 9), the minimum taken on
//!   the weighted value w . Q' ([`crate::critic::twin_min`]); the critics' regression (line 10);
//! - delayed updates (section 5.2, lines 11-13): every `policy_delay` critic updates, the
//!   deterministic policy gradient on w . Q1 (line 12) and the soft target updates
//!   theta' <- tau theta + (1 - tau) theta' (line 13).

use crate::critic::{bellman_target, critic_loss, twin_min, weighted, TwinCritic};
use crate::fused_off::{Td3Fused, Td3Noise, Td3Parts};
use crate::offpolicy::{Core, OffPolicy, OffPolicyAgent, Settings};
use crate::offpolicy_lockstep::{self as lockstep, Layers, Stack};
use crate::replay::Batch;
use crate::validate::hidden_layers;
use mecbench_nn::nn::{normal_tensor, seeded_init, Activation, Mlp};
use mecbench_nn::optim::{soft_update_flat, AdamConfig, FlatAdam, FlatStore};
use mecbench_sdk::{
    validate, BuildContext, Learner, LearnerInstance, LearnerWorkload, PluginError,
};
use serde::{Deserialize, Serialize};
use tch::nn::{self, Module};
use tch::{Kind, Tensor};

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

/// Target policy smoothing (eq. 15, Algorithm 1 line 8): clip(a' + clip(std * noise, -clip,
/// clip), -1, 1), with `noise` standard normal; the outer clip keeps a~ in the action range.
pub(crate) fn smoothed_target_action(a: &Tensor, noise: &Tensor, std: f64, clip: f64) -> Tensor {
    (a + (noise * std).clamp(-clip, clip)).clamp(-1.0, 1.0)
}

/// TD3's networks, optimisers and config: the algorithm of the agent [`Td3`] builds.
pub struct Td3Nets {
    cfg: Td3,
    pub(crate) actor_vs: nn::VarStore,
    actor: Mlp,
    pub(crate) actor_target_vs: nn::VarStore,
    actor_target: Mlp,
    pub(crate) critic_vs: nn::VarStore,
    critic: TwinCritic,
    pub(crate) target_vs: nn::VarStore,
    target: TwinCritic,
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
        let actor_target = Mlp::new(
            &(actor_target_vs.root() / "pi"),
            od,
            &s.hidden,
            ad,
            s.activation,
        );
        let critic_vs = nn::VarStore::new(core.device);
        let critic = TwinCritic::new(&critic_vs.root(), (od, ad, m), s);
        let target_vs = nn::VarStore::new(core.device);
        let target = TwinCritic::new(&target_vs.root(), (od, ad, m), s);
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
            actor_target,
            critic_vs,
            critic,
            target_vs,
            target,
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

    fn update(&mut self, core: &mut Core, b: &Batch) -> Vec<(&'static str, f64)> {
        let (ad, dev) = (core.act_dim, core.device);
        let noise = normal_tensor(&mut core.rng, b.len, ad, dev);
        // Lines 8-9: the smoothed target action (eq. 15) and the clipped double-Q target
        // (eq. 10), per objective, from the twin whose w . Q' is smaller.
        let y = tch::no_grad(|| {
            let a2 = self.actor_target.forward(&b.next_obs).tanh();
            let a2 = smoothed_target_action(
                &a2,
                &noise,
                self.cfg.target_policy_noise,
                self.cfg.target_noise_clip,
            );
            let (t1, t2) = self.target.forward(&b.next_obs, &a2);
            bellman_target(&b.rew, &b.done, &twin_min(&t1, &t2, &core.w), core.s.gamma)
        });
        // Line 10: both critics regress onto y.
        let (q1, q2) = self.critic.forward(&b.obs, &b.act);
        let c_loss = critic_loss(&q1, &q2, &y);
        self.critic_opt.zero_grad();
        c_loss.backward();
        self.critic_opt.step();

        if core.updates % self.cfg.policy_delay as u64 == 0 {
            // Lines 11-13, delayed: the deterministic policy gradient on w . Q1 (line 12;
            // critics frozen: no critic parameter gradients), then the soft target updates of
            // critics and actor (line 13).
            self.critic_vs.freeze();
            let q = self.critic.forward_q1(&b.obs, &self.policy(&b.obs));
            let a_loss = -weighted(&q, &core.w).mean(Kind::Float);
            self.actor_opt.zero_grad();
            a_loss.backward();
            self.actor_opt.step();
            self.critic_vs.unfreeze();
            self.last_actor_loss = a_loss.double_value(&[]);
            let tau = core.s.tau;
            soft_update_flat(self.target_flat.params(), self.critic_opt.params(), tau);
            soft_update_flat(
                self.actor_target_flat.params(),
                self.actor_opt.params(),
                tau,
            );
        }
        vec![
            ("critic", c_loss.double_value(&[])),
            ("actor", self.last_actor_loss),
        ]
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

    type Fused = Td3Fused;

    fn fuse(&self, core: &Core) -> Result<Td3Fused, PluginError> {
        Td3Fused::take(
            Td3Parts {
                actor: (&self.actor_vs, &self.actor_opt),
                actor_target: &self.actor_target_flat,
                critic: (&self.critic_vs, &self.critic_opt),
                target: &self.target_flat,
                noise: Td3Noise {
                    exploration: self.cfg.exploration_noise,
                    target: self.cfg.target_policy_noise,
                    clip: self.cfg.target_noise_clip,
                    policy_delay: self.cfg.policy_delay,
                },
                last_actor_loss: self.last_actor_loss,
            },
            core,
        )
    }

    fn unfuse(&mut self, f: &Td3Fused) -> Result<(), PluginError> {
        self.last_actor_loss = f.last_actor_loss;
        f.put(
            &mut self.actor_opt,
            &mut self.actor_target_flat,
            &mut self.critic_opt,
            &mut self.target_flat,
        )
    }

    type Pop = Td3Pop;

    fn lockstep_with(&self, core: &Core, other: &Self, other_core: &Core) -> bool {
        self.cfg == other.cfg
            && lockstep::stackable(&self.critic)
            && lockstep::compatible(core, other_core)
            && self.actor_opt.steps() == other.actor_opt.steps()
            && self.critic_opt.steps() == other.critic_opt.steps()
    }

    fn gather(batch: &[&mut Td3Agent]) -> Result<Td3Pop, PluginError> {
        let nets: Vec<&Td3Nets> = batch.iter().map(|a| &a.algo).collect();
        let vs =
            |f: &dyn Fn(&Td3Nets) -> &nn::VarStore| nets.iter().map(|n| f(n)).collect::<Vec<_>>();
        let opts =
            |f: &dyn Fn(&Td3Nets) -> &FlatAdam| nets.iter().map(|n| f(n)).collect::<Vec<_>>();
        let actor = Stack::new(&vs(&|n| &n.actor_vs), Some(&opts(&|n| &n.actor_opt)))?;
        let critic = Stack::new(&vs(&|n| &n.critic_vs), Some(&opts(&|n| &n.critic_opt)))?;
        let actor_target = Stack::new(&vs(&|n| &n.actor_target_vs), None)?;
        let target = Stack::new(&vs(&|n| &n.target_vs), None)?;
        let core = &batch[0].core;
        let depth = core.s.hidden.len() + 1;
        let critic_l = critic.twin_layers("q", depth)?;
        Ok(Td3Pop {
            actor_l: actor.linear_layers("pi", depth)?,
            actor_target_l: actor_target.linear_layers("pi", depth)?,
            critic_frozen: lockstep::detached(&critic_l),
            critic_l,
            target_l: target.twin_layers("q", depth)?,
            w: lockstep::weights(
                &batch.iter().map(|a| &a.core).collect::<Vec<_>>(),
                core.device,
            ),
            cfg: nets[0].cfg.clone(),
            act_dim: core.act_dim,
            actor,
            actor_target,
            critic,
            target,
        })
    }

    fn scatter(pop: &Td3Pop, batch: &mut [&mut Td3Agent]) {
        for (i, a) in batch.iter_mut().enumerate() {
            let n = &mut a.algo;
            pop.actor.scatter(i, &n.actor_vs, Some(&mut n.actor_opt));
            pop.critic.scatter(i, &n.critic_vs, Some(&mut n.critic_opt));
            pop.actor_target.scatter(i, &n.actor_target_vs, None);
            pop.target.scatter(i, &n.target_vs, None);
        }
    }

    fn explore_pop(pop: &Td3Pop, batch: &mut [&mut Td3Agent], obs: &Tensor) -> Tensor {
        let n = obs.size()[1] as usize;
        let noise = lockstep::normals(batch, n, pop.act_dim);
        (pop.policy(obs) + noise * pop.cfg.exploration_noise).clamp(-1.0, 1.0)
    }

    fn update_pop(
        pop: &mut Td3Pop,
        batch: &mut [&mut Td3Agent],
        b: &Batch,
    ) -> Vec<Vec<(&'static str, f64)>> {
        let (gamma, tau) = (batch[0].core.s.gamma, batch[0].core.s.tau);
        let act = pop.cfg.activation;
        let noise = lockstep::normals(batch, b.len, pop.act_dim);
        let y = tch::no_grad(|| {
            let a2 = lockstep::forward(&pop.actor_target_l, &b.next_obs, act).tanh();
            let a2 = smoothed_target_action(
                &a2,
                &noise,
                pop.cfg.target_policy_noise,
                pop.cfg.target_noise_clip,
            );
            let (t1, t2) = lockstep::twin_forward(&pop.target_l, &b.next_obs, &a2, act);
            bellman_target(
                &b.rew,
                &b.done,
                &lockstep::twin_min(&t1, &t2, &pop.w),
                gamma,
            )
        });
        let (q1, q2) = lockstep::twin_forward(&pop.critic_l, &b.obs, &b.act, act);
        let c_loss = lockstep::critic_losses(&q1, &q2, &y);
        step(&mut pop.critic, &c_loss);
        let k = batch.len();
        let c = if batch[0].core.updates % pop.cfg.policy_delay as u64 == 0 {
            let (q, _) =
                lockstep::twin_forward(&pop.critic_frozen, &b.obs, &pop.policy(&b.obs), act);
            let a_loss = -lockstep::weighted(&q, &pop.w).mean_dim(1, false, Kind::Float);
            step(&mut pop.actor, &a_loss);
            soft_update_flat(pop.target.params(), pop.critic.params(), tau);
            soft_update_flat(pop.actor_target.params(), pop.actor.params(), tau);
            let all = mecbench_nn::nn::to_vec(&Tensor::stack(&[c_loss, a_loss], 0));
            for (i, a) in batch.iter_mut().enumerate() {
                a.algo.last_actor_loss = f64::from(all[k + i]);
            }
            all[..k].to_vec()
        } else {
            mecbench_nn::nn::to_vec(&c_loss)
        };
        batch
            .iter()
            .zip(c)
            .map(|(a, c)| vec![("critic", f64::from(c)), ("actor", a.algo.last_actor_loss)])
            .collect()
    }
}

/// The networks of N TD3 agents trained in lockstep, stacked (see [`crate::offpolicy_lockstep`]).
pub(crate) struct Td3Pop {
    actor: Stack,
    actor_target: Stack,
    critic: Stack,
    target: Stack,
    /// `baddbmm` operands of the actors, their targets, the critics (with gradients, and
    /// frozen) and their targets.
    actor_l: Layers,
    actor_target_l: Layers,
    critic_l: Layers,
    critic_frozen: Layers,
    target_l: Layers,
    /// The agents' weights, `[N, m, 1]`.
    w: Tensor,
    cfg: Td3,
    act_dim: usize,
}

impl Td3Pop {
    fn policy(&self, obs: &Tensor) -> Tensor {
        lockstep::forward(&self.actor_l, obs, self.cfg.activation).tanh()
    }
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
        let a = Tensor::from_slice(&[0.9f32, 0.0, -0.2, 0.0]).view([4, 1]);
        let noise = Tensor::from_slice(&[3.0f32, -1.0, -10.0, 0.25]).view([4, 1]);
        let s = mecbench_nn::nn::to_vec(&smoothed_target_action(&a, &noise, 0.2, 0.5));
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
