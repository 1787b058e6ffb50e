//! Bad input never destroys results (issue 11): what `bench run` refuses to write into, what
//! `--resume` keeps, the lock of a results directory, and a run that cannot write.

mod common;

use common::{bench, run_into, runs_without_wall_time, s, text, write_suite};
use mecbench::results::{CellRecord, ResultsError, RunsWriter};
use mecbench::run::{
    run_writing, OpenRecordWriter, RecordWriter, Reporter, RunError, RunOptions, Silent,
};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const TINY: &str = "name: tiny\nseeds: [1, 2]\nenv: {gds: 4, slots: 30}\nframework: {eval_episodes: 1}\nmethods:\n  - {name: tour-sa, learner: {kind: greedy, trajectory: {kind: tour}}, scheduler: {kind: sa}}\n  - {name: circle-fcfs, learner: {kind: greedy, trajectory: {kind: circle}}, scheduler: {kind: fcfs}}\n";

fn code(o: &Output) -> i32 {
    o.status.code().unwrap_or(-1)
}

/// Exit 2 and one line on stderr holding every needle; the stderr.
fn bad_input(o: &Output, needles: &[&str]) -> String {
    let e = text(&o.stderr);
    assert_eq!(code(o), 2, "stderr: {e}");
    assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
    for n in needles {
        assert!(e.contains(n), "`{n}` missing from: {e}");
    }
    e
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Every file under `dir` with its content, sorted.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read_dir").flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push((p.clone(), std::fs::read(&p).expect("read")));
            }
        }
    }
    out.sort();
    out
}

/// `bench ARGS` with `vars` set, in the folder `cwd`.
fn bench_in(cwd: &Path, vars: &[(&str, &str)], args: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_bench"));
    c.args(args).current_dir(cwd);
    for (k, v) in vars {
        c.env(k, v);
    }
    c.output().expect("run bench")
}

/// A record writer that appends `left` records to `runs.jsonl`, then fails every append as a
/// full disk does.
struct FullDiskAfter(usize);

struct FullDisk {
    inner: RunsWriter,
    path: PathBuf,
    left: usize,
}

impl RecordWriter for FullDisk {
    fn append(&mut self, record: &CellRecord) -> Result<(), ResultsError> {
        if self.left == 0 {
            // ENOSPC.
            return Err(ResultsError {
                path: self.path.clone(),
                source: std::io::Error::from_raw_os_error(28),
            });
        }
        self.left -= 1;
        self.inner.append(record)
    }
}

impl OpenRecordWriter for FullDiskAfter {
    fn open(&self, runs: &Path) -> Result<Box<dyn RecordWriter>, ResultsError> {
        Ok(Box::new(FullDisk {
            inner: RunsWriter::open(runs)?,
            path: runs.to_path_buf(),
            left: self.0,
        }))
    }
}

/// A reporter that keeps the warnings it is told.
#[derive(Default)]
struct Warned(std::sync::Mutex<Vec<String>>);

impl Reporter for Warned {
    fn warning(&self, message: &str) {
        self.0.lock().expect("lock").push(message.to_string());
    }
}

/// Runs the suite file `suite` into `dir` on one thread (`resume`: `--resume`) through a writer
/// whose disk is full after `appends` records, telling `reporter`; the run's error.
fn run_to_full_disk_telling(
    suite: &Path,
    dir: &Path,
    (resume, appends): (bool, usize),
    reporter: &dyn Reporter,
) -> RunError {
    mecbench::plugins::linked();
    let loaded = mecbench::suite::load(suite).expect("suite loads");
    let opts = RunOptions {
        out: Some(dir.to_path_buf()),
        jobs: Some(1),
        resume,
        ..Default::default()
    };
    run_writing(&loaded, &opts, reporter, &FullDiskAfter(appends)).expect_err("the disk is full")
}

