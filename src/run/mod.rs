//! Room `run`: runs the cells of a suite in parallel on a rayon pool and writes the results
//! directory as each cell finishes. It emits cell events to a [`Reporter`]; the indicatif
//! progress bars are one reporter ([`ProgressBars`]).
//!
//! May import: [`crate::suite`], [`crate::results`], [`crate::framework`], [`crate::report`].

mod cell;
pub(crate) use cell::slug;
pub(crate) use record::map_of;
mod evaluate;
mod finish;
mod guard;
pub mod outcome;
mod pool;
mod progress;
mod record;

pub use evaluate::evaluate_policy;
pub use guard::suite_changes;
pub use outcome::{CellError, CellOutcome};
pub use pool::{OpenRecordWriter, RecordWriter, RunsFile};
pub use progress::ProgressBars;

use crate::results::{
    provenance_now, utc_timestamp, write_atomic, CellRecord, CellStatus, ResultsDir, ResultsError,
    Summary,
};
use crate::suite::{Cell, LoadedSuite, Shard, Suite};
use finish::Earlier;
use std::collections::HashSet;
use std::path::PathBuf;
use thiserror::Error;

/// What a run tells its reporter, cell by cell and warning by warning. Called from the worker
/// threads. Every event is ignored unless a reporter says otherwise.
pub trait Reporter: Sync {
    /// The run starts: `pending` cells of suite `suite` are to run.
    fn started(&self, _suite: &str, _pending: usize) {}
    /// `cell` starts.
    fn cell_started(&self, _cell: &Cell) {}
    /// What the running `cell` is doing now.
    fn cell_progress(&self, _cell: &Cell, _message: &str) {}
    /// `cell` finished (or failed) with `record`, which is already in `runs.jsonl`.
    fn cell_finished(&self, _cell: &Cell, _record: &CellRecord) {}
    /// Every pending cell has finished.
    fn finished(&self) {}
    /// Something the user should know (a record set aside, a lock taken over), said as soon
    /// as it is found, whether or not the run then finishes.
    fn warning(&self, _message: &str) {}
}

/// A reporter that shows nothing.
#[derive(Clone, Copy, Debug, Default)]
pub struct Silent;

impl Reporter for Silent {}

/// One running cell's line to the reporter.
struct CellBar<'a> {
    reporter: &'a dyn Reporter,
    cell: &'a Cell,
}

impl CellBar<'_> {
    fn set_message(&self, message: String) {
        self.reporter.cell_progress(self.cell, &message);
    }
}

/// Why a run could not go on (cell failures are recorded, not raised).
#[derive(Debug, Error)]
pub enum RunError {
    /// A results file could not be written while the cells ran or after.
    #[error(transparent)]
    Results(#[from] ResultsError),
    /// The results directory could not be created or written before any cell ran.
    #[error("{0}")]
    Out(ResultsError),
    /// The results directory is not one this run may write (see [`RunOptions::force`]).
    #[error("{0}")]
    Refused(String),
    /// The thread pool could not be built.
    #[error("cannot start {jobs} worker threads: {source}")]
    Pool {
        /// Threads asked for.
        jobs: usize,
        /// The error.
        #[source]
        source: rayon::ThreadPoolBuildError,
    },
    /// `--resume` without a results directory to resume.
    #[error("{0}")]
    Resume(String),
    /// The reproducible mode was asked for, and this process did not start with its
    /// variables set (they must be in the environment before libtorch's first kernel).
    #[error(
        "the reproducible mode needs {} set before the process starts (`bench run \
         --reproducible` and a suite's `reproducible: true` start bench again with them)",
        crate::suite::arith::REPRODUCIBLE_VARS
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" ")
    )]
    NotReproducible,
    /// The CPU kernels this run needs are not those already in force in this process (a run
    /// of another mode ran in it before).
    #[error("{0}")]
    Kernels(#[from] mecbench_kernels::KernelsFixed),
}

impl RunError {
    /// Whether the error is the user's input (a flag, the results directory), found before any
    /// cell ran.
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            RunError::Out(_)
                | RunError::Refused(_)
                | RunError::Resume(_)
                | RunError::NotReproducible
        )
    }
}

