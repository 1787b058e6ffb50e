//! Helpers shared by the integration tests: the `bench` binary, its output as text, suite files,
//! runs through the binary and through the library, and results files without their wall
//! times. Each test file uses a few of them.
#![allow(dead_code)]

use mecbench::run::{RunOptions, RunOutcome, Silent};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs the `bench` binary with `args`.
pub fn bench(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(args)
        .output()
        .expect("run bench")
}

/// A finished `bench` command: its exit code and its output as text. Shown, it is its stdout
/// then its stderr, for assertion messages.
pub struct Ran {
    /// The exit code (`None`: killed by a signal).
    pub code: Option<i32>,
    /// Standard output.
    pub out: String,
    /// Standard error.
    pub err: String,
}

impl std::fmt::Display for Ran {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}{}", self.out, self.err)
    }
}

impl From<Output> for Ran {
    fn from(o: Output) -> Ran {
        Ran {
            code: o.status.code(),
            out: text(&o.stdout),
            err: text(&o.stderr),
        }
    }
}

impl Ran {
    /// Asserts that the command exited with `code` and that its stderr holds every one of
    /// `needles`.
    pub fn says_on_stderr(&self, code: i32, needles: &[&str]) -> &Ran {
        assert_eq!(self.code, Some(code), "{self}");
        for n in needles {
            assert!(self.err.contains(n), "no {n:?} on stderr:\n{self}");
        }
        self
    }

    /// Asserts that the command exited with `code` and that its stdout holds every one of
    /// `needles`.
    pub fn says(&self, code: i32, needles: &[&str]) -> &Ran {
        assert_eq!(self.code, Some(code), "{self}");
        for n in needles {
            assert!(self.out.contains(n), "no {n:?} on stdout:\n{self}");
        }
        self
    }
}

/// Runs the `bench` binary with `args`: its exit code and output as text.
pub fn bench_ran(args: &[&str]) -> Ran {
    bench(args).into()
}

/// `bench compare RUN BASE EXTRA...`.
pub fn compare(run: &Path, base: &Path, extra: &[&str]) -> Ran {
    let mut args = vec!["compare", s(run), s(base)];
    args.extend_from_slice(extra);
    bench_ran(&args)
}

/// Output bytes as text.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A path as a `&str` argument.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf8 path")
}

/// Writes `yaml` to `dir/file`; the file.
pub fn write_suite(dir: &Path, file: &str, yaml: &str) -> PathBuf {
    let f = dir.join(file);
    std::fs::write(&f, yaml).expect("write suite");
    f
}

/// A new temporary directory holding `yaml` as `suite.yaml`: the directory (removed when
/// dropped) and the suite file.
pub fn suite_in_tempdir(yaml: &str) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let suite = write_suite(tmp.path(), "suite.yaml", yaml);
    (tmp, suite)
}

/// `bench validate` on `yaml` (in a temporary directory), which must refuse it (exit 2): its
/// stderr.
pub fn validate_refuses(yaml: &str) -> String {
    let (_tmp, suite) = suite_in_tempdir(yaml);
    let o = bench(&["validate", suite.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stdout));
    text(&o.stderr)
}

/// `bench run SUITE --out OUT --quiet EXTRA...`.
pub fn run_into(suite: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["run", s(suite), "--out", s(out), "--quiet"];
    args.extend_from_slice(extra);
    bench(&args)
}

/// Writes the suite `yaml` as `suite.yaml` into a new temporary directory and runs it there
/// (`bench run suite.yaml --out out --quiet EXTRA...`): the directory (removed when dropped),
/// its folder `out` and the run.
pub fn run_in_tempdir(yaml: &str, extra: &[&str]) -> (tempfile::TempDir, PathBuf, Ran) {
    let (tmp, suite) = suite_in_tempdir(yaml);
    let out = tmp.path().join("out");
    let ran = run_into(&suite, &out, extra).into();
    (tmp, out, ran)
}

/// Runs the suite `yaml` through the library into `dir` on `jobs` threads, reporting to no one.
pub fn run_suite(yaml: &str, dir: &Path, jobs: usize) -> RunOutcome {
    mecbench::plugins::linked();
    let loaded = mecbench::suite::parse(yaml, Path::new("suite.yaml")).expect("suite parses");
    let opts = RunOptions {
        out: Some(dir.to_path_buf()),
        jobs: Some(jobs),
        ..Default::default()
    };
    mecbench::run::run_with(&loaded, &opts, &Silent).expect("run")
}

/// The records of `dir/runs.jsonl` with every wall-time field removed (the cell's `wall_s` and
/// `steps_per_s`, each generation's `wall_s`).
pub fn runs_without_wall_time(dir: &Path) -> Vec<serde_json::Value> {
    let t = std::fs::read_to_string(dir.join("runs.jsonl")).expect("runs.jsonl");
    t.lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).expect("json line");
            let o = v.as_object_mut().expect("object");
            o.remove("wall_s");
            o.remove("steps_per_s");
            if let Some(gens) = o.get_mut("generations").and_then(|g| g.as_array_mut()) {
                for g in gens {
                    g.as_object_mut().expect("generation").remove("wall_s");
                }
            }
            v
        })
        .collect()
}

/// `dir/summary.json` without the `steps_per_s` metrics.
pub fn summary_without_speed(dir: &Path) -> serde_json::Value {
    let t = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    let mut v: serde_json::Value = serde_json::from_str(&t).expect("summary json");
    for m in v["methods"].as_array_mut().expect("methods") {
        m["metrics"]
            .as_object_mut()
            .expect("metrics")
            .remove("steps_per_s");
    }
    v
}
