//! Bad input: every case gets one clear message naming the file, line and key, exit code 2, and
//! nothing is written.

mod common;

use common::{bench, s, text, write_suite};

use std::path::Path;

struct Outcome {
    code: i32,
    stderr: String,
}

/// Runs `bench run <file> --out <dir>/out` on `yaml` and checks that nothing was written.
fn run_bad(yaml: &str) -> Outcome {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("suite.yaml");
    std::fs::write(&file, yaml).expect("write suite");
    let out_dir = dir.path().join("out");
    let o = bench(&["run", s(&file), "--out", s(&out_dir), "--quiet"]);
    assert!(!out_dir.exists(), "bad input must write nothing");
    Outcome {
        code: o.status.code().unwrap_or(-1),
        stderr: text(&o.stderr),
    }
}

fn expect_error(yaml: &str, needles: &[&str]) {
    let o = run_bad(yaml);
    assert_eq!(o.code, 2, "exit code for\n{yaml}\nstderr: {}", o.stderr);
    // One message, one line.
    assert_eq!(o.stderr.trim().lines().count(), 1, "one line: {}", o.stderr);
    for n in needles {
        assert!(o.stderr.contains(n), "`{n}` missing from: {}", o.stderr);
    }
}

const METHOD: &str = "methods:\n  - {name: a, learner: {kind: greedy}, scheduler: {kind: fcfs}}\n";

#[test]
fn yaml_syntax_error() {
    // `slots` is indented less than `gds`: not valid YAML.
    let yaml = format!("name: t\nseeds: [1]\nenv:\n  gds: 4\n slots: 10\n{METHOD}");
    expect_error(&yaml, &["suite.yaml:5:", "error:"]);
}

#[test]
fn unknown_plugin_kind_lists_the_known_ones() {
    let yaml = "name: t\nseeds: [1]\nmethods:\n  - name: a\n    learner: {kind: greedy}\n    scheduler: {kind: edf}\n";
    expect_error(
        yaml,
        &[
            "suite.yaml:6:",
            "methods[0].scheduler",
            "edf",
            "fcfs",
            "priority",
            "sa",
            "sjf",
            "random",
        ],
    );
}

#[test]
fn unknown_field() {
    let yaml = format!("name: t\nseeds: [1]\nenv: {{gds: 4, slotz: 10}}\n{METHOD}");
    expect_error(&yaml, &["suite.yaml:3:", "slotz", "env"]);
}

#[test]
fn unknown_field_inside_a_plugin() {
    let yaml = "name: t\nseeds: [1]\nmethods:\n  - name: a\n    learner: {kind: greedy}\n    scheduler:\n      kind: sa\n      coolng: 0.9\n";
    expect_error(yaml, &["suite.yaml:", "methods[0].scheduler", "coolng"]);
}

#[test]
fn wrong_type() {
    let yaml = format!("name: t\nseeds: [1]\nenv:\n  gds: ten\n{METHOD}");
    expect_error(&yaml, &["suite.yaml:4:", "env.gds", "invalid type"]);
}

#[test]
fn probability_out_of_range() {
    let yaml = format!("name: t\nseeds: [1]\nenv:\n  arrival_prob: 1.5\n{METHOD}");
    expect_error(
        &yaml,
        &["suite.yaml:4:", "env.arrival_prob", "probability", "1.5"],
    );
}

#[test]
fn zero_gds() {
    let yaml = format!("name: t\nseeds: [1]\nenv:\n  slots: 10\n  gds: 0\n{METHOD}");
    expect_error(&yaml, &["suite.yaml:5:", "env.gds", "at least 1"]);
}

#[test]
fn no_seeds() {
    let yaml = format!("name: t\nseeds: []\n{METHOD}");
    expect_error(&yaml, &["suite.yaml:2:", "seeds", "at least one seed"]);
}

#[test]
fn negative_slot_length() {
    let yaml = format!("name: t\nseeds: [1]\nenv: {{slot_s: -1}}\n{METHOD}");
    expect_error(&yaml, &["suite.yaml:3:", "env.slot_s", "> 0", "-1"]);
}

#[test]
fn out_of_range_plugin_parameter() {
    let yaml = "name: t\nseeds: [1]\nmethods:\n  - name: a\n    learner: {kind: greedy}\n    scheduler: {kind: sa, cooling: 1.5}\n";
    expect_error(
        yaml,
        &["suite.yaml:6:", "methods[0].scheduler", "cooling", "1.5"],
    );
}

#[test]
fn duplicate_method_names() {
    let yaml = "name: t\nseeds: [1]\nmethods:\n  - {name: a, learner: {kind: greedy}, scheduler: {kind: fcfs}}\n  - {name: a, learner: {kind: greedy}, scheduler: {kind: sjf}}\n";
    expect_error(yaml, &["suite.yaml:5:", "methods[1].name", "used twice"]);
}

#[test]
fn missing_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out_dir = dir.path().join("out");
    let missing = dir.path().join("nope.yaml");
    let o = bench(&["run", s(&missing), "--out", s(&out_dir)]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("nope.yaml") && stderr.contains("cannot read"),
        "{stderr}"
    );
    assert!(!out_dir.exists());
    assert!(!Path::new(&out_dir).exists());
}

#[test]
fn validate_reports_the_same_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    let yaml = format!("name: t\nseeds: [1]\nenv: {{arrival_prob: 2}}\n{METHOD}");
    let file = write_suite(dir.path(), "s.yaml", &yaml);
    let o = bench(&["validate", s(&file)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("s.yaml:3:"));
}

#[test]
fn an_unknown_backend_names_the_choices() {
    let yaml = "name: t\nseeds: [1]\nmethods:\n  - name: a\n    learner: {kind: ppo, backend: gpu}\n    scheduler: {kind: fcfs}\n    weight: [0.5, 0.5]\n";
    expect_error(
        yaml,
        &[
            "suite.yaml:5:",
            "methods[0].learner",
            "gpu",
            "auto",
            "cpu",
            "torch",
        ],
    );
}

#[test]
fn the_cpu_backend_on_cuda_is_refused_with_its_place() {
    let yaml = "name: t\nseeds: [1]\ndevice: cuda\nmethods:\n  - name: a\n    learner: {kind: sac, backend: cpu}\n    scheduler: {kind: fcfs}\n    weight: [0.5, 0.5]\n";
    expect_error(
        yaml,
        &[
            "suite.yaml:",
            "methods[0].learner",
            "backend",
            "device: cuda",
        ],
    );
}
