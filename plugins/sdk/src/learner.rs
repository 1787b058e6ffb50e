//! The learner plugin kind: builds the policy that flies the UAV and picks the GDs it serves.
//!
//! A learner either builds a heuristic policy, which gives the simulator's direct control
//! (env-model.md, step 3: heading, distance, the GDs to serve), or a trainable agent.

use crate::env::UavMecEnv;
use crate::{PluginError, SimRng};
use std::fmt::Debug;

/// The direct control of one slot: a move and at most one GD to serve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectControl {
    /// Heading (rad).
    pub heading_rad: f64,
    /// Distance (m), clipped by the simulator to [0, v_max tau].
    pub distance_m: f64,
    /// The GD that uploads this slot, if any; ignored unless it is eligible.
    pub serve: Option<usize>,
}

/// What a learner builds.
pub enum LearnerInstance {
    /// A fixed rule that never learns (the greedy baselines).
    Heuristic(Box<dyn HeuristicPolicy>),
}

impl Debug for LearnerInstance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LearnerInstance::Heuristic(_) => f.write_str("LearnerInstance::Heuristic"),
        }
    }
}

/// A learner's configuration.
#[typetag::serde(tag = "kind")]
pub trait Learner: Send + Sync + Debug {
    /// Builds the policy.
    fn build(&self) -> Result<LearnerInstance, PluginError>;

    /// A short label for method names made by a suite's `grid:` (`{learner}`); the tag by
    /// default. The greedy learner adds its trajectory (`greedy-circle`).
    fn label(&self) -> String {
        self.typetag_name().to_string()
    }
}

/// A fixed control rule that sees the whole simulator state.
pub trait HeuristicPolicy: Send {
    /// Called once at the start of every episode, after [`UavMecEnv::reset`].
    fn begin_episode(&mut self, env: &UavMecEnv) -> Result<(), PluginError>;
    /// The control for the current slot.
    fn control(&mut self, env: &UavMecEnv, rng: &mut SimRng) -> DirectControl;
}