/// [`run_to_full_disk_telling`] a reporter that keeps the warnings: the error and the warnings.
fn run_to_full_disk_warned(
    suite: &Path,
    dir: &Path,
    resume: bool,
    appends: usize,
) -> (RunError, Vec<String>) {
    let warned = Warned::default();
    let e = run_to_full_disk_telling(suite, dir, (resume, appends), &warned);
    (e, warned.0.into_inner().expect("lock"))
}

/// [`run_to_full_disk_telling`] no one: the error.
fn run_to_full_disk(suite: &Path, dir: &Path, resume: bool, appends: usize) -> RunError {
    run_to_full_disk_telling(suite, dir, (resume, appends), &Silent)
}

/// A run that must succeed (exit 0): its stdout and stderr as text.
fn ok(o: &Output) -> (String, String) {
    let err = text(&o.stderr);
    assert_eq!(code(o), 0, "{err}");
    (text(&o.stdout), err)
}

/// `bench run --resume --out DIR --quiet`, which must succeed: its stdout and stderr.
fn resume(d: &Path) -> (String, String) {
    ok(&bench(&["run", "--resume", "--out", s(d), "--quiet"]))
}

/// A temporary folder holding `TINY` as `a.yaml`, run once into its folder `d`: (the folder,
/// removed when dropped; `a.yaml`; `d`).
fn tiny_run() -> (tempfile::TempDir, PathBuf, PathBuf) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = write_suite(tmp.path(), "a.yaml", TINY);
    let d = tmp.path().join("d");
    assert_eq!(code(&run_into(&a, &d, &[])), 0);
    (tmp, a, d)
}

#[test]
fn a_second_suite_into_a_results_directory_is_refused_unless_forced() {
    let (tmp, a, d) = tiny_run();
    let b = write_suite(
        tmp.path(),
        "b.yaml",
        &TINY.replace("name: tiny", "name: other"),
    );
    let before = snapshot(&d);
    for suite in [&a, &b] {
        let o = run_into(suite, &d, &[]);
        bad_input(
            &o,
            &[
                "already holds results of suite `tiny`",
                "--resume",
                "--force",
            ],
        );
        assert_eq!(snapshot(&d), before, "a refused run writes nothing");
    }
    // What --force replaces goes first: a policy of the old results (a method since removed)
    // does not stay beside the new ones.
    let stale = d.join("policies/gone/seed-1/ep-0");
    std::fs::create_dir_all(&stale).expect("mkdir");
    std::fs::write(stale.join("model.ot"), "old").expect("write");
    ok(&run_into(&b, &d, &["--force"]));
    assert!(read(&d.join("suite.resolved.yaml")).starts_with("name: other\n"));
    assert!(!d.join("policies").exists(), "greedy cells save no policy");
    let (records, _) = mecbench::results::read_runs(&d.join("runs.jsonl")).expect("reads");
    assert_eq!(records.len(), 4);
}

#[test]
fn a_folder_of_the_users_own_files_is_never_written() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = write_suite(tmp.path(), "a.yaml", TINY);
    let mine = tmp.path().join("mine");
    std::fs::create_dir_all(mine.join("figures")).expect("mkdir");
    std::fs::write(mine.join("report.md"), "my notes\n").expect("write");
    std::fs::write(mine.join("figures/plot.svg"), "<svg/>").expect("write");
    let before = snapshot(&mine);
    for extra in [
        &[][..],
        &["--force"],
        &["--resume"],
        &["--resume", "--force"],
    ] {
        let o = run_into(&a, &mine, extra);
        bad_input(
            &o,
            &[
                "is not empty (figures, report.md)",
                "not a mecbench results directory",
            ],
        );
        assert_eq!(snapshot(&mine), before, "{extra:?}");
        assert!(!mine.join(".bench.lock").exists());
    }
    // An empty folder is fine.
    let empty = tmp.path().join("empty");
    std::fs::create_dir(&empty).expect("mkdir");
    assert_eq!(code(&run_into(&a, &empty, &[])), 0);
}

