//! `bench run --save-baseline` and `bench compare` end to end, on real runs of the smoke suite.

mod common;

use common::{bench, compare, run_into, s, text, Ran};

use serde_json::Value;
use std::path::{Path, PathBuf};
use tempfile::TempDir;

const SMOKE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/benchmarks/smoke.yaml");

/// A run of the smoke suite in `dir`: (results directory, its baseline file).
fn smoke_run(dir: &Path) -> (PathBuf, PathBuf) {
    let out = dir.join("run");
    let base = dir.join("base.json");
    let o = run_into(Path::new(SMOKE), &out, &["--save-baseline", s(&base)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("baseline written to"));
    (out, base)
}

/// A run of the smoke suite in a new temporary directory: (the directory, removed when
/// dropped; the results directory; its baseline file).
fn smoke() -> (TempDir, PathBuf, PathBuf) {
    let dir = tempfile::tempdir().expect("tempdir");
    let (run, base) = smoke_run(dir.path());
    (dir, run, base)
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("json")
}

/// The baseline with `edit` applied, written to a new file beside it.
fn edited(base: &Path, name: &str, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let mut v = read_json(base);
    edit(&mut v);
    let path = base.with_file_name(name);
    std::fs::write(&path, serde_json::to_string_pretty(&v).expect("json")).expect("write");
    path
}

/// The mean of `metric` of method `i` of a baseline.
fn mean<'a>(v: &'a mut Value, i: usize, metric: &str) -> &'a mut Value {
    &mut v["summary"]["methods"][i]["metrics"][metric]["mean"]
}

/// `bench compare` of `run` against its baseline with the mean of `metric` of method `i`
/// scaled by `factor` (written as `name`), with the flags `extra`.
fn compare_scaled(
    (run, base): (&Path, &Path),
    (name, i, metric, factor): (&str, usize, &str, f64),
    extra: &[&str],
) -> Ran {
    let b = edited(base, name, |v| {
        let m = mean(v, i, metric);
        let x = m.as_f64().expect("a number");
        *m = Value::from(x * factor);
    });
    compare(run, &b, extra)
}

/// An edit of a baseline's JSON.
type Edit = Box<dyn FnOnce(&mut Value)>;

/// The table row of (method, metric) of a compare's report.
fn row<'a>(ran: &'a Ran, method: &str, metric: &str) -> &'a str {
    let start = format!("| {method} | {metric} |");
    ran.out
        .lines()
        .find(|l| l.starts_with(&start))
        .unwrap_or_else(|| panic!("no row {start} in\n{ran}"))
}

/// The verdict (last cell) of the table row of (method, metric).
fn verdict<'a>(ran: &'a Ran, method: &str, metric: &str) -> &'a str {
    row(ran, method, metric)
        .trim_end_matches('|')
        .rsplit('|')
        .next()
        .expect("a cell")
        .trim()
}

#[test]
fn save_baseline_writes_the_run_summary() {
    let (_dir, run, base) = smoke();
    let b = read_json(&base);
    assert_eq!(b["format"], "mecbench-baseline/2");
    assert_eq!(b["suite"], "smoke");
    assert!(
        b["git_commit"].is_string() || b["git_commit"].is_null(),
        "{b}"
    );
    let created = b["created_utc"].as_str().expect("created_utc");
    assert!(created.len() == 16 && created.ends_with('Z'), "{created}");
    assert_eq!(b["summary"], read_json(&run.join("summary.json")));
    // Every greedy method has a one-point front, so a hypervolume.
    for m in b["summary"]["methods"].as_array().expect("methods") {
        assert!(m["metrics"]["hypervolume"]["mean"].is_number(), "{m}");
    }
}

#[test]
fn unchanged_run_passes() {
    let (_dir, run, base) = smoke();
    let c = compare(&run, &base, &[]);
    c.says(
        0,
        &[
            "methods missing from the run: none",
            "methods new in the run: none",
            "result: PASS",
        ],
    );
    for method in ["greedy-tour-sa", "greedy-tour-fcfs"] {
        for metric in ["f1_task_s", "f2_j", "completed", "hypervolume"] {
            assert_eq!(verdict(&c, method, metric), "ok", "{c}");
        }
    }
    assert!(!c.out.contains("| WORSE |"), "{c}");
}

