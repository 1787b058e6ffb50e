//! `bench run SUITE`: runs every method x seed of a suite (or one shard of it), prints the
//! summary, and optionally saves it as a baseline.

use super::{check_file_path, input_or_failure, load, say_failed_cells, BadInput};
use crate::exit;
use crate::report::compare;
use crate::report::{Exporter, Markdown};
use crate::results::{ResultsDir, ShardFileError};
use crate::run::RunOptions;
use crate::suite::Shard;
use anyhow::Context;
use std::path::PathBuf;

/// The flags of `bench run`.
#[derive(Clone, Debug, Default, clap::Args)]
pub struct Args {
    /// The suite file (optional with --resume: then DIR/suite.resolved.yaml is used).
    pub suite: Option<PathBuf>,
    /// Results directory (default results/<suite>/<UTC timestamp>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Keep the finished cells in --out DIR and run only the rest.
    #[arg(long)]
    pub resume: bool,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
    /// After the run, write its summary as a baseline file for `bench compare` (not written
    /// when a cell failed).
    #[arg(long, value_name = "FILE")]
    pub save_baseline: Option<PathBuf>,
    /// Run only shard K of N: the cells whose matrix index % N == K, with 0 <= K < N
    /// (recorded in DIR/shard.json; join the shards with `bench merge`).
    #[arg(long, value_name = "K/N", allow_hyphen_values = true)]
    pub shard: Option<String>,
    /// Write into --out DIR although it holds results: replace them, or with --resume run
    /// an edited suite there (records of no cell are kept in DIR/runs.aside.jsonl). A
    /// non-empty folder that is not a results directory is never written.
    #[arg(long)]
    pub force: bool,
    /// The reproducible mode (as the suite's `reproducible: true`): libtorch's portable
    /// kernels and MKL's COMPATIBLE branch, so that a learned cell gives the same bits on any
    /// x86-64 CPU at the same libtorch version and thread count (bench starts itself again
    /// with ATEN_CPU_CAPABILITY=default MKL_CBWR=COMPATIBLE when they are not set). Slower.
    #[arg(long)]
    pub reproducible: bool,
    /// The project's CPU kernels by their SSE builds (the elementwise loops 4 lanes wide, the
    /// exact products without FMA3), not their AVX ones: the same bits, slower; for showing so.
    #[arg(long)]
    pub sse_lanes: bool,
}

/// `bench run`: exit 1 when a cell failed.
pub fn cmd(args: Args) -> anyhow::Result<i32> {
    let Args {
        suite,
        out,
        jobs,
        resume,
        quiet,
        save_baseline,
        shard,
        force,
        reproducible,
        sse_lanes,
    } = args;
    let path = match (&suite, &out) {
        (Some(p), _) => p.clone(),
        (None, Some(dir)) if resume => ResultsDir::new(dir).resolved(),
        _ => {
            return Err(
                BadInput::msg("bench run needs a suite file (or --resume --out DIR)").into(),
            )
        }
    };
    if jobs == Some(0) {
        return Err(BadInput::msg("--jobs must be at least 1").into());
    }
    if let Some(b) = &save_baseline {
        check_file_path("--save-baseline", b)?;
    }
    let shard = shard
        .as_deref()
        .map(Shard::parse)
        .transpose()
        .map_err(BadInput::of)?;
    if let (Some(dir), Some(now), true) = (&out, shard, resume) {
        check_resumed_shard(dir, now)?;
    }
    let s = load(&path)?;
    let needs_mode =
        (reproducible || s.suite.reproducible) && !crate::results::arith::reproducible_in_force();
    let vars = restart_vars(needs_mode, std::env::var_os("GLIBC_TUNABLES").is_some());
    if !vars.is_empty() {
        return restart_with(&vars);
    }
    let opts = RunOptions {
        out,
        jobs,
        resume,
        progress: !quiet,
        shard,
        force,
        reproducible,
        sse_lanes,
    };
    // The error's message once (its source is already in it); exit 2 when it was found before
    // any cell ran.
    let outcome = crate::run::run(&s, &opts).map_err(|e| {
        if e.is_bad_input() {
            anyhow::Error::new(BadInput::of(e))
        } else {
            anyhow::anyhow!("run failed: {e}")
        }
    })?;
    // The warnings were said as they were found (the reporter), and are in DIR/warnings.txt.
    print!("{}", Exporter::render(&Markdown, &outcome.summary));
    println!(
        "\n{}{} cells run, {} kept from before, {} failed; results in {}",
        shard.map_or(String::new(), |s| format!("shard {s}: ")),
        outcome.ran,
        outcome.kept,
        outcome.failed,
        outcome.dir.display()
    );
    println!(
        "report: {}",
        ResultsDir::new(&outcome.dir).report_html().display()
    );
    say_failed_cells(&outcome.records);
    if let Some(b) = &save_baseline {
        write_baseline(b, &outcome)?;
    }
    Ok(if outcome.failed > 0 {
        exit::CELL_FAILED
    } else {
        exit::OK
    })
}

