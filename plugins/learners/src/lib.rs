//! The learner plugins of mecbench: what builds the policy that flies the UAV and picks the GDs
//! it serves.
//!
//! | tag | policy |
//! |---|---|
//! | `greedy` | flies a fixed [`Trajectory`](mecbench_sdk::Trajectory) (or a front, one per listed value) and serves the nearest eligible GD |
//! | `constant` | flies one constant action through the env's action (or a front, one per listed value): the fixed-action heuristics of `gd-speed` |
//! | `ppo` | multi-objective PPO (clipped surrogate, GAE, vector critic); `policy: set` scores each GD by one shared network |
//! | `tdl` | target distribution learning, the paper's Algorithm 4 (eqs. 24-31) |
//! | `sac` | multi-objective SAC (twin vector critics, entropy tuning) |
//! | `td3` | multi-objective TD3 (twin vector critics, target smoothing, delayed actor) |

#![warn(missing_docs)]

// The algorithms, each one file read top to bottom: config, networks, update.
mod constant;
mod greedy;
mod ppo;
mod sac;
mod td3;
mod tdl;

// The on-policy machinery (PPO, TDL).
mod advantage;
mod fused;
mod lockstep;
mod normalise;
mod onpolicy;
mod policy;
mod rollout;

// The off-policy machinery (SAC, TD3).
mod critic;
mod fused_off;
mod offpolicy;
mod offpolicy_lockstep;
mod replay;

// Shared by both.
mod checkpoint;
mod validate;

// No import circle between these files (`scripts/import-cycles.py`): in each family the agent
// and its traits (`onpolicy`, `offpolicy`) sit below the paths built on them (`rollout`,
// `lockstep`, `fused`; `critic`, `offpolicy_lockstep`, `fused_off`) and import none of them;
// the algorithms join the two through their trait implementations.

#[cfg(test)]
mod backends;
#[cfg(test)]
mod testutil;

pub use constant::{ActionError, ActionSpec, Constant};
pub use greedy::{Greedy, GreedyPolicy, TrajectorySpec};
pub use ppo::Ppo;
pub use sac::Sac;
pub use td3::Td3;
pub use tdl::Tdl;
