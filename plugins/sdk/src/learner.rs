//! The learner plugin kind: builds the policy that flies the UAV and picks the GDs it serves.
//!
//! A learner either builds a heuristic policy, which gives the simulator's direct control
//! (env-model.md, step 3: heading, distance, the GDs to serve), or a trainable agent.
//!
//! # The contract
//!
//! - **When it is called.** [`Learner::build`] once per cell (a method x seed), and once more
//!   per task of the evolutionary framework (one per weight of its warm-up), each time with its
//!   own [`BuildContext`]; and once per method while the suite is read, to check it. A
//!   [`HeuristicPolicy`] is built once per cell and then flies its evaluation episodes:
//!   [`HeuristicPolicy::begin_episode`] once at the start of each (after
//!   [`UavMecEnv::reset`]), [`HeuristicPolicy::control`] once per slot until
//!   [`UavMecEnv::is_done`]. An [`Agent`] is trained with [`Agent::train`] on a [`VecEnv`] and
//!   evaluated with [`Agent::act`] (`deterministic: true`) once per step; the framework makes
//!   its later tasks with [`Agent::child`] and archives [`Agent::snapshot`]s.
//! - **What it may assume.** A heuristic policy sees the whole simulator state through
//!   [`UavMecEnv`] (SI units: m, s, J, bits); the slot it controls is [`UavMecEnv::slot`], with
//!   the UAV at [`UavMecEnv::uav_position`] and that slot's arrivals already in the GD buffers.
//!   Every method of a seed flies the same GD map and the same episodes (start position,
//!   arrivals). An agent sees only observations (env-model.md, "Observation") and rewards.
//! - **What it must return.** A [`DirectControl`] per slot: the simulator clips the distance to
//!   `[0, v_max tau]`, flies a non-finite distance or heading as 0, and lets `serve` upload
//!   alone only when it is eligible (a task waiting, inside the coverage disc), else nobody
//!   uploads; a move that leaves the area is not flown and is penalised (see
//!   [`crate::trajectory`]). An agent's actions lie in `[-1, 1]` (the simulator clips them and
//!   reads NaN as 0).
//! - **Rejecting a parameter.** Shape and range by serde while the suite is read (the error
//!   names the file, line and key); what needs the environment (the observation size, the
//!   number of objectives, the map) as [`PluginError::InvalidParam`] from `build` or
//!   `begin_episode`. The harness calls both on a sample episode while it reads the suite, so
//!   the user gets that error as bad input (exit 2), with the file, line and
//!   `methods[i].learner`, before anything runs; in a cell (another seed's map) the error fails
//!   that cell only (exit 1).
//! - **Determinism.** A heuristic policy's random draws come from the `rng` of
//!   [`HeuristicPolicy::control`], the episode's policy stream; an agent's from
//!   [`BuildContext::seed`] and the seeds of [`Agent::child`] and [`Agent::snapshot`]. The
//!   environments of training are seeded by the harness. Nothing else (time, thread, address)
//!   may change a result: a suite gives the same `runs.jsonl` on every run, whatever `--jobs`
//!   (wall times aside).

use crate::env::UavMecEnv;
use crate::mo::VecEnv;
use crate::{PluginError, SimRng};
use std::fmt::Debug;
use std::path::Path;

/// What a heuristic policy returns each slot; defined beside [`UavMecEnv::step_direct`], which
/// flies it, and re-exported here with the rest of the learner contract.
pub use crate::env::DirectControl;

/// What a learner builds.
pub enum LearnerInstance {
    /// A fixed rule that never learns (the greedy baselines).
    Heuristic(Box<dyn HeuristicPolicy>),
    /// A front of fixed rules: one policy per value of one parameter (a greedy method whose
    /// trajectory lists values, e.g. `speed_mps: [5, 10, 20]`), each with its label
    /// (`speed_mps = 10`), in the order written. The harness evaluates each on the cell's
    /// evaluation episodes and records them as the cell's front.
    HeuristicFront(Vec<(String, Box<dyn HeuristicPolicy>)>),
    /// A trainable multi-objective agent (PPO, TDL, SAC, TD3).
    Agent(Box<dyn Agent>),
}

impl Debug for LearnerInstance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LearnerInstance::Heuristic(_) => f.write_str("LearnerInstance::Heuristic"),
            LearnerInstance::HeuristicFront(v) => {
                write!(f, "LearnerInstance::HeuristicFront({} policies)", v.len())
            }
            LearnerInstance::Agent(_) => f.write_str("LearnerInstance::Agent"),
        }
    }
}