/// How to run a suite.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    /// The results directory (default `results/<suite>/<UTC timestamp>`).
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    pub jobs: Option<usize>,
    /// Keep the finished cells found in `out` and run only the rest.
    pub resume: bool,
    /// Draw progress bars on stderr (hidden anyway when stderr is not a terminal).
    pub progress: bool,
    /// Run only the cells of this shard (all cells: `None`).
    pub shard: Option<Shard>,
    /// Write into `out` although it holds results: without `resume` they are replaced; with
    /// it, the directory may hold another suite (its records of no cell of this one are kept
    /// aside in `runs.aside.jsonl`). A folder that is not a results directory is never written.
    pub force: bool,
    /// Run in the reproducible mode (as the suite's `reproducible: true`): the process must
    /// have started with [`crate::suite::arith::REPRODUCIBLE_VARS`] set, or the run is refused.
    pub reproducible: bool,
    /// The fused paths' elementwise loops and the exact products by their SSE (portable)
    /// builds, not their AVX ones: the same bits, for showing so (`bench run --sse-lanes`).
    pub sse_lanes: bool,
}

impl RunOptions {
    /// Whether `suite` runs in the reproducible mode under these options.
    pub fn reproducible_for(&self, suite: &Suite) -> bool {
        self.reproducible || suite.reproducible
    }

    /// The project's CPU kernels a run takes: the exact products where the reproducible mode
    /// is in force in this process (libtorch then runs its portable kernels; a run that asks
    /// for the mode without it is refused before this), the SSE lanes with `sse_lanes`.
    /// Chosen here, from the run's configuration; no kernel reads the environment.
    pub fn kernels(&self) -> mecbench_kernels::Kernels {
        let mode = crate::results::arith::reproducible_in_force();
        let k = mecbench_kernels::Kernels::for_run(mode);
        if self.sse_lanes {
            k.narrow()
        } else {
            k
        }
    }
}

/// What a run produced.
#[derive(Debug)]
pub struct RunOutcome {
    /// The results directory.
    pub dir: PathBuf,
    /// Every record, in suite order.
    pub records: Vec<CellRecord>,
    /// The summary over seeds.
    pub summary: Summary,
    /// Cells that ran in this invocation.
    pub ran: usize,
    /// Cells kept from an earlier run (`--resume`).
    pub kept: usize,
    /// Records that failed.
    pub failed: usize,
    /// Warnings (unreadable records skipped, records set aside, a lock taken over), each
    /// already told to the reporter and written to `warnings.txt`.
    pub warnings: Vec<String>,
}

/// Runs `loaded` as `opts` says, with indicatif progress bars on stderr when `opts.progress`
/// (see [`run_with`]).
pub fn run(loaded: &LoadedSuite, opts: &RunOptions) -> Result<RunOutcome, RunError> {
    run_with(loaded, opts, &ProgressBars::new(opts.progress))
}

/// Runs `loaded` as `opts` says, telling `reporter` about every cell. Cell failures are
/// recorded; only I/O problems are errors.
pub fn run_with(
    loaded: &LoadedSuite,
    opts: &RunOptions,
    reporter: &dyn Reporter,
) -> Result<RunOutcome, RunError> {
    run_writing(loaded, opts, reporter, &RunsFile)
}

/// Runs `loaded` as [`run_with`] does, appending each finished cell's record through the
/// writer `records` opens (the shipped one: [`RunsFile`]).
pub fn run_writing(
    loaded: &LoadedSuite,
    opts: &RunOptions,
    reporter: &dyn Reporter,
    records: &dyn OpenRecordWriter,
) -> Result<RunOutcome, RunError> {
    let suite = &loaded.suite;
    if opts.reproducible_for(suite) && !crate::results::arith::reproducible_in_force() {
        return Err(RunError::NotReproducible);
    }
    mecbench_kernels::select(opts.kernels())?;
    let dir = out_dir(suite, opts)?;
    let rd = ResultsDir::new(&dir);
    // Every check of the directory, and every write before the first cell, fails as bad input
    // (RunError::Out, RunError::Refused) before anything runs.
    let prepared = guard::prepare(&rd, suite, opts)?;
    let _lock = prepared.lock;
    let mut warnings = Warnings {
        reporter,
        said: Vec::new(),
    };
    for w in prepared.warnings {
        warnings.push(w);
    }
    let ran = run_prepared(
        suite,
        opts,
        &rd,
        prepared.write_resolved,
        records,
        &mut warnings,
    );
    // The warnings go into the results folder whether the run finished or failed.
    let written = rd.write_warnings(&warnings.said);
    let (records, summary, ran, kept) = ran?;
    written?;
    let failed = records
        .iter()
        .filter(|r| r.status == CellStatus::Failed)
        .count();
    Ok(RunOutcome {
        dir,
        ran,
        kept,
        failed,
        records,
        summary,
        warnings: warnings.said,
    })
}

