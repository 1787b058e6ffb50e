//! The interface the mecbench learners' arithmetic is written over, and the loss heads.
//!
//! An on-policy algorithm (PPO, TDL, a plugin's REINFORCE) is one function generic over
//! [`ActorCritics`]: a population of agents, each an actor (the Gaussian policy's mean, and,
//! for PPO, a state-independent log-std) and a critic (one value per objective), with one Adam
//! state each. One agent is a population of one, so there is no separate lockstep copy of the
//! algorithm. The backend owns the networks: their forward pass on each agent's rows, their
//! backward pass from the gradient of each agent's loss with respect to the networks' outputs,
//! the gradient-norm clip and the Adam step. The algorithm owns everything between: which rows
//! (each agent's minibatch order from its own RNG), the targets, and the loss heads
//! ([`heads`]), each one function of a sample with its forward and its gradient, written here
//! once.
//!
//! The backends are leaves that import neither each other nor any algorithm:
//! - `mecbench_kernels::actor_critic::CpuActorCritic`, the project's own kernels in plain Rust
//!   (no libtorch), one agent at a time: a population runs its agents on the thread pool, each
//!   as its own computation, so each ends bit for bit as it would alone;
//! - the libtorch one in `mecbench-learners` (`lockstep::PopNet`), on the CPU or CUDA: the
//!   agents' networks stacked, each layer of all of them one batched product, and backward by
//!   libtorch's autograd from the heads' output gradients.
//!
//! The off-policy algorithms (SAC, TD3) are written the same way over [`OffPolicyNets`]: an
//! actor, twin critics and their target copies per agent, with the backward pass of the actor's
//! loss through the frozen critics split at the action (the backend gives d loss / d action,
//! the squashed Gaussian's or tanh's head takes it back to the actor's outputs). Their CPU
//! backend is `mecbench_kernels::off_policy::CpuOffPolicy`, their libtorch one
//! `offpolicy_lockstep::TorchOff` in `mecbench-learners`.
//!
//! Why the heads run on the host for both backends: a head maps a minibatch of `b` rows of
//! `ad + m` numbers (192 to 320 values for quick's shapes), microseconds of scalar work; the
//! networks' products are where the time goes and where a device helps. Written once as scalar
//! functions, they are the same code on every backend, and the CPU backend's arithmetic is the
//! fused update's, bit for bit (docs/design.md, "Backends").

#![warn(missing_docs)]

pub mod heads;
pub mod set;

/// The dimensions of an actor-critic.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AcDims {
    /// Observation length.
    pub od: usize,
    /// Action length (the actor's means).
    pub ad: usize,
    /// Objectives (the critic's values).
    pub m: usize,
}

/// What the networks gave for each agent's rows, agent by agent: `rows x ad` means and
/// `rows x m` values, row-major (empty where not asked for).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AcOutputs {
    /// Actor means, one `rows x ad` block per agent.
    pub means: Vec<Vec<f32>>,
    /// Critic values, one `rows x m` block per agent.
    pub values: Vec<Vec<f32>>,
}

/// The gradient of each agent's loss with respect to the outputs of the last
/// [`ActorCritics::forward`] (and to the log-std), agent by agent.
#[derive(Clone, Copy, Debug)]
pub struct AcGrads<'a> {
    /// d loss / d mean, `rows x ad` per agent.
    pub dmean: &'a [Vec<f32>],
    /// d loss / d value, `rows x m` per agent; `None`: the critic is not trained by this step.
    pub dvalue: Option<&'a [Vec<f32>]>,
    /// d loss / d log-std, `ad` per agent (PPO); `None` for agents without one.
    pub dlog_std: Option<&'a [Vec<f32>]>,
}

/// One optimiser step: each agent's step size, and the gradient-norm clip (each agent's own
/// gradient clipped to it), if any.
#[derive(Clone, Copy, Debug)]
pub struct AdamStep<'a> {
    /// Each agent's step size.
    pub lr: &'a [f64],
    /// Clip each agent's gradient to this global norm first.
    pub max_grad_norm: Option<f64>,
}

/// A population of actor-critics with their Adam states on one backend (see the [crate
/// documentation](crate)). Inputs are each agent's own rows (`x[i]`, `rows x od`, row-major):
/// every agent has the same number of rows.
pub trait ActorCritics {
    /// Agents.
    fn agents(&self) -> usize;
    /// The networks' dimensions (the same for every agent).
    fn dims(&self) -> AcDims;
    /// The actor's means (with `actor`) and the critic's values (with `critic`) of each
    /// agent's rows, for reading only (nothing is kept for a backward pass).
    fn evaluate(&mut self, x: &[&[f32]], rows: usize, actor: bool, critic: bool) -> AcOutputs;
    /// The actor's means and (with `critic`) the critic's values of each agent's rows, kept for
    /// the backward pass of the next [`ActorCritics::step`].
    fn forward(&mut self, x: &[&[f32]], rows: usize, critic: bool) -> AcOutputs;
    /// Each agent's log-std now (`ad` values), where the agents have one (PPO).
    fn log_std(&self) -> Option<Vec<Vec<f32>>>;
    /// One step of every agent: its gradient from `grads` back through the last
    /// [`ActorCritics::forward`] (on the same `x`), the clip, and Adam with its step size.
    fn step(&mut self, x: &[&[f32]], rows: usize, grads: &AcGrads<'_>, step: &AdamStep<'_>);
}

