//! Beyond one machine: shards of a suite, and joining their results directories.
//!
//! `bench run SUITE --shard K/N` runs only the cells whose matrix index modulo `N` is `K`
//! (shards are numbered from 0 to N-1) and records `{"k": K, "n": N}` in the `shard.json` of its
//! results directory. [`merge`] joins the results directories of the shards (or of any partial
//! runs) of one suite into one directory that is identical to an unsharded run of the suite,
//! wall times aside. [`slurm_script`] writes a Slurm job array that does both.

use crate::results::{
    read_runs, supersedes, write_atomic, write_runs, CellRecord, CellStatus, ResultsError, Summary,
};
use crate::runner::{cells, share_reference, write_reports, Cell, FIGURES_DIR};
use crate::suite::{LoadedSuite, Suite, SuiteError};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::fmt;
use std::path::{Component, Path, PathBuf};
use thiserror::Error;

/// The file of a results directory that records the shard it holds.
pub const SHARD_FILE: &str = "shard.json";
/// The resolved suite of a results directory.
pub const RESOLVED_FILE: &str = "suite.resolved.yaml";
/// The per-cell records of a results directory.
pub const RUNS_FILE: &str = "runs.jsonl";
/// The saved policies of a results directory.
pub const POLICIES_DIR: &str = "policies";

/// Why shards could not be planned or merged.
#[derive(Debug, Error)]
pub enum MergeError {
    /// A `--shard` value that is not `K/N` with `0 <= K < N`.
    #[error("{0}")]
    BadShard(String),
    /// No results directory was named.
    #[error("nothing to merge: name at least one results directory")]
    NoDirs,
    /// A directory lacks a file every results directory has.
    #[error("{}: not a results directory: it has no {file}", .dir.display())]
    NotResults {
        /// The directory.
        dir: PathBuf,
        /// The missing file.
        file: &'static str,
    },
    /// A `suite.resolved.yaml` that does not load.
    #[error(transparent)]
    Suite(#[from] SuiteError),
    /// Two directories hold results of different suites.
    #[error(
        "{} and {} hold results of different suites ({detail}); only the results of one suite can be merged",
        .first.display(),
        .other.display()
    )]
    DifferentSuites {
        /// The first directory.
        first: PathBuf,
        /// The directory whose suite differs.
        other: PathBuf,
        /// The first difference.
        detail: String,
    },
    /// The output directory already holds results.
    #[error(
        "{}: already holds a runs.jsonl; merge into another directory, or pass --force to overwrite it",
        .0.display()
    )]
    OutExists(PathBuf),
    /// A `shard.json` that does not parse.
    #[error("{}: not a shard file: {message}", .path.display())]
    BadShardFile {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A results file could not be read or written.
    #[error(transparent)]
    Results(#[from] ResultsError),
}

impl MergeError {
    /// Whether the error is the user's input (a flag, a directory), not a run-time failure.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, MergeError::Results(_))
    }
}

/// One shard of a suite: the cells whose matrix index modulo `n` is `k`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shard {
    /// This shard, from 0 to `n - 1`.
    pub k: usize,
    /// The number of shards.
    pub n: usize,
}

impl Shard {
    /// Parses `K/N` (as given to `--shard`): two whole numbers with `0 <= K < N`.
    pub fn parse(text: &str) -> Result<Shard, MergeError> {
        let bad = |why: &str| MergeError::BadShard(format!("--shard {text}: {why}"));
        let (k, n) = text
            .trim()
            .split_once('/')
            .ok_or_else(|| bad("expected K/N, shard K of N shards (for example 0/4)"))?;
        let number = |s: &str, what: &str| {
            s.trim().parse::<usize>().map_err(|_| {
                bad(&format!(
                    "{what} `{s}` is not a whole number (expected K/N)"
                ))
            })
        };
        let (k, n) = (number(k, "K")?, number(n, "N")?);
        if n == 0 {
            return Err(bad("N must be at least 1"));
        }
        if k >= n {
            return Err(bad(&format!(
                "K must be less than N (shards are numbered from 0 to {})",
                n - 1
            )));
        }
        Ok(Shard { k, n })
    }