/// The warnings of a run: each told to the reporter as it is found, and kept.
struct Warnings<'a> {
    reporter: &'a dyn Reporter,
    said: Vec<String>,
}

impl Warnings<'_> {
    fn push(&mut self, warning: String) {
        self.reporter.warning(&warning);
        self.said.push(warning);
    }
}

/// What a run yields once its directory is prepared: the records in suite order, the summary,
/// the cells run and the cells kept.
type Ran = (Vec<CellRecord>, Summary, usize, usize);

/// The run in a prepared (checked, locked) directory: its suite written, the earlier records
/// read, the pending cells run, the records joined and the reports written.
fn run_prepared(
    suite: &Suite,
    opts: &RunOptions,
    rd: &ResultsDir,
    write_resolved: bool,
    records: &dyn OpenRecordWriter,
    warnings: &mut Warnings<'_>,
) -> Result<Ran, RunError> {
    write_suite(rd, suite, opts, write_resolved)?;
    let earlier = read_earlier(rd, opts, warnings)?;
    let all = crate::suite::cells(suite);
    let (pending, kept) = pending_cells(&all, opts, &earlier.records);
    let pool = pool::build_pool(opts.jobs)?;
    let writer = records.open(&rd.runs()).map_err(RunError::Out)?;
    let reporter = warnings.reporter;
    let fresh = pool::run_cells(&pool, suite, &pending, reporter, writer, &rd.policies())?;
    let (records, summary) = finish::finish(rd, suite, &all, earlier, fresh, warnings)?;
    Ok((records, summary, pending.len(), kept))
}

/// The results directory: `--out`, or `results/<suite>/<UTC timestamp>` for a fresh run.
fn out_dir(suite: &Suite, opts: &RunOptions) -> Result<PathBuf, RunError> {
    match &opts.out {
        Some(d) => Ok(d.clone()),
        None if opts.resume => Err(RunError::Resume(
            "--resume needs the results directory (--out DIR)".into(),
        )),
        None => Ok(PathBuf::from("results")
            .join(&suite.name)
            .join(utc_timestamp())),
    }
}

/// Writes `suite.resolved.yaml` (when `write_resolved`) and `shard.json`, which says which
/// cells the directory is meant to hold (none: every cell).
fn write_suite(
    rd: &ResultsDir,
    suite: &Suite,
    opts: &RunOptions,
    write_resolved: bool,
) -> Result<(), RunError> {
    if write_resolved {
        let mut s = suite.clone();
        let mut p = provenance_now();
        let mut a = crate::results::arith::arithmetic_now(pool::jobs_of(opts.jobs));
        a.sse_lanes = opts.sse_lanes;
        p.arithmetic = Some(a);
        s.provenance = Some(p);
        write_atomic(&rd.resolved(), s.to_resolved_yaml().as_bytes()).map_err(RunError::Out)?;
    }
    rd.record_shard(opts.shard).map_err(RunError::Out)
}

/// The records (and unreadable lines) of a resumed run's `runs.jsonl`; a fresh run empties it.
fn read_earlier(
    rd: &ResultsDir,
    opts: &RunOptions,
    warnings: &mut Warnings<'_>,
) -> Result<Earlier, RunError> {
    if !opts.resume {
        write_atomic(&rd.runs(), b"").map_err(RunError::Out)?;
        return Ok(Earlier::default());
    }
    let (records, skipped) = rd.read_runs().map_err(RunError::Out)?;
    for w in skipped {
        warnings.push(w);
    }
    Ok(Earlier {
        records,
        unreadable: rd.unreadable_lines().map_err(RunError::Out)?,
    })
}

/// The cells of the run's shard (every cell when unsharded) that have no finished record in
/// `earlier`, and how many of the shard's cells do.
fn pending_cells(all: &[Cell], opts: &RunOptions, earlier: &[CellRecord]) -> (Vec<Cell>, usize) {
    let done: HashSet<(&str, u64, &str)> = earlier
        .iter()
        .filter(|r| r.status == CellStatus::Ok)
        .map(|r| (r.method.as_str(), r.seed, r.config_hash.as_str()))
        .collect();
    let in_shard = |c: &&Cell| opts.shard.is_none_or(|s| s.contains(c.index));
    let pending: Vec<Cell> = all
        .iter()
        .filter(in_shard)
        .filter(|c| !done.contains(&(c.method.name.as_str(), c.seed, c.hash.as_str())))
        .cloned()
        .collect();
    let kept = all.iter().filter(in_shard).count() - pending.len();
    (pending, kept)
}
