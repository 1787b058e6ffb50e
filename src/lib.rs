//! mecbench: a declarative, config-driven benchmark harness for UAV-assisted mobile edge
//! computing. A YAML suite names plugins (learner, scheduler, trajectory) by tag; the harness
//! expands the matrix of methods x seeds, runs every cell in parallel and reports the objectives
//! (total task delay f1 and UAV energy f2).
//!
//! The harness is one folder per room, and a room imports only the rooms before it:
//!
//! ```text
//! suite -> results -> framework -> report -> run -> shard -> cli
//! ```
//!
//! * [`suite`]: the suite file: model, parse, validate, expand into cells, shards.
//! * [`results`]: a results directory: its file names, records, summary, provenance, shard
//!   file, the record-selection rule and the hypervolume references.
//! * [`framework`]: the evolutionary multi-objective framework (EMODRL).
//! * [`report`]: the summary, one exporter per format, figures, the HTML page, `compare`.
//! * [`run`]: the pool that runs the cells, emitting events to a reporter.
//! * [`shard`]: merging results directories, and Slurm plans.
//! * [`cli`]: one file per subcommand of `bench`; `src/main.rs` only calls [`cli::main`].
//!
//! [`exit`] (exit codes) and [`plugins`] (links the plugin crates) import nothing of the
//! harness. The Pareto metrics are the `mecbench-pareto` crate, re-exported as [`pareto`].

pub mod cli;
pub mod exit;
pub mod framework;
pub mod plugins;
pub mod report;
pub mod results;
pub mod run;
pub mod shard;
pub mod suite;

pub use mecbench_pareto as pareto;
pub use mecbench_sdk as sdk;
