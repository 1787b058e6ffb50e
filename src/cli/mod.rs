//! Room `cli`: the `bench` command line, one file per subcommand. Each parses nothing itself
//! (clap did), calls the library, prints what it returns and gives the exit code; [`main`]
//! maps every error to a message and an exit code (see [`crate::exit`]).
//!
//! May import: every room.

// The clap doc comments below are the command-line help, plain text with <placeholders>, not
// HTML: rustdoc must not read them as tags.
#![allow(rustdoc::invalid_html_tags)]

pub mod compare;
pub mod env;
pub mod front;
pub mod list;
pub mod merge;
pub mod new;
pub mod plan;
pub mod report;
pub mod run;
pub mod trace;
pub mod validate;

use crate::{exit, suite};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// `bench`: its subcommands and flags.
#[derive(Parser)]
#[command(name = "bench", version, about = "mecbench: UAV-MEC benchmark harness")]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands of `bench`.
#[derive(Subcommand)]
pub enum Command {
    /// List the registered plugins: a summary of every kind, or with KIND every plugin of that
    /// kind with its defaults as YAML to paste into a suite (TAG: only that plugin); `env`
    /// lists the environment's options (docs/env-model.md section 4) under each preset.
    List {
        /// scheduler, trajectory or learner (or schedulers, trajectories, learners), or env.
        kind: Option<String>,
        /// One plugin's tag (e.g. sa), or with `env` one preset (paper, learnable, learnable-gd, uneven).
        tag: Option<String>,
    },
    /// Write a new plugin crate plugins/NAME (a working skeleton, a unit test and a suite) and
    /// link it into the harness: the workspace, src/plugins.rs and tests/registry.rs.
    New(new::Args),
    /// Parse and check a suite without running it.
    Validate {
        /// The suite file.
        suite: PathBuf,
        /// Measure this host first (5-15 s: each rated learner of the suite trains its
        /// reference workload) and scale the training estimate by its speed against the
        /// machine the rates were recorded on. The default does so when the recorded rates
        /// put the suite over 10 minutes.
        #[arg(long, conflicts_with = "no_calibrate")]
        calibrate: bool,
        /// Estimate from the recorded rates only, never measuring this host.
        #[arg(long)]
        no_calibrate: bool,
    },
    /// Print a suite's resolved environment and derived figures.
    Env {
        /// The suite file.
        suite: PathBuf,
    },
    /// Run every method x seed of a suite.
    Run(run::Args),
    /// Join the results directories of the shards (or any partial runs) of one suite into one,
    /// as an unsharded run writes it. Exit 1 when cells are still missing or failed.
    Merge {
        /// The results directories (written by `bench run`, e.g. with --shard).
        #[arg(required = true, value_name = "DIR")]
        dirs: Vec<PathBuf>,
        /// The merged results directory.
        #[arg(long, value_name = "OUT")]
        out: PathBuf,
        /// Overwrite OUT when it already holds results.
        #[arg(long)]
        force: bool,
        /// Exit 0 even when cells are missing (the merge is then incomplete).
        #[arg(long)]
        allow_missing: bool,
    },
    /// Write a Slurm job-array script that runs a suite in N shards, then merges them.
    Plan(plan::Args),
    /// Compare a results directory's summary with a baseline file, metric by metric. Exit 1
    /// when a metric is worse beyond its tolerance or a baseline method is missing.
    Compare(compare::Args),
    /// Write the reports of a results directory again (tables, SVG figures, report.html) from
    /// its suite.resolved.yaml and runs.jsonl, e.g. after a run was stopped half way.
    Report {
        /// The results directory.
        dir: PathBuf,
        /// Also write its summary as a baseline file for `bench compare`, as `bench run
        /// --save-baseline` does (not written when a cell failed): remakes a baseline of a
        /// finished run without running it again.
        #[arg(long, value_name = "FILE")]
        save_baseline: Option<PathBuf>,
    },
    /// Pareto metrics of a front in a CSV file (every objective a cost): the non-dominated
    /// points, hypervolume, sparsity, cardinality and expected utility.
    Front {
        /// The CSV file: comma-separated numbers, one point per line; an optional header line,
        /// blank lines and `#` comments are skipped.
        file: PathBuf,
        /// The hypervolume's reference point, comma-separated (default: per objective the max
        /// over the file's points plus 10% of their range).
        #[arg(long = "ref", value_name = "F1,F2,...", allow_hyphen_values = true)]
        reference: Option<String>,
        /// The number of evenly spread weights for the expected utility.
        #[arg(long, value_name = "K", default_value_t = 50)]
        weights: usize,
    },
    /// Fly one saved front policy of a finished run again (evaluation episode E, its
    /// deterministic policy, as the run evaluated it) and write the UAV's path as CSV.
    Trace(trace::Args),
}