#[test]
fn resume_after_the_suite_was_edited_is_refused_naming_what_changed() {
    let (tmp, _, d) = tiny_run();
    let edited = TINY
        .replace("seeds: [1, 2]", "seeds: [1, 3]")
        .replace("slots: 30", "slots: 20")
        .replace("circle-fcfs", "circle-sjf")
        .replace("scheduler: {kind: fcfs}", "scheduler: {kind: sjf}");
    let b = write_suite(tmp.path(), "b.yaml", &edited);
    let before = snapshot(&d);
    let o = run_into(&b, &d, &["--resume"]);
    bad_input(
        &o,
        &[
            "holds the results of another suite",
            "methods removed: circle-fcfs",
            "methods added: circle-sjf",
            "seeds removed: 2",
            "seeds added: 3",
            "changed: env.slots",
            "--force",
        ],
    );
    assert_eq!(snapshot(&d), before, "a refused resume writes nothing");
    // The directory's own suite resumes as before.
    let (out, _) = resume(&d);
    assert!(out.contains("0 cells run, 4 kept from before"), "{out}");

    // --force runs the edited suite there: its suite.resolved.yaml is the new one, and the old
    // records (no cell of the new suite: env.slots changed) are kept aside, not deleted.
    let old_runs = read(&d.join("runs.jsonl"));
    let (_, e) = ok(&run_into(&b, &d, &["--resume", "--force"]));
    assert!(e.contains("--force: the suite differs"), "{e}");
    assert!(e.contains("4 records match no cell of suite `tiny`"), "{e}");
    let resolved = read(&d.join("suite.resolved.yaml"));
    assert!(resolved.contains("seeds:\n- 1\n- 3\n"), "{resolved}");
    assert_eq!(read(&d.join("runs.aside.jsonl")), old_runs);
}

#[test]
fn records_of_another_suite_are_kept_aside_with_a_warning() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = write_suite(tmp.path(), "a.yaml", TINY);
    let b = write_suite(
        tmp.path(),
        "b.yaml",
        &TINY
            .replace("name: tiny", "name: other")
            .replace("slots: 30", "slots: 25"),
    );
    let (d, e) = (tmp.path().join("d"), tmp.path().join("e"));
    assert_eq!(code(&run_into(&a, &d, &[])), 0);
    assert_eq!(code(&run_into(&b, &e, &[])), 0);
    let expect = runs_without_wall_time(&d);
    let foreign = read(&e.join("runs.jsonl"));
    let mut runs = read(&d.join("runs.jsonl"));
    runs.push_str("{\"not a record\"\n");
    runs.push_str(&foreign);
    std::fs::write(d.join("runs.jsonl"), runs).expect("write");

    let (_, err) = resume(&d);
    assert!(
        err.contains("4 records match no cell of suite `tiny`") && err.contains("runs.aside.jsonl"),
        "{err}"
    );
    assert!(err.contains("1 unreadable lines kept aside"), "{err}");
    assert_eq!(runs_without_wall_time(&d), expect);
    // Unreadable lines first, then the records of no cell.
    assert_eq!(
        read(&d.join("runs.aside.jsonl")),
        format!("{{\"not a record\"\n{foreign}")
    );
}

#[test]
fn a_torn_last_line_is_cut_off_before_anything_is_appended() {
    let (_tmp, a, d) = tiny_run();
    // A run stopped after two cells, the third cut off mid-write.
    let lines: Vec<String> = read(&d.join("runs.jsonl"))
        .lines()
        .map(String::from)
        .collect();
    let torn = &lines[2][..40];
    std::fs::write(
        d.join("runs.jsonl"),
        format!("{}\n{torn}", lines[..2].join("\n")),
    )
    .expect("write");
    // Resumed, then stopped again right after its first record (as by a full disk).
    let (e, warnings) = run_to_full_disk_warned(&a, &d, true, 1);
    assert!(!e.is_bad_input(), "{e}");
    // The run failed, yet its warning (the torn line set aside) was said, and is in the
    // results folder.
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(warnings[0].contains("runs.aside.jsonl"), "{warnings:?}");
    assert_eq!(read(&d.join("warnings.txt")), format!("{}\n", warnings[0]));
    // The torn line was cut off first: the fresh record is a line of its own.
    let (records, skipped) = mecbench::results::read_runs(&d.join("runs.jsonl")).expect("reads");
    assert!(skipped.is_empty(), "{skipped:?}");
    assert_eq!(records.len(), 3);
    assert_eq!(read(&d.join("runs.aside.jsonl")), format!("{torn}\n"));
    // A last line that is a whole record without its newline is kept, completed.
    let full = read(&d.join("runs.jsonl"));
    std::fs::write(d.join("runs.jsonl"), full.trim_end()).expect("write");
    let (out, _) = resume(&d);
    assert!(out.contains("1 cells run, 3 kept from before"), "{out}");
}