#[test]
fn hypervolume_below_the_baseline_beyond_tolerance_fails() {
    let (_dir, run, base) = smoke();
    // The baseline's hypervolume 10% above the run's: the run is 9.1% worse.
    let c = compare_scaled(
        (&run, &base),
        ("hv-up.json", 0, "hypervolume", 1.1),
        &["--tolerance", "hypervolume=0.05,0"],
    );
    c.says(1, &["result: FAIL"]);
    assert_eq!(verdict(&c, "greedy-tour-sa", "hypervolume"), "WORSE", "{c}");
    let r = row(&c, "greedy-tour-sa", "hypervolume");
    assert!(r.contains("-9.09%") && r.contains("(5%)"), "{r}");
    assert_eq!(verdict(&c, "greedy-tour-fcfs", "hypervolume"), "ok");
    assert_eq!(verdict(&c, "greedy-tour-sa", "f1_task_s"), "ok");
}

#[test]
fn hypervolume_below_the_baseline_within_tolerance_passes() {
    let (_dir, run, base) = smoke();
    let scaled = ("hv-up3.json", 0, "hypervolume", 1.03);
    let tolerance = ["--tolerance", "hypervolume=0.05,0"];
    compare_scaled((&run, &base), scaled, &tolerance).says(0, &[]);
    // The default tolerance (1%) does not cover 3%.
    let c = compare_scaled((&run, &base), scaled, &[]);
    c.says(1, &[]);
    assert_eq!(verdict(&c, "greedy-tour-sa", "hypervolume"), "WORSE");
}

#[test]
fn hypervolume_above_the_baseline_passes_as_better() {
    let (_dir, run, base) = smoke();
    let c = compare_scaled(
        (&run, &base),
        ("hv-down.json", 0, "hypervolume", 1.0 / 1.1),
        &["--tolerance", "hypervolume=0.05,0"],
    );
    c.says(0, &["result: PASS"]);
    assert_eq!(verdict(&c, "greedy-tour-sa", "hypervolume"), "better");
}

#[test]
fn costs_are_better_lower() {
    let (_dir, run, base) = smoke();
    // The baseline's delay 10% below the run's: the run is worse; 10% above: better.
    for (name, factor, code, expected) in [
        ("f1-down.json", 0.9, 1, "WORSE"),
        ("f1-up.json", 1.1, 0, "better"),
    ] {
        let c = compare_scaled((&run, &base), (name, 1, "f1_task_s", factor), &[]);
        c.says(code, &[]);
        assert_eq!(verdict(&c, "greedy-tour-fcfs", "f1_task_s"), expected);
    }
}

#[test]
fn a_baseline_method_missing_from_the_run_fails_unless_lenient() {
    let (_dir, run, base) = smoke();
    let b = edited(&base, "extra.json", |v| {
        let methods = v["summary"]["methods"].as_array_mut().expect("methods");
        let mut extra = methods[0].clone();
        extra["method"] = Value::from("greedy-extra");
        methods.push(extra);
    });
    compare(&run, &b, &[]).says(
        1,
        &[
            "methods missing from the run: `greedy-extra`",
            "result: FAIL",
        ],
    );
    compare(&run, &b, &["--lenient"]).says(0, &["tolerated: --lenient"]);
}

#[test]
fn a_method_new_in_the_run_passes() {
    let (_dir, run, base) = smoke();
    let b = edited(&base, "fewer.json", |v| {
        v["summary"]["methods"]
            .as_array_mut()
            .expect("methods")
            .truncate(1);
    });
    compare(&run, &b, &[]).says(0, &["methods new in the run: `greedy-tour-fcfs`"]);
}

#[test]
fn a_corrupt_baseline_is_bad_input() {
    let (dir, run, base) = smoke();
    let full = std::fs::read_to_string(&base).expect("read");
    let truncated = dir.path().join("truncated.json");
    std::fs::write(&truncated, &full[..full.len() / 2]).expect("write");
    let c = compare(&run, &truncated, &[]);
    c.says_on_stderr(2, &[&format!("{}:", truncated.display()), "not valid JSON"]);
    assert!(c.out.is_empty());

    let cases: [(&str, Edit, &str); 3] = [
        (
            "tag.json",
            Box::new(|v| v["format"] = Value::from("mecbench-baseline/0")),
            "format is \"mecbench-baseline/0\"",
        ),
        (
            "no-summary.json",
            Box::new(|v| {
                v.as_object_mut().expect("object").remove("summary");
            }),
            "missing field `summary`",
        ),
        (
            "no-mean.json",
            Box::new(|v| {
                v["summary"]["methods"][0]["metrics"]["hypervolume"]
                    .as_object_mut()
                    .expect("estimate")
                    .remove("mean");
            }),
            "summary.methods[0].metrics.hypervolume",
        ),
    ];
    for (name, edit, needle) in cases {
        let b = edited(&base, name, edit);
        compare(&run, &b, &[]).says_on_stderr(2, &[name, needle]);
    }

    let nope = dir.path().join("nope.json");
    compare(&run, &nope, &[]).says_on_stderr(2, &["nope.json", "cannot read"]);
}