/// Which implementation of a learning learner's arithmetic trains its agents: a learner
/// field, `backend: auto | cpu | torch` (written out only when not `auto`, so that the cells
/// of a suite without it keep their hashes; the record's `learner` holds it).
///
/// - `cpu`: the project's own kernels in plain Rust (`mecbench-kernels`: the fused paths,
///   with hand-derived gradients), on the CPU only;
/// - `torch`: libtorch (tch), with its autograd, on the CPU or CUDA;
/// - `auto` (the default): `cpu` where the device is the CPU, `torch` on CUDA (the fastest on
///   each, measured: docs/design.md, "Backends: the arithmetic is configuration").
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// `cpu` on the CPU, `torch` on CUDA.
    #[default]
    Auto,
    /// The project's own CPU kernels (no libtorch in the arithmetic).
    Cpu,
    /// libtorch, on the suite's device.
    Torch,
}

impl Backend {
    /// Whether it is `auto` (for `skip_serializing_if`).
    pub fn is_auto(&self) -> bool {
        *self == Backend::Auto
    }

    /// The backend that runs on a device (`cuda`: the suite's `device: cuda`): `auto` resolved;
    /// an error, saying why, for `cpu` on CUDA.
    pub fn resolve(self, cuda: bool) -> Result<Backend, String> {
        match (self, cuda) {
            (Backend::Auto, false) | (Backend::Cpu, false) => Ok(Backend::Cpu),
            (Backend::Auto, true) | (Backend::Torch, _) => Ok(Backend::Torch),
            (Backend::Cpu, true) => Err(
                "`cpu` runs on the CPU only, and the suite has `device: cuda`: use `auto` or `torch`"
                    .to_string(),
            ),
        }
    }

    /// Its name in a suite.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Auto => "auto",
            Backend::Cpu => "cpu",
            Backend::Torch => "torch",
        }
    }
}

/// What a learner needs to know to build an agent.
#[derive(Clone, Debug, PartialEq)]
pub struct BuildContext {
    /// Observation length.
    pub obs_dim: usize,
    /// Action length (actions lie in [-1, 1]).
    pub act_dim: usize,
    /// Number of objectives.
    pub num_objectives: usize,
    /// The preference weight w (sums to 1) the agent optimises w . r for.
    pub weight: Vec<f64>,
    /// Seed of the agent's own RNG: initial weights, action noise, minibatch order, replay
    /// sampling all come from it.
    pub seed: u64,
    /// Run the networks on CUDA (`device: cuda`).
    pub cuda: bool,
}

/// What a call to [`Agent::train`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrainReport {
    /// Environment steps taken in this call.
    pub env_steps: u64,
    /// Undiscounted return vectors of the training episodes that ended in this call.
    pub episode_returns: Vec<Vec<f64>>,
    /// Mean losses of the last iteration, by name (for logs).
    pub losses: Vec<(String, f64)>,
}

/// A trainable multi-objective agent with a vector critic, optimising the weighted return.
/// `Send`: the framework trains its tasks on a thread pool. See the [module
/// documentation](self) for the contract.
pub trait Agent: Send {
    /// Trains for `iterations` policy updates on `envs` (an on-policy iteration is a batch of
    /// `steps_per_iter` steps then its epochs; an off-policy one is `steps_per_iter` steps with
    /// one gradient update each, after `learning_starts`).
    fn train(&mut self, envs: &mut VecEnv, iterations: usize) -> Result<TrainReport, PluginError>;
    /// The action for one observation: the policy's mean when `deterministic`, else a sample.
    fn act(&mut self, obs: &[f32], deterministic: bool, action: &mut [f32]);
    /// A child task: a copy of this agent (parameters, normalisers) that trains under
    /// `weight`, with its own RNG stream `seed`.
    fn child(&self, weight: &[f64], seed: u64) -> Result<Box<dyn Agent>, PluginError>;
    /// A copy that acts as this agent does now (parameters, normalisers), to be evaluated and
    /// archived, not trained on: it may leave out what only training needs (a replay buffer).
    /// By default a child under the same weight.
    fn snapshot(&self, seed: u64) -> Result<Box<dyn Agent>, PluginError> {
        self.child(self.weight(), seed)
    }
    /// The weight it optimises.
    fn weight(&self) -> &[f64];
    /// How many environment copies it trains on at once.
    fn num_envs(&self) -> usize {
        1
    }
    /// Writes its parameters and normalisers under `dir`.
    fn save(&self, dir: &Path) -> Result<(), PluginError>;
    /// Reads what [`Agent::save`] wrote.
    fn load(&mut self, dir: &Path) -> Result<(), PluginError>;
    /// This agent as [`std::any::Any`], so that [`Agent::train_lockstep`] can recognise agents
    /// of its own type; `None` (the default) for an agent that has no lockstep path.
    fn as_any_mut(&mut self) -> Option<&mut dyn std::any::Any> {
        None
    }
    /// Trains this agent on `envs[0]` and `others[k]` on `envs[k + 1]`, `iterations` each,
    /// together: agents of one learner and shape in lockstep, each layer of all of them one
    /// batched call, each agent keeping its own arithmetic (weights, weight, RNG stream,
    /// normalisers, minibatch order), so that it ends as it would trained alone, to float
    /// tolerance. The reports are in the order of the agents (this one first). `None`, with
    /// nothing changed, where the learner has no such path or the agents differ: the caller
    /// then trains each with [`Agent::train`].
    fn train_lockstep(
        &mut self,
        _others: &mut [Box<dyn Agent>],
        _envs: &mut [VecEnv],
        _iterations: usize,
    ) -> Option<Result<Vec<TrainReport>, PluginError>> {
        None
    }
    /// Whether [`Agent::train_lockstep`] shares work between the agents (each layer of all of
    /// them one batched call), so that agents trained together cost less than apart. False (the
    /// default) where it has no lockstep path or runs each agent's own computation side by side:
    /// the caller then schedules the agents one at a time, which balances the threads better.
    /// Either way each agent ends as it would trained alone.
    fn lockstep_batches(&self) -> bool {
        false
    }
}