    /// Whether the cell at matrix index `index` belongs to this shard.
    pub fn contains(&self, index: usize) -> bool {
        index % self.n == self.k
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

/// Records in `dir/shard.json` the shard a run holds, or removes the file for a run of every
/// cell (`None`).
pub fn record_shard(dir: &Path, shard: Option<Shard>) -> Result<(), ResultsError> {
    let path = dir.join(SHARD_FILE);
    match shard {
        Some(s) => {
            let json = serde_json::to_string(&s).unwrap_or_default() + "\n";
            write_atomic(&path, json.as_bytes())
        }
        None => match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                Err(ResultsError { path, source: e })
            }
            _ => Ok(()),
        },
    }
}

/// The shard recorded in `dir/shard.json`, if any.
pub fn read_shard(dir: &Path) -> Result<Option<Shard>, MergeError> {
    let path = dir.join(SHARD_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(ResultsError { path, source }.into()),
    };
    let s: Shard = serde_json::from_str(&text).map_err(|e| MergeError::BadShardFile {
        path: path.clone(),
        message: e.to_string(),
    })?;
    if s.n == 0 || s.k >= s.n {
        return Err(MergeError::BadShardFile {
            path,
            message: format!("shard {s}: needs 0 <= k < n"),
        });
    }
    Ok(Some(s))
}

/// How to merge.
#[derive(Clone, Debug, Default)]
pub struct MergeOptions {
    /// Overwrite an output directory that already holds results.
    pub force: bool,
}

/// One merged directory.
#[derive(Clone, Debug)]
pub struct MergeSource {
    /// The directory.
    pub dir: PathBuf,
    /// The shard it records, if any.
    pub shard: Option<Shard>,
    /// Records it holds (readable ones).
    pub records: usize,
    /// Records of it the merge kept.
    pub used: usize,
}

/// A cell no merged directory holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MissingCell {
    /// Its position in the suite's matrix.
    pub index: usize,
    /// Its method.
    pub method: String,
    /// Its seed.
    pub seed: u64,
}

impl fmt::Display for MissingCell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} seed {} (cell {})",
            self.method, self.seed, self.index
        )
    }
}

/// What a merge produced.
#[derive(Debug)]
pub struct MergeOutcome {
    /// The output directory.
    pub dir: PathBuf,
    /// The suite's name.
    pub suite: String,
    /// The suite's number of cells.
    pub cells: usize,
    /// Each merged directory, in the order given.
    pub sources: Vec<MergeSource>,
    /// One record per cell found, in matrix order.
    pub records: Vec<CellRecord>,
    /// The summary over seeds.
    pub summary: Summary,
    /// The cells no directory holds.
    pub missing: Vec<MissingCell>,
    /// Records that failed.
    pub failed: usize,
    /// Warnings (unreadable records, records of no cell of the suite, ...).
    pub warnings: Vec<String>,
}

/// A results directory as read.
struct Input {
    dir: PathBuf,
    resolved_text: String,
    loaded: LoadedSuite,
    shard: Option<Shard>,
    records: Vec<CellRecord>,
}

fn read_input(dir: &Path, warnings: &mut Vec<String>) -> Result<Input, MergeError> {
    for file in [RESOLVED_FILE, RUNS_FILE] {
        if !dir.join(file).is_file() {
            return Err(MergeError::NotResults {
                dir: dir.to_path_buf(),
                file,
            });
        }
    }
    let resolved = dir.join(RESOLVED_FILE);
    let resolved_text = std::fs::read_to_string(&resolved).map_err(|source| ResultsError {
        path: resolved.clone(),
        source,
    })?;
    let loaded = crate::suite::parse(&resolved_text, &resolved)?;
    let shard = read_shard(dir)?;
    let (records, skipped) = read_runs(&dir.join(RUNS_FILE))?;
    warnings.extend(skipped);
    Ok(Input {
        dir: dir.to_path_buf(),
        resolved_text,
        loaded,
        shard,
        records,
    })
}

/// The suite as compared between directories: its resolved YAML without provenance.
fn suite_key(suite: &Suite) -> String {
    let mut s = suite.clone();
    s.provenance = None;
    s.to_resolved_yaml()
}