/// The variables `bench run` must start itself again with, if any: the reproducible mode's
/// ([`REPRODUCIBLE_VARS`](crate::suite::arith::REPRODUCIBLE_VARS)) when the run needs the mode
/// and it is not in force, and on Linux with glibc the allocator's settings
/// ([`ALLOCATOR_TUNABLES`](crate::suite::arith::ALLOCATOR_TUNABLES)) when the caller set no
/// `GLIBC_TUNABLES` (a caller's own, even an empty one, is kept). Empty: run as it is.
pub(crate) fn restart_vars(
    needs_mode: bool,
    tunables_set: bool,
) -> Vec<(&'static str, &'static str)> {
    let mut vars = Vec::new();
    if needs_mode {
        vars.extend(crate::suite::arith::REPRODUCIBLE_VARS);
    }
    if cfg!(all(target_os = "linux", target_env = "gnu")) && !tunables_set {
        vars.push(("GLIBC_TUNABLES", crate::suite::arith::ALLOCATOR_TUNABLES));
    }
    vars
}

/// Starts this `bench` again, with the same arguments and `vars` added to its environment:
/// libtorch reads `ATEN_CPU_CAPABILITY` once, at its first kernel, MKL reads `MKL_CBWR` once,
/// and glibc reads `GLIBC_TUNABLES` at the process's start, so they must be in the environment
/// from the start. On Unix the process is replaced (`exec`); returns only on failure.
pub(crate) fn restart_with(vars: &[(&str, &str)]) -> anyhow::Result<i32> {
    let exe = std::env::current_exe().context("starting bench again: finding bench itself")?;
    let mut cmd = std::process::Command::new(exe);
    cmd.args(std::env::args_os().skip(1));
    cmd.envs(vars.iter().copied());
    #[cfg(unix)]
    {
        use std::os::unix::process::CommandExt;
        let e = cmd.exec();
        Err(anyhow::Error::new(e)
            .context("starting bench again with its kernel and allocator settings"))
    }
    #[cfg(not(unix))]
    {
        let status = cmd
            .status()
            .context("starting bench again with its kernel settings")?;
        Ok(status.code().unwrap_or(exit::CELL_FAILED))
    }
}

/// A resumed shard must be the one `dir` holds (`shard.json`).
fn check_resumed_shard(dir: &std::path::Path, now: Shard) -> anyhow::Result<()> {
    let recorded = ResultsDir::new(dir).read_shard().map_err(|e| {
        let bad = matches!(e, ShardFileError::Bad { .. });
        input_or_failure(e, bad)
    })?;
    match recorded {
        Some(was) if was != now => Err(BadInput::msg(format!(
            "--shard {now}: {} holds shard {was}; resume it with --shard {was}",
            dir.display()
        ))
        .into()),
        _ => Ok(()),
    }
}

/// `--save-baseline FILE`: the run's summary as a baseline, unless a cell failed.
fn write_baseline(b: &std::path::Path, outcome: &crate::run::RunOutcome) -> anyhow::Result<()> {
    if outcome.failed > 0 {
        eprintln!(
            "not writing the baseline {}: {} cell(s) failed",
            b.display(),
            outcome.failed
        );
    } else {
        let base = compare::Baseline::of_run(outcome.summary.clone(), &outcome.dir);
        compare::write_baseline(b, &base).context("writing the baseline")?;
        println!("baseline written to {}", b.display());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::restart_vars;
    use crate::suite::arith::{ALLOCATOR_TUNABLES, REPRODUCIBLE_VARS};

    #[test]
    fn bench_restarts_only_for_what_is_missing() {
        let glibc = cfg!(all(target_os = "linux", target_env = "gnu"));
        let alloc: Vec<(&str, &str)> = if glibc {
            vec![("GLIBC_TUNABLES", ALLOCATOR_TUNABLES)]
        } else {
            vec![]
        };
        // Nothing missing: no restart.
        assert!(restart_vars(false, true).is_empty());
        // The caller's own allocator settings are kept; the mode's variables are added.
        assert_eq!(restart_vars(true, true), REPRODUCIBLE_VARS.to_vec());
        assert_eq!(restart_vars(false, false), alloc);
        let mut both = REPRODUCIBLE_VARS.to_vec();
        both.extend(alloc);
        assert_eq!(restart_vars(true, false), both);
    }
}
