//! `bench merge DIR... --out OUT`: joins the results directories of the shards of one suite.

use super::{input_or_failure, BadInput};
use crate::exit;
use crate::report::{Exporter, Markdown};
use crate::results::{DirLock, DirState, LockError, ResultsDir};
use crate::shard::{self, MergeError};
use std::path::{Path, PathBuf};

/// A merge error as exit 2 (bad input) or 1 (an I/O failure).
pub fn err(e: MergeError) -> anyhow::Error {
    let bad = e.is_bad_input();
    input_or_failure(e, bad)
}

/// Takes the lock of `dir` when it is a results directory or an empty folder (so that no
/// `bench run` writes it meanwhile); `None` for anything else, which the command then reports.
/// Exit 2 when a running `bench run` holds it.
pub fn lock_results(dir: &Path) -> anyhow::Result<Option<DirLock>> {
    let rd = ResultsDir::new(dir);
    if !matches!(rd.state(), Ok(DirState::Results | DirState::Empty)) {
        return Ok(None);
    }
    match rd.lock() {
        Ok(l) => Ok(Some(l)),
        Err(e @ LockError::Held { .. }) => {
            Err(BadInput::msg(format!("{e}; wait for it to end")).into())
        }
        Err(LockError::Io(e)) => Err(BadInput::of(e).into()),
    }
}

/// `bench merge`: joins `dirs` into `out`; the exit code. An `out` that is not a folder, or a
/// non-empty folder that is not a results directory, is refused (exit 2), even with `force`.
pub fn cmd(dirs: &[PathBuf], out: &Path, force: bool, allow_missing: bool) -> anyhow::Result<i32> {
    match ResultsDir::new(out).state() {
        Ok(DirState::NotADir) => {
            return Err(
                BadInput::msg(format!("--out {}: is not a directory", out.display())).into(),
            )
        }
        Ok(DirState::Foreign(_)) => {
            return Err(BadInput::msg(format!(
                "--out {}: is not empty and is not a mecbench results directory; bench merge \
                 never writes into such a folder (not even with --force)",
                out.display()
            ))
            .into())
        }
        _ => {}
    }
    let _lock = lock_results(out)?;
    let o = shard::merge(dirs, out, &shard::MergeOptions { force }).map_err(err)?;
    for w in &o.warnings {
        eprintln!("warning: {w}");
    }
    print!("{}", Exporter::render(&Markdown, &o.summary));
    println!();
    for s in &o.sources {
        let shard = s.shard.map_or(String::new(), |k| format!(" (shard {k})"));
        println!(
            "{}{shard}: {} records, {} kept",
            s.dir.display(),
            s.records,
            s.used
        );
    }
    println!(
        "merged {} directories of suite `{}`: {} of {} cells, {} missing, {} failed; results in {}",
        o.sources.len(),
        o.suite,
        o.records.len(),
        o.cells,
        o.missing.len(),
        o.failed,
        o.dir.display()
    );
    for m in &o.missing {
        eprintln!("cell missing: {m}");
    }
    super::say_failed_cells(&o.records);
    if !o.missing.is_empty() {
        eprintln!(
            "the merge is incomplete: {} cell(s) missing{}",
            o.missing.len(),
            if allow_missing {
                " (allowed by --allow-missing)"
            } else {
                ""
            }
        );
    }
    Ok(
        if (!o.missing.is_empty() && !allow_missing) || o.failed > 0 {
            exit::CELL_FAILED
        } else {
            exit::OK
        },
    )
}