/// Where two suites first differ, for the error message.
fn first_difference(a: &Suite, b: &Suite, key_a: &str, key_b: &str) -> String {
    if a.name != b.name {
        return format!("suite `{}` and suite `{}`", a.name, b.name);
    }
    let (la, lb): (Vec<&str>, Vec<&str>) = (key_a.lines().collect(), key_b.lines().collect());
    for i in 0..la.len().max(lb.len()) {
        let (x, y) = (la.get(i).copied(), lb.get(i).copied());
        if x != y {
            return format!(
                "suite `{}`: their suite.resolved.yaml differ at line {}: `{}` and `{}`",
                a.name,
                i + 1,
                x.unwrap_or("(end)").trim(),
                y.unwrap_or("(end)").trim()
            );
        }
    }
    format!("suite `{}`", a.name)
}

/// Whether two paths name one existing directory.
fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Every file under `root` (following no links), relative to it. Listed before anything is
/// copied, so that copying into a folder under `root` cannot recurse.
fn list_files(root: &Path) -> Result<Vec<PathBuf>, ResultsError> {
    let mut out = Vec::new();
    let mut stack = vec![PathBuf::new()];
    while let Some(rel) = stack.pop() {
        let here = root.join(&rel);
        let io = |source| ResultsError {
            path: here.clone(),
            source,
        };
        let mut entries: Vec<_> = std::fs::read_dir(&here)
            .map_err(io)?
            .collect::<Result<_, _>>()
            .map_err(io)?;
        entries.sort_by_key(|e| e.file_name());
        for e in entries {
            let t = e.file_type().map_err(io)?;
            let r = rel.join(e.file_name());
            if t.is_dir() {
                stack.push(r);
            } else if t.is_file() {
                out.push(r);
            }
        }
    }
    Ok(out)
}

/// The folder of a cell's saved policies (`policies/<method>/seed-<seed>`), from the path of one
/// of them as a record gives it; `None` for a path that is not a plain relative path under
/// `policies/`.
fn policy_cell_dir(policy: &str) -> Option<PathBuf> {
    let p = Path::new(policy);
    let parts: Vec<Component> = p.components().collect();
    let plain = parts.iter().all(|c| matches!(c, Component::Normal(_)));
    if !plain || parts.len() < 3 || parts[0] != Component::Normal(POLICIES_DIR.as_ref()) {
        return None;
    }
    p.parent().map(Path::to_path_buf)
}

/// Copies the `policies/` folders of `inputs` into `out`, in order. A cell's policies come only
/// from the directory whose record of the cell the merge kept.
fn copy_policies(
    inputs: &[Input],
    chosen: &[(CellRecord, usize)],
    out: &Path,
    warnings: &mut Vec<String>,
) -> Result<(), ResultsError> {
    let mut owner: HashMap<PathBuf, usize> = HashMap::new();
    for (r, src) in chosen {
        for p in r.front.iter().filter_map(|m| m.policy.as_deref()) {
            match policy_cell_dir(p) {
                Some(d) => {
                    owner.insert(d, *src);
                }
                None => warnings.push(format!(
                    "{} seed {}: the policy path `{p}` is not under {POLICIES_DIR}/",
                    r.method, r.seed
                )),
            }
        }
    }
    for (i, input) in inputs.iter().enumerate() {
        let src = input.dir.join(POLICIES_DIR);
        if !src.is_dir() || same_dir(&input.dir, out) {
            continue;
        }
        for rel in list_files(&src)? {
            let full = Path::new(POLICIES_DIR).join(&rel);
            let elsewhere = full
                .ancestors()
                .any(|a| owner.get(a).is_some_and(|&o| o != i));
            if elsewhere {
                continue;
            }
            let to = out.join(&full);
            if let Some(parent) = to.parent() {
                std::fs::create_dir_all(parent).map_err(|source| ResultsError {
                    path: parent.to_path_buf(),
                    source,
                })?;
            }
            std::fs::copy(src.join(&rel), &to)
                .map_err(|source| ResultsError { path: to, source })?;
        }
    }
    Ok(())
}