/// A learner's configuration: plain configuration, shared by every cell and thread. See the
/// [module documentation](self) for the contract.
#[typetag::serde(tag = "kind")]
pub trait Learner: Send + Sync + Debug {
    /// Builds the policy for an environment and a weight: once per cell, per framework task, and
    /// once while the suite is read. A parameter that cannot work with `ctx` is a
    /// [`PluginError::InvalidParam`] naming the plugin and the parameter.
    fn build(&self, ctx: &BuildContext) -> Result<LearnerInstance, PluginError>;

    /// A short label for method names made by a suite's `grid:` (`{learner}`); the tag by
    /// default. The greedy learner adds its trajectory (`greedy-circle`).
    fn label(&self) -> String {
        self.typetag_name().to_string()
    }

    /// How many policies a cell of it evaluates: 1, or the members of the
    /// [`LearnerInstance::HeuristicFront`] it builds (for the suite's work estimate).
    fn evaluated_policies(&self) -> usize {
        1
    }

    /// What one of its agents holds, for the suite's size limits (checked before any policy is
    /// built): its environment copies, its networks' hidden widths, its replay buffer. A
    /// heuristic holds none of these (the default).
    fn workload(&self) -> LearnerWorkload {
        LearnerWorkload::default()
    }
}

/// The size of a learner's agent, as [`Learner::workload`] states it.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LearnerWorkload {
    /// Environment copies it steps together (each a whole simulator); 0 for a heuristic.
    pub num_envs: usize,
    /// The hidden layer widths of its largest network (empty: no network).
    pub hidden: Vec<usize>,
    /// Transitions its replay buffer holds (0: none).
    pub replay: usize,
    /// Env steps of one training iteration (0: it does not train).
    pub steps_per_iter: usize,
    /// Off-policy: gradient updates per training (SB3's `gradient_steps`; 0 for an on-policy
    /// learner, -1 one update per env step collected).
    pub gradient_steps: i64,
    /// Off-policy: env steps between trainings (SB3's `train_freq`; 0 for an on-policy learner).
    pub train_freq: usize,
}

/// A fixed control rule that sees the whole simulator state. Built once per cell, it flies all
/// of the cell's evaluation episodes: whatever it keeps between episodes, `begin_episode` must
/// reset.
pub trait HeuristicPolicy: Send {
    /// Called once at the start of every episode, after [`UavMecEnv::reset`]: the place to plan
    /// on the episode's map ([`UavMecEnv::map_context`]) and to reject a parameter that cannot
    /// work on it ([`PluginError::InvalidParam`]).
    fn begin_episode(&mut self, env: &UavMecEnv) -> Result<(), PluginError>;
    /// The control for the current slot ([`UavMecEnv::slot`]), called once per slot. `rng` is
    /// the episode's policy stream, the only source of randomness allowed.
    fn control(&mut self, env: &UavMecEnv, rng: &mut SimRng) -> DirectControl;
    /// The action for the current slot through the environment's regular action interface
    /// ([`UavMecEnv::step`], as an agent's action is flown, whatever the environment's
    /// `action` option says), instead of the direct control of [`HeuristicPolicy::control`],
    /// which is then not called for that slot. `None` (the default): direct control.
    fn action(&mut self, _env: &UavMecEnv) -> Option<[f64; 3]> {
        None
    }
}
