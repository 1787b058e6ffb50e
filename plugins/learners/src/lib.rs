//! The learner plugins of mecbench: what builds the policy that flies the UAV and picks the GDs
//! it serves.
//!
//! | tag | policy |
//! |---|---|
//! | `greedy` | flies a fixed [`Trajectory`](mecbench_sdk::Trajectory) and serves the nearest eligible GD |

#![warn(missing_docs)]

mod greedy;

pub use greedy::{Greedy, GreedyPolicy};