/// The dimensions of an off-policy learner's networks (SAC, TD3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OffDims {
    /// Observation length.
    pub od: usize,
    /// Action length (the critics' second input).
    pub ad: usize,
    /// Objectives (each critic's outputs).
    pub m: usize,
    /// The actor's outputs per row: SAC's `2 ad` (means, then raw log-stds), TD3's `ad`.
    pub actor_out: usize,
}

/// One block of `rows x width` values per agent, row-major.
pub type Blocks = Vec<Vec<f32>>;

/// A population of off-policy agents on one backend: each an actor, twin critics, the
/// critics' target copy, for TD3 the actor's target copy, for SAC a log-temperature, with one
/// Adam state per trained network. As [`ActorCritics`], one agent is a population of one, the
/// algorithm ([`heads`] and the order of the steps) is written once over this, and the backend
/// owns only the networks: forward passes on each agent's rows, backward passes from the
/// gradient of each agent's loss with respect to the networks' outputs (or, for the actor's
/// loss through the frozen critics, the gradient with respect to the critics' action input),
/// Adam and the soft target updates. Inputs are each agent's own rows (`obs[i]`, `rows x od`;
/// `act[i]`, `rows x ad`); a twin pair's outputs are indexed `[twin][agent]`, `rows x m` each.
pub trait OffPolicyNets {
    /// Agents.
    fn agents(&self) -> usize;
    /// The networks' dimensions (the same for every agent).
    fn dims(&self) -> OffDims;
    /// The actor's outputs on each agent's rows, kept for the next [`OffPolicyNets::actor_step`].
    fn actor_forward(&mut self, obs: &[&[f32]], rows: usize) -> Blocks;
    /// The actor's outputs (with `target`, its target copy's), for reading only.
    fn actor_evaluate(&mut self, obs: &[&[f32]], rows: usize, target: bool) -> Blocks;
    /// One Adam step of every agent's actor: the gradient `dy` (d loss / d outputs, `rows x
    /// actor_out`) back through the last [`OffPolicyNets::actor_forward`] (on the same `obs`).
    fn actor_step(&mut self, obs: &[&[f32]], rows: usize, dy: &[Vec<f32>]);
    /// The target critics' twin outputs on `(obs, act)`, for reading only.
    fn target_critics(&mut self, obs: &[&[f32]], act: &[&[f32]], rows: usize) -> [Blocks; 2];
    /// The critics' twin outputs on `(obs, act)`, kept for the next
    /// [`OffPolicyNets::critic_step`].
    fn critic_forward(&mut self, obs: &[&[f32]], act: &[&[f32]], rows: usize) -> [Blocks; 2];
    /// One Adam step of every agent's critics: `dq[k]` (d loss / d twin k's outputs) back
    /// through the last [`OffPolicyNets::critic_forward`] (on the same inputs).
    fn critic_step(&mut self, rows: usize, dq: &[Blocks; 2]);
    /// The critics, frozen (no parameter gradients), on `(obs, act)`: the first `twins` (1 or
    /// 2) of the pair, kept for the next [`OffPolicyNets::action_grad`].
    fn critic_frozen(
        &mut self,
        obs: &[&[f32]],
        act: &[&[f32]],
        rows: usize,
        twins: usize,
    ) -> Vec<Blocks>;
    /// The gradient with respect to the actions (`rows x ad` per agent) of sum_k <Q_k, `dq[k]`>
    /// at the last [`OffPolicyNets::critic_frozen`] (one `dq` block per twin it evaluated,
    /// their gradients summed in twin order); no parameter gradient.
    fn action_grad(&mut self, rows: usize, dq: &[Blocks]) -> Blocks;
    /// theta' <- theta' + tau (theta - theta') of the target critics.
    fn soft_update_critics(&mut self, tau: f64);
    /// The same of the target actor (agents that have one, TD3).
    fn soft_update_actor(&mut self, tau: f64);
    /// Each agent's log-temperature log alpha now (SAC; empty for agents without one).
    fn log_alpha(&self) -> Vec<f32>;
    /// One Adam step of every agent's log-temperature with the gradient `grad[i]`.
    fn alpha_step(&mut self, grad: &[f32]);
}