#[test]
fn a_locked_directory_is_refused_and_a_stale_lock_taken_over() {
    let (_tmp, a, d) = tiny_run();
    assert!(
        !d.join(".bench.lock").exists(),
        "the lock goes with the run"
    );
    let mut holder = Command::new("sleep").arg("30").spawn().expect("sleep");
    let pid = holder.id();
    std::fs::write(d.join(".bench.lock"), format!("{pid}\n")).expect("lock");
    let before = snapshot(&d);
    for extra in [&["--resume"][..], &["--force"]] {
        let o = run_into(&a, &d, extra);
        bad_input(
            &o,
            &["in use by another bench run", &format!("(pid {pid};")],
        );
        assert_eq!(snapshot(&d), before);
    }
    holder.kill().expect("kill");
    holder.wait().expect("wait");
    // Its process is gone: the lock is stale, taken over with a warning.
    let (_, e) = ok(&run_into(&a, &d, &["--resume"]));
    assert!(
        e.contains("took over the lock") && e.contains(&format!("pid {pid}")),
        "{e}"
    );
    assert!(!d.join(".bench.lock").exists());
}

#[test]
fn bad_out_paths_and_names_exit_2_with_one_message_before_anything_runs() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = write_suite(tmp.path(), "a.yaml", TINY);
    let file = tmp.path().join("file");
    std::fs::write(&file, "x").expect("write");
    let e = bad_input(&run_into(&a, &file, &[]), &["--out", "is not a directory"]);
    assert!(!e.contains("os error"), "{e}");
    assert_eq!(read(&file), "x");
    let e = bad_input(
        &run_into(&a, Path::new("/proc/mecbench-x"), &[]),
        &["/proc/mecbench-x", "os error"],
    );
    assert_eq!(e.matches("os error").count(), 1, "said once: {e}");
    bad_input(&bench(&["run", "--resume", "--quiet"]), &["--out DIR"]);
    // A read-only folder (when the tests do not run as root, who may write anyway).
    let ro = tmp.path().join("ro");
    std::fs::create_dir(&ro).expect("mkdir");
    let mut perm = std::fs::metadata(&ro).expect("meta").permissions();
    perm.set_readonly(true);
    std::fs::set_permissions(&ro, perm.clone()).expect("chmod");
    if std::fs::write(ro.join("probe"), "x").is_err() {
        bad_input(&run_into(&a, &ro.join("out"), &[]), &["Permission denied"]);
        bad_input(&run_into(&a, &ro, &[]), &["Permission denied"]);
    }
    #[allow(clippy::permissions_set_readonly_false)]
    perm.set_readonly(false);
    std::fs::set_permissions(&ro, perm).expect("chmod");

    // Names that are not one path component: refused at validation, nothing written anywhere
    // (the default results folder is results/<name>/<timestamp> under the current folder).
    let work = tmp.path().join("work");
    std::fs::create_dir(&work).expect("mkdir");
    let long = format!("name: {}\n", "a".repeat(300));
    for (name_line, needle) in [
        ("name: ..\n", "`..` is not a name"),
        ("name: .\n", "`.` is not a name"),
        (
            long.as_str(),
            "is 300 bytes long; a name is at most 238 bytes",
        ),
    ] {
        let f = write_suite(&work, "n.yaml", &TINY.replace("name: tiny\n", name_line));
        let o = bench_in(&work, &[], &["run", s(&f), "--quiet"]);
        bad_input(&o, &["key `name`", needle]);
        let o = bench_in(&work, &[], &["validate", s(&f)]);
        assert_eq!(code(&o), 2, "{}", text(&o.stderr));
        std::fs::remove_file(&f).expect("rm");
        let left: Vec<_> = std::fs::read_dir(&work).expect("ls").flatten().collect();
        assert!(left.is_empty(), "{name_line}: wrote {left:?}");
    }
}

