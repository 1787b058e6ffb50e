//! What a mecbench plugin is written against: the plugin traits ([`Scheduler`], [`Trajectory`],
//! [`Learner`]), the plugin registry, and the UAV-MEC simulator of `docs/env-model.md`.
//!
//! A plugin crate depends on this crate (plus `serde`, `typetag` and `inventory` for the derive
//! and registration macros), implements one of the traits, and registers a description with
//! [`register_plugin!`]. See the README's "Adding a plugin crate".
//!
//! Each plugin kind's contract (when it is called, what it may assume, what it must return, how
//! it rejects a parameter, where its randomness comes from) is in its module's documentation:
//! [`scheduler`], [`trajectory`], [`learner`]. The helpers the shipped plugins share are public
//! there too: [`scheduler::sort_by_key_then_arrival`] (the ties of `fcfs`, `sjf`, `priority`),
//! [`schedule_cost`], and for trajectories [`trajectory::Follower`] with [`trajectory::Curve`],
//! [`trajectory::step_length`], [`trajectory::safe_move`] and [`trajectory::centre_inside`].

pub mod analytic;
pub mod env;
pub mod error;
pub mod geometry;
pub mod learner;
pub mod mo;
pub mod registry;
pub mod rng;
pub mod scheduler;
#[cfg(test)]
mod testsched;
pub mod trajectory;
pub mod validate;

pub use env::{DirectControl, EnvConfig, UavMecEnv};
pub use error::PluginError;
pub use geometry::Position;
pub use learner::{
    Agent, Backend, BuildContext, HeuristicPolicy, Learner, LearnerInstance, LearnerWorkload,
    TrainReport,
};
pub use mo::{EnvFactory, MoEnv, VecEnv};
pub use registry::{PluginInfo, PluginKind};
pub use rng::{derive_seed, SimRng};
pub use scheduler::{schedule_cost, QueuedTask, Scheduler};
pub use trajectory::{MapContext, Move, Trajectory, TrajectoryPlan};

#[doc(hidden)]
pub use inventory;
/// The `rand` the sdk is built with, so that plugins draw from [`SimRng`] with the same traits.
pub use rand;
#[doc(hidden)]
pub use serde_yaml;