/// One record per cell of `all`, with the index of the input it came from: an ok record beats
/// a failed one, then the later beats the earlier (the rule of `bench run --resume`). Records
/// of no cell are skipped with a warning. With `by_name`, a record whose config hash matches
/// no cell is still taken for the cell of its method and seed (a results directory written by
/// an older mecbench, whose hash covered other fields), with a warning.
fn one_per_cell(
    all: &[Cell],
    suite: &str,
    inputs: &[Input],
    by_name: bool,
    warnings: &mut Vec<String>,
) -> Vec<Option<(CellRecord, usize)>> {
    let index: HashMap<(&str, u64, &str), usize> = all
        .iter()
        .map(|c| ((c.method.name.as_str(), c.seed, c.hash.as_str()), c.index))
        .collect();
    let loose: HashMap<(&str, u64), usize> = all
        .iter()
        .map(|c| ((c.method.name.as_str(), c.seed), c.index))
        .collect();
    // Cells that some record matches exactly: a by-name record never competes with those.
    let exact_cells: std::collections::HashSet<usize> = inputs
        .iter()
        .flat_map(|input| &input.records)
        .filter_map(|r| index.get(&(r.method.as_str(), r.seed, r.config_hash.as_str())))
        .copied()
        .collect();
    let mut stale = 0;
    let mut by_cell: Vec<Option<(CellRecord, usize)>> = vec![None; all.len()];
    for (src, input) in inputs.iter().enumerate() {
        for r in &input.records {
            let exact = index.get(&(r.method.as_str(), r.seed, r.config_hash.as_str()));
            let found = match exact {
                Some(&i) => Some(i),
                None if by_name => {
                    let i = loose
                        .get(&(r.method.as_str(), r.seed))
                        .copied()
                        .filter(|i| !exact_cells.contains(i));
                    stale += usize::from(i.is_some());
                    i
                }
                None => None,
            };
            let Some(i) = found else {
                warnings.push(format!(
                    "{}: skipped the record of {} seed {}: no cell of suite `{}` has its config hash {}",
                    input.dir.join(RUNS_FILE).display(),
                    r.method,
                    r.seed,
                    suite,
                    r.config_hash
                ));
                continue;
            };
            let better = by_cell[i]
                .as_ref()
                .is_none_or(|(old, _)| supersedes(old, r));
            if better {
                by_cell[i] = Some((r.clone(), src));
            }
        }
    }
    if stale > 0 {
        warnings.push(format!(
            "{stale} records carry a config hash that this mecbench does not compute for their \
             cell (results of another version?): they are reported by method and seed"
        ));
    }
    by_cell
}

/// Drops the fronts' hypervolumes and sparsities as recorded (each shard, or a run stopped
/// half way, measured against its own reference point) and measures every front against the
/// one reference point of all `records`.
fn remeasure(suite: &Suite, records: &mut [CellRecord]) {
    for r in records.iter_mut() {
        r.hypervolume = None;
        r.sparsity = None;
        r.reference_point = Vec::new();
    }
    share_reference(suite, records);
}

/// What `bench report DIR` did.
#[derive(Debug)]
pub struct ReportOutcome {
    /// The suite's name.
    pub suite: String,
    /// Cells of the suite.
    pub cells: usize,
    /// The records reported (one per cell that has one).
    pub records: usize,
    /// The figures written.
    pub figures: Vec<String>,
    /// Warnings (unreadable records, records of no cell of the suite).
    pub warnings: Vec<String>,
}

/// Writes the reports of the results directory `dir` again from its `suite.resolved.yaml` and
/// `runs.jsonl`: the tables, the figures and `report.html`. A directory of a run stopped half
/// way reports its finished cells. `runs.jsonl` is read, never rewritten.
pub fn report_dir(dir: &Path) -> Result<ReportOutcome, MergeError> {
    let mut warnings = Vec::new();
    let input = read_input(dir, &mut warnings)?;
    let suite = input.loaded.suite.clone();
    let all = cells(&suite);
    let inputs = [input];
    let mut records: Vec<CellRecord> =
        one_per_cell(&all, &suite.name, &inputs, true, &mut warnings)
            .into_iter()
            .flatten()
            .map(|(r, _)| r)
            .collect();
    remeasure(&suite, &mut records);
    write_reports(dir, &suite, &records)?;
    let mut figures: Vec<String> = std::fs::read_dir(dir.join(FIGURES_DIR))
        .map(|rd| {
            rd.flatten()
                .filter_map(|e| e.file_name().to_str().map(|n| format!("{FIGURES_DIR}/{n}")))
                .filter(|n| n.ends_with(".svg"))
                .collect()
        })
        .unwrap_or_default();
    figures.sort();
    Ok(ReportOutcome {
        suite: suite.name.clone(),
        cells: all.len(),
        records: records.len(),
        figures,
        warnings,
    })
}