#[test]
fn a_directory_without_summary_is_bad_input() {
    let (dir, _, base) = smoke();
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).expect("mkdir");
    compare(&empty, &base, &[]).says_on_stderr(2, &["summary.json"]);
}

#[test]
fn bad_tolerance_flags_are_bad_input() {
    let (_dir, run, base) = smoke();
    for (flag, needle) in [
        ("hypervolume", "METRIC=REL,ABS"),
        ("hypervolume=0.05", "METRIC=REL,ABS"),
        ("hypervolume=five,0", "REL \"five\""),
        ("hypervolumes=0.05,0", "unknown metric `hypervolumes`"),
    ] {
        let c = compare(&run, &base, &["--tolerance", flag]);
        c.says_on_stderr(2, &["--tolerance", needle]);
    }
}

#[test]
fn save_baseline_into_a_missing_folder_is_bad_input_before_running() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("run");
    let base = dir.path().join("no-such-folder").join("base.json");
    let o = run_into(Path::new(SMOKE), &out, &["--save-baseline", s(&base)]);
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--save-baseline") && err.contains("no-such-folder"),
        "{err}"
    );
    assert!(!out.exists());
}

/// A hand-built pair: a results directory (`summary.json`, and `suite.resolved.yaml` whose
/// provenance says the tree was edited, or no such file) and a baseline file (`git_dirty` as
/// given, or absent as in files older than the field).
fn hand_built(
    dir: &Path,
    run_dirty: Option<bool>,
    baseline_dirty: Option<Option<bool>>,
) -> (PathBuf, PathBuf) {
    let run = dir.join("run");
    std::fs::create_dir(&run).expect("mkdir");
    let est = |mean: f64| serde_json::json!({"mean": mean, "ci95": null, "n": 2});
    let summary = |f1: f64, hv: f64| {
        serde_json::json!({"format": 1, "suite": "hand", "methods": [
            {"method": "sa|x", "seeds_ok": 2, "seeds_failed": 0,
             "metrics": {"f1_task_s": est(f1), "f2_j": est(200.0)}},
            {"method": "fcfs", "seeds_ok": 2, "seeds_failed": 0,
             "metrics": {"f1_task_s": est(500.0), "hypervolume": est(hv)}},
        ]})
    };
    std::fs::write(run.join("summary.json"), summary(420.0, 30.0).to_string()).expect("write");
    if let Some(d) = run_dirty {
        std::fs::write(
            run.join("suite.resolved.yaml"),
            format!(
                "name: hand\nprovenance:\n  git_commit: abc123\n  git_dirty: {d}\n  host: h\n  \
                 mecbench_version: 0.1.0\n  started_utc: 20261216T000000Z\n"
            ),
        )
        .expect("write");
    }
    let mut b = serde_json::json!({
        "format": "mecbench-baseline/1", "suite": "hand", "git_commit": "def456",
        "created_utc": "20261216T120000Z", "summary": summary(400.0, 25.0),
    });
    if let Some(d) = baseline_dirty {
        b["git_dirty"] = serde_json::json!(d);
    }
    let base = dir.join("base.json");
    std::fs::write(&base, serde_json::to_string_pretty(&b).expect("json")).expect("write");
    (run, base)
}

#[test]
fn summary_file_gets_the_markdown_appended() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (run, base) = hand_built(dir.path(), Some(false), Some(Some(true)));
    let file = dir.path().join("step-summary.md");
    std::fs::write(&file, "# earlier step\n").expect("write");
    let c = compare(&run, &base, &["--summary", s(&file)]);
    // f1 of `sa|x` 420 against 400: 5% worse, beyond 1%; fcfs's hypervolume 30 against 25
    // (+20%) is better.
    c.says(
        1,
        &[
            // The terminal report is today's, with the warning under the files.
            "(commit def456, created 20261216T120000Z)\nwarning: the baseline was made from a \
             tree with changes not committed (on commit def456)",
            "| sa\\|x | f1_task_s | lower | 400 | 420 | +20 | +5.00% | ±4 (1%) | WORSE |",
        ],
    );
    let expected = [
        "# earlier step".to_string(),
        "### bench compare hand: FAIL".into(),
        "".into(),
        "4 of 4 rows checked: 1 WORSE, 1 better".into(),
        "".into(),
        format!(
            "- run: `{}` (commit `abc123`)",
            run.join("summary.json").display()
        ),
        format!(
            "- baseline: `{}` (commit `def456`, changes not committed, created 20261216T120000Z)",
            base.display()
        ),
        "- **warning**: the baseline was made from a tree with changes not committed (on \
         commit def456): its numbers may come from no commit; remake it from a clean tree"
            .into(),
        "".into(),
        "| status | method | metric | baseline | run | change | tolerance |".into(),
        "|---|---|---|---:|---:|---:|---:|".into(),
        "| **WORSE** | sa\\|x | f1_task_s | 400 | 420 | +20 (+5.00%) | ±4 (1%) |".into(),
        "| ok | sa\\|x | f2_j | 200 | 200 | 0 (0%) | ±2 (1%) |".into(),
        "| ok | fcfs | f1_task_s | 500 | 500 | 0 (0%) | ±5 (1%) |".into(),
        "| better | fcfs | hypervolume | 25 | 30 | +5 (+20.00%) | ±0.25 (1%) |".into(),
        "".into(),
        "- methods missing from the run: none".into(),
        "- methods new in the run: none".into(),
        "".into(),
    ];
    let written = std::fs::read_to_string(&file).expect("read");
    assert_eq!(written.lines().collect::<Vec<_>>(), expected, "{written}");
    // A second compare appends again.
    let c = compare(
        &run,
        &base,
        &["--summary", s(&file), "--format", "markdown"],
    );
    c.says(1, &[]);
    let md = c.out;
    assert_eq!(
        md.lines().collect::<Vec<_>>(),
        expected[1..expected.len() - 1]
    );
    let twice = std::fs::read_to_string(&file).expect("read");
    assert_eq!(twice, format!("{written}{md}\n"));
}