#[test]
fn the_first_failed_write_stops_the_run_and_leaves_no_temporary_file() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let yaml = TINY.replace("seeds: [1, 2]", "seeds: [1, 2, 3, 4, 5, 6]");
    let a = write_suite(tmp.path(), "a.yaml", &yaml);
    let d = tmp.path().join("d");
    let e = run_to_full_disk(&a, &d, false, 2);
    // A failed run, not bad input (exit 1), said in one line, its cause once.
    assert!(!e.is_bad_input(), "{e}");
    let e = e.to_string();
    assert_eq!(e.trim().lines().count(), 1, "{e}");
    assert_eq!(
        e.matches("No space left on device (os error 28)").count(),
        1,
        "said once: {e}"
    );
    assert!(
        e.contains(&format!("{}: ", d.join("runs.jsonl").display())),
        "{e}"
    );
    // The two finished cells are kept; the third could not be written and no fourth started
    // (nothing else was written: no report).
    let (records, _) = mecbench::results::read_runs(&d.join("runs.jsonl")).expect("reads");
    assert_eq!(records.len(), 2);
    let names: Vec<String> = snapshot(&d)
        .into_iter()
        .map(|(p, _)| p.strip_prefix(&d).expect("under d").display().to_string())
        .collect();
    assert_eq!(names, vec!["runs.jsonl", "suite.resolved.yaml"]);
    // Resumed without the fault, it runs the rest.
    let (out, _) = resume(&d);
    assert!(out.contains("10 cells run, 2 kept from before"), "{out}");
}

#[test]
fn an_atomic_write_that_fails_leaves_no_temporary_file() {
    let tmp = tempfile::tempdir().expect("tempdir");
    // The target is a folder that is not empty: the final rename fails.
    let target = tmp.path().join("report.html");
    std::fs::create_dir(&target).expect("mkdir");
    std::fs::write(target.join("x"), "x").expect("write");
    let e = mecbench::results::write_atomic(&target, b"<html/>").expect_err("fails");
    assert!(
        e.to_string().starts_with(&target.display().to_string()),
        "{e}"
    );
    let left: Vec<String> = std::fs::read_dir(tmp.path())
        .expect("ls")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(left, vec!["report.html"]);
}

#[test]
fn report_and_merge_respect_the_lock_and_never_write_a_foreign_folder() {
    let (tmp, _, d) = tiny_run();
    let mine = tmp.path().join("mine");
    std::fs::create_dir(&mine).expect("mkdir");
    std::fs::write(mine.join("report.md"), "my notes\n").expect("write");
    for force in [&[][..], &["--force"]] {
        let mut args = vec!["merge", s(&d), "--out", s(&mine)];
        args.extend_from_slice(force);
        bad_input(&bench(&args), &["not a mecbench results directory"]);
        assert_eq!(read(&mine.join("report.md")), "my notes\n");
    }
    let mut holder = Command::new("sleep").arg("30").spawn().expect("sleep");
    let pid = holder.id();
    std::fs::write(d.join(".bench.lock"), format!("{pid}\n")).expect("lock");
    let before = snapshot(&d);
    bad_input(
        &bench(&["report", s(&d)]),
        &["in use by another bench run", &format!("(pid {pid};")],
    );
    let o = bench(&["merge", s(&d), "--out", s(&d), "--force"]);
    bad_input(&o, &["in use by another bench run"]);
    assert_eq!(snapshot(&d), before);
    holder.kill().expect("kill");
    holder.wait().expect("wait");
    assert_eq!(code(&bench(&["report", s(&d)])), 0);
    assert!(!d.join(".bench.lock").exists());
}