/// Joins the results directories `dirs` of one suite (shards, or any partial runs) into `out`:
/// `suite.resolved.yaml` (the first directory's), `runs.jsonl` with one record per cell in
/// matrix order (of two records of a cell, an ok one wins, then the later one), the shared
/// reference point recomputed over every record, the summary and report, and the saved
/// policies. The result is what an unsharded run writes, wall times aside. Cells no directory
/// holds are listed in [`MergeOutcome::missing`]; `out` is written all the same.
pub fn merge(
    dirs: &[PathBuf],
    out: &Path,
    opts: &MergeOptions,
) -> Result<MergeOutcome, MergeError> {
    if dirs.is_empty() {
        return Err(MergeError::NoDirs);
    }
    if out.join(RUNS_FILE).exists() && !opts.force {
        return Err(MergeError::OutExists(out.to_path_buf()));
    }
    let mut warnings = Vec::new();
    let inputs = dirs
        .iter()
        .map(|d| read_input(d, &mut warnings))
        .collect::<Result<Vec<Input>, MergeError>>()?;
    let first = &inputs[0];
    let suite = &first.loaded.suite;
    let key = suite_key(suite);
    for other in &inputs[1..] {
        let k = suite_key(&other.loaded.suite);
        if k != key {
            return Err(MergeError::DifferentSuites {
                first: first.dir.clone(),
                other: other.dir.clone(),
                detail: first_difference(suite, &other.loaded.suite, &key, &k),
            });
        }
    }

    let all = cells(suite);
    let by_cell = one_per_cell(&all, &suite.name, &inputs, false, &mut warnings);
    let missing: Vec<MissingCell> = all
        .iter()
        .filter(|c| by_cell[c.index].is_none())
        .map(|c| MissingCell {
            index: c.index,
            method: c.method.name.clone(),
            seed: c.seed,
        })
        .collect();
    let chosen: Vec<(CellRecord, usize)> = by_cell.into_iter().flatten().collect();
    let sources = inputs
        .iter()
        .enumerate()
        .map(|(i, input)| MergeSource {
            dir: input.dir.clone(),
            shard: input.shard,
            records: input.records.len(),
            used: chosen.iter().filter(|(_, s)| *s == i).count(),
        })
        .collect();

    std::fs::create_dir_all(out).map_err(|source| ResultsError {
        path: out.to_path_buf(),
        source,
    })?;
    copy_policies(&inputs, &chosen, out, &mut warnings)?;
    write_atomic(&out.join(RESOLVED_FILE), first.resolved_text.as_bytes())?;
    record_shard(out, None)?;

    // Each shard measured its fronts against its own reference point: drop those figures and
    // measure every front against the one point of all the records.
    let mut records: Vec<CellRecord> = chosen.into_iter().map(|(r, _)| r).collect();
    remeasure(suite, &mut records);
    write_runs(&out.join(RUNS_FILE), &records)?;
    let summary = write_reports(out, suite, &records)?;
    let failed = records
        .iter()
        .filter(|r| r.status == CellStatus::Failed)
        .count();
    Ok(MergeOutcome {
        dir: out.to_path_buf(),
        suite: suite.name.clone(),
        cells: all.len(),
        sources,
        records,
        summary,
        missing,
        failed,
        warnings,
    })
}