#[test]
fn a_run_from_an_edited_tree_is_warned_of_and_old_files_read_as_unknown() {
    let dir = tempfile::tempdir().expect("tempdir");
    // The run's tree was edited; the baseline has no `git_dirty` (an older file).
    let (run, base) = hand_built(dir.path(), Some(true), None);
    let c = compare(&run, &base, &["--tolerance", "f1_task_s=0.1,0"]);
    c.says(0, &[]);
    let warnings: Vec<&str> = c
        .out
        .lines()
        .filter(|l| l.starts_with("warning:"))
        .collect();
    assert_eq!(
        warnings,
        ["warning: the run came from a tree with changes not committed (on commit abc123)"]
    );
    // No suite.resolved.yaml at all, and a clean baseline: nothing to warn of.
    let dir = tempfile::tempdir().expect("tempdir");
    let (run, base) = hand_built(dir.path(), None, Some(Some(false)));
    let c = compare(&run, &base, &["--tolerance", "f1_task_s=0.1,0"]);
    c.says(0, &[]);
    assert!(!c.out.contains("warning"), "{c}");
    let c = compare(&run, &base, &["--format", "markdown"]);
    assert!(c.out.contains("(commit unknown)"), "{c}");
}

#[test]
fn a_summary_file_in_a_missing_folder_is_bad_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (run, base) = hand_built(dir.path(), None, None);
    let file = dir.path().join("nope").join("s.md");
    let c = compare(&run, &base, &["--summary", s(&file)]);
    c.says_on_stderr(2, &["--summary", "nope"]);
    assert!(c.out.is_empty());
}

#[test]
fn a_baseline_records_whether_the_tree_was_edited() {
    let (_dir, run, base) = smoke();
    let b = read_json(&base);
    let resolved = std::fs::read_to_string(run.join("suite.resolved.yaml")).expect("read");
    let y: serde_yaml::Value = serde_yaml::from_str(&resolved).expect("yaml");
    let p = &y["provenance"];
    // The same answer in both files: true or false where git runs, null where it does not.
    assert_eq!(p["git_dirty"].as_bool(), b["git_dirty"].as_bool(), "{b}");
    assert_eq!(p["git_commit"].as_str(), b["git_commit"].as_str(), "{b}");
    assert!(
        b["git_dirty"].is_boolean() || b["git_dirty"].is_null(),
        "{b}"
    );
}

#[test]
fn report_save_baseline_writes_the_same_baseline_again() {
    // A finished run's baseline written again by `bench report DIR --save-baseline`: the same
    // summary (per-seed values included), format 2, and the run's arithmetic.
    let (dir, run, base) = smoke();
    let again = dir.path().join("again.json");
    let o = bench(&["report", s(&run), "--save-baseline", s(&again)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let (a, b) = (read_json(&base), read_json(&again));
    assert_eq!(b["format"], "mecbench-baseline/2");
    assert_eq!(a["summary"], b["summary"]);
    assert_eq!(a["arithmetic"], b["arithmetic"]);
    assert!(b["arithmetic"]["libtorch_version"].is_string(), "{b}");
    let seeds = &b["summary"]["methods"][0]["per_seed"]["f1_task_s"];
    assert_eq!(seeds.as_array().map(Vec::len), Some(2), "{b}");
    assert_eq!(b["summary"]["methods"][0]["learned"], false);
}
