//! Room `framework`: the evolutionary multi-objective framework (EMODRL, after PGMORL): it
//! turns one learner into a set of non-dominated policies ([`emo`]), with its task selection and
//! performance buffer ([`population`]) and the choice of the tasks each generation trains
//! ([`selection`]: the paper's rule or PGMORL's prediction-guided one). The Pareto analysis it
//! runs is the `mecbench-pareto` crate.
//!
//! May import: [`crate::suite`], [`crate::results`] (and the plugin crates).

mod chains;
pub mod emo;
mod meter;
pub mod population;
pub mod selection;

pub use emo::{EmoHooks, EmoOutcome, EmoSettings, PolicyEval};