/// An error that is the user's input, exit code 2: a library's error, kept with its kind and
/// source, or a message of the command line's own (a flag out of range).
#[derive(Debug)]
pub enum BadInput {
    /// What the command line found wrong.
    Message(String),
    /// The library's error (shown as itself: the wrapper is transparent).
    Error(Box<dyn std::error::Error + Send + Sync>),
}

impl BadInput {
    /// Bad input the command line describes itself.
    pub fn msg(message: impl Into<String>) -> BadInput {
        BadInput::Message(message.into())
    }

    /// A library error that is the user's input.
    pub fn of(e: impl std::error::Error + Send + Sync + 'static) -> BadInput {
        BadInput::Error(Box::new(e))
    }
}

impl std::fmt::Display for BadInput {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            BadInput::Message(m) => f.write_str(m),
            BadInput::Error(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for BadInput {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            BadInput::Message(_) => None,
            BadInput::Error(e) => e.source(),
        }
    }
}

/// Loads the suite file `path`; its errors are bad input.
pub fn load(path: &std::path::Path) -> anyhow::Result<suite::LoadedSuite> {
    suite::load(path).map_err(|e| BadInput::of(e).into())
}

/// Checks that the file `path` given to `flag` can be written: its folder exists and it is not
/// a folder itself.
pub fn check_file_path(flag: &str, path: &std::path::Path) -> Result<(), BadInput> {
    if path.is_dir() {
        return Err(BadInput::msg(format!(
            "{flag} {}: is a directory",
            path.display()
        )));
    }
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() && !p.is_dir() => Err(BadInput::msg(format!(
            "{flag} {}: the folder {} does not exist",
            path.display(),
            p.display()
        ))),
        _ => Ok(()),
    }
}

/// A path made absolute against the current folder (Slurm jobs may start elsewhere).
pub fn absolute(p: &std::path::Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Says on stderr each failed cell of `records`, with its error.
pub fn say_failed_cells(records: &[crate::results::CellRecord]) {
    for r in records.iter().filter(|r| r.error.is_some()) {
        eprintln!(
            "cell failed: {} seed {}: {}",
            r.method,
            r.seed,
            r.error.as_deref().unwrap_or("")
        );
    }
}

/// A library error as exit 2 when it is the user's input, else exit 1.
pub fn input_or_failure<E>(e: E, bad_input: bool) -> anyhow::Error
where
    E: std::error::Error + Send + Sync + 'static,
{
    if bad_input {
        BadInput::of(e).into()
    } else {
        e.into()
    }
}

/// Runs the subcommand of `cli`; its exit code.
pub fn dispatch(cli: Cli) -> anyhow::Result<i32> {
    match cli.command {
        Command::List { kind, tag } => list::cmd(kind.as_deref(), tag.as_deref()),
        Command::New(args) => new::cmd(&args),
        Command::Validate {
            suite,
            calibrate,
            no_calibrate,
        } => validate::cmd(
            &suite,
            match (calibrate, no_calibrate) {
                (true, _) => validate::Calibrate::Always,
                (_, true) => validate::Calibrate::Never,
                _ => validate::Calibrate::Auto,
            },
        ),
        Command::Env { suite } => env::cmd(&suite),
        Command::Run(args) => run::cmd(args),
        Command::Compare(args) => compare::cmd(args),
        Command::Front {
            file,
            reference,
            weights,
        } => front::cmd(&file, reference.as_deref(), weights),
        Command::Merge {
            dirs,
            out,
            force,
            allow_missing,
        } => merge::cmd(&dirs, &out, force, allow_missing),
        Command::Report { dir, save_baseline } => report::cmd(&dir, save_baseline.as_deref()),
        Command::Plan(args) => plan::cmd(args),
        Command::Trace(args) => trace::cmd(args),
    }
}

/// `bench`: parses the command line, runs it, and maps an error to its message on stderr and
/// its exit code (2 for bad input, 1 otherwise).
pub fn main() -> i32 {
    match dispatch(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            if e.downcast_ref::<BadInput>().is_some() {
                eprintln!("error: {e}");
                exit::BAD_INPUT
            } else {
                eprintln!("error: {e:#}");
                exit::CELL_FAILED
            }
        }
    }
}