/// Quotes `s` for a POSIX shell: as it is when it is made of safe characters only, else in
/// single quotes.
pub fn sh_quote(s: &str) -> String {
    let safe = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c));
    if safe {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

/// What a Slurm job array of a suite runs.
#[derive(Clone, Debug)]
pub struct SlurmPlan {
    /// The suite's name.
    pub suite_name: String,
    /// The suite's number of cells.
    pub cells: usize,
    /// The suite file the tasks run (best absolute: jobs may start in another folder).
    pub suite_file: PathBuf,
    /// The results folder: shard K goes to `OUT/shard-K`, the merge to `OUT/merged`.
    pub out: PathBuf,
    /// The number of shards (array tasks), at least 1.
    pub shards: usize,
    /// The `bench` binary the tasks run (`$BENCH` overrides it).
    pub bench: PathBuf,
    /// Where the script is written.
    pub script: PathBuf,
}

impl SlurmPlan {
    /// The command line that submits the array and, once every task has ended, the merge.
    pub fn submit_command(&self) -> String {
        let script = sh_quote(&self.script.display().to_string());
        format!(
            "jid=$(sbatch --parsable {script}) && sbatch --dependency=afterany:${{jid%%;*}} --array=0 --job-name=mecbench-{}-merge {script} merge",
            self.suite_name
        )
    }

    /// The job-array script: task K runs `bench run SUITE --out OUT/shard-K --shard K/N
    /// --quiet`; the script run with the argument `merge` (the second, dependent job) runs
    /// `bench merge OUT/shard-* --out OUT/merged --force`.
    pub fn script(&self) -> String {
        let n = self.shards.max(1);
        let q = |p: &Path| sh_quote(&p.display().to_string());
        let out = q(&self.out);
        let name = &self.suite_name;
        format!(
            r#"#!/bin/bash
# mecbench suite `{name}`: {cells} cells as a Slurm job array of {n} shards (written by `bench plan`).
# Array task K runs the cells whose matrix index % {n} == K into {out}/shard-K. A second job,
# started once every task has ended, merges the shards into {out}/merged; it exits 1 and lists
# the cells still missing when a shard did not finish (finish them with
# `bench run --resume --out {out}/merged`).
#
# Submit both jobs:
#   {submit}
#
# Add your site's #SBATCH lines (partition, time, --cpus-per-task, ...) below; `bench run`
# uses every CPU a task is given.
#SBATCH --job-name=mecbench-{name}
#SBATCH --array=0-{last}
#SBATCH --ntasks=1

set -euo pipefail
if [ -z "${{BENCH:-}}" ]; then BENCH={bench}; fi

if [ "${{1:-}}" = merge ]; then
    # The second job: join every shard into one results directory.
    "$BENCH" merge {out}/shard-* --out {out}/merged --force
    exit
fi

"$BENCH" run {suite} --out {out}/shard-$SLURM_ARRAY_TASK_ID --shard $SLURM_ARRAY_TASK_ID/{n} --quiet
"#,
            cells = self.cells,
            submit = self.submit_command(),
            last = n - 1,
            bench = q(&self.bench),
            suite = q(&self.suite_file),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse() {
        assert_eq!(Shard::parse("0/3").ok(), Some(Shard { k: 0, n: 3 }));
        assert_eq!(Shard::parse(" 2/3 ").ok(), Some(Shard { k: 2, n: 3 }));
        for bad in ["3/3", "0/0", "1", "a/3", "-1/3", "1/b", "", "1/2/3"] {
            let e = Shard::parse(bad).err().map(|e| e.to_string());
            assert!(
                e.as_deref().is_some_and(|m| m.starts_with("--shard")),
                "{bad}: {e:?}"
            );
        }
    }

    #[test]
    fn quoting() {
        assert_eq!(sh_quote("/a/b-c.yaml"), "/a/b-c.yaml");
        assert_eq!(sh_quote("a b"), "'a b'");
        assert_eq!(sh_quote("it's"), r"'it'\''s'");
    }

    #[test]
    fn policy_paths() {
        assert_eq!(
            policy_cell_dir("policies/tdl/seed-1/ep-0"),
            Some(PathBuf::from("policies/tdl/seed-1"))
        );
        assert_eq!(policy_cell_dir("policies/../x/ep-0"), None);
        assert_eq!(policy_cell_dir("/policies/tdl/ep-0"), None);
        assert_eq!(policy_cell_dir("other/tdl/ep-0"), None);
    }
}
