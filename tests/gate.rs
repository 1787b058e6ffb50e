//! The CI gate end to end: the smoke suite against the committed `baselines/smoke.json` passes
//! as it is, and fails on f1 when its SA is cut to one swap at one temperature (a regression of
//! the scheduler, under the same method name); and `.github/workflows/ci.yml` runs `.ci/run`
//! with the libtorch folder of `scripts/setup.sh` cached.
//!
//! The baseline's numbers are not written here: they are whatever `baselines/smoke.json` holds,
//! so the test follows a remade baseline (new metrics included).

mod common;

use common::{bench, s, text, write_suite};
use serde_json::Value;
use serde_yaml::Value as Yaml;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(root().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn baseline() -> PathBuf {
    root().join("baselines/smoke.json")
}

/// `bench run SUITE --out DIR/run --quiet`; the results directory.
fn run(suite: &Path, dir: &Path) -> PathBuf {
    let out = dir.join("run");
    let o = bench(&["run", s(suite), "--out", s(&out), "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    out
}

/// The mean f1 of `method` in a summary (`summary.json`'s shape).
fn f1(summary: &Value, method: &str) -> f64 {
    summary["methods"]
        .as_array()
        .expect("methods")
        .iter()
        .find(|m| m["method"] == method)
        .unwrap_or_else(|| panic!("no method {method}"))["metrics"]["f1_task_s"]["mean"]
        .as_f64()
        .expect("f1 mean")
}

fn json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("json")
}

/// The verdict of the text report's row (method, metric).
fn verdict<'a>(stdout: &'a str, method: &str, metric: &str) -> &'a str {
    let start = format!("| {method} | {metric} |");
    let line = stdout
        .lines()
        .find(|l| l.starts_with(&start))
        .unwrap_or_else(|| panic!("no row {start} in\n{stdout}"));
    line.trim_end_matches('|')
        .rsplit('|')
        .next()
        .expect("a cell")
        .trim()
}

/// The smoke suite's methods scheduled by SA.
fn sa_methods(suite: &Yaml) -> Vec<String> {
    suite["methods"]
        .as_sequence()
        .expect("methods")
        .iter()
        .filter(|m| m["scheduler"]["kind"].as_str() == Some("sa"))
        .map(|m| m["name"].as_str().expect("name").to_string())
        .collect()
}

#[test]
fn the_smoke_suite_passes_its_baseline() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = run(&root().join("benchmarks/smoke.yaml"), dir.path());
    let o = bench(&["compare", s(&out), s(&baseline())]);
    let stdout = text(&o.stdout);
    assert_eq!(o.status.code(), Some(0), "{stdout}{}", text(&o.stderr));
    assert!(stdout.contains("result: PASS"), "{stdout}");
    let suite: Yaml = serde_yaml::from_str(&read("benchmarks/smoke.yaml")).expect("yaml");
    for m in suite["methods"].as_sequence().expect("methods") {
        let name = m["name"].as_str().expect("name");
        assert_eq!(verdict(&stdout, name, "f1_task_s"), "ok", "{stdout}");
    }
}

#[test]
fn sa_cut_to_one_swap_fails_the_gate_on_f1() {
    let mut suite: Yaml = serde_yaml::from_str(&read("benchmarks/smoke.yaml")).expect("yaml");
    let sa = sa_methods(&suite);
    assert!(!sa.is_empty(), "the smoke suite has no SA method");
    for m in suite["methods"].as_sequence_mut().expect("methods") {
        if m["scheduler"]["kind"].as_str() == Some("sa") {
            let sched = m["scheduler"].as_mapping_mut().expect("a mapping");
            sched.insert("swaps_per_temperature".into(), 1.into());
            sched.insert("max_temperatures".into(), 1.into());
        }
    }
    let dir = tempfile::tempdir().expect("tempdir");
    let yaml = serde_yaml::to_string(&suite).expect("yaml");
    let out = run(&write_suite(dir.path(), "crippled.yaml", &yaml), dir.path());
    let o = bench(&["compare", s(&out), s(&baseline())]);
    let stdout = text(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{stdout}{}", text(&o.stderr));
    assert!(stdout.contains("result: FAIL"), "{stdout}");
    let base = json(&baseline());
    let now = json(&out.join("summary.json"));
    for name in &sa {
        assert_eq!(verdict(&stdout, name, "f1_task_s"), "WORSE", "{stdout}");
        // Far beyond the default tolerance (1%), so that the gate keeps catching it when the
        // baseline is remade: more than three times over.
        let (b, r) = (f1(&base["summary"], name), f1(&now, name));
        assert!(r > 1.03 * b, "{name}: f1 {r} against the baseline's {b}");
    }
    // The markdown summary leads with the verdict and a WORSE f1 row.
    let o = bench(&["compare", s(&out), s(&baseline()), "--format", "markdown"]);
    let md = text(&o.stdout);
    assert_eq!(o.status.code(), Some(1), "{md}");
    assert_eq!(md.lines().next(), Some("### bench compare smoke: FAIL"));
    let first = md
        .lines()
        .find(|l| l.starts_with("| **WORSE** |"))
        .expect("a WORSE row");
    assert!(
        md.contains(&format!("| **WORSE** | {} | f1_task_s |", sa[0])),
        "{md}"
    );
    assert!(
        md.find(first) < md.find("| ok |"),
        "the WORSE rows come first: {md}"
    );
}

/// The value after `NAME=` in a shell script's assignment line, without quotes.
fn assignment(script: &str, name: &str) -> String {
    let prefix = format!("{name}=");
    let line = script
        .lines()
        .find(|l| l.starts_with(&prefix))
        .unwrap_or_else(|| panic!("no {prefix} in the script"));
    line[prefix.len()..].trim_matches('"').to_string()
}

#[test]
fn the_workflow_runs_the_ci_script_with_libtorch_cached() {
    // Where scripts/setup.sh puts libtorch: $CACHE/libtorch-$TORCH_VERSION, with CACHE
    // ${MECBENCH_CACHE:-$HOME/.cache/mecbench}.
    let setup = read("scripts/setup.sh");
    let version = assignment(&setup, "TORCH_VERSION");
    assert_eq!(assignment(&setup, "DEST"), "$CACHE/libtorch-$TORCH_VERSION");
    let cache = assignment(&setup, "CACHE");
    let default = cache
        .strip_prefix("${MECBENCH_CACHE:-")
        .and_then(|c| c.strip_suffix('}'))
        .unwrap_or_else(|| panic!("CACHE={cache}: not ${{MECBENCH_CACHE:-...}}"))
        .to_string();

    let wf: Yaml = serde_yaml::from_str(&read(".github/workflows/ci.yml")).expect("yaml");
    let jobs = wf["jobs"].as_mapping().expect("jobs");
    let mut gates = 0;
    for (name, job) in jobs {
        let steps = job["steps"].as_sequence().expect("steps");
        let Some(run_at) = steps
            .iter()
            .position(|st| st["run"].as_str().map(str::trim) == Some("bash .ci/run"))
        else {
            continue;
        };
        gates += 1;
        // The folder setup.sh uses in this job: the job's MECBENCH_CACHE, or its default with
        // $HOME, which is /github/home in a container job.
        let dir = match job["env"]["MECBENCH_CACHE"].as_str() {
            Some(d) => d.to_string(),
            None => {
                let home = if job.get("container").is_some() {
                    "/github/home"
                } else {
                    "~"
                };
                default.replace("$HOME", home)
            }
        };
        let libtorch = format!("{dir}/libtorch-{version}");
        let cached = steps[..run_at].iter().any(|st| {
            let uses = st["uses"].as_str().unwrap_or("");
            let paths = st["with"]["path"].as_str().unwrap_or("");
            let key = st["with"]["key"].as_str().unwrap_or("");
            uses.starts_with("actions/cache@")
                && key.contains(&version)
                && paths.lines().map(str::trim).any(|p| {
                    let p = p.trim_end_matches('/');
                    libtorch == p || libtorch.starts_with(&format!("{p}/"))
                })
        });
        assert!(
            cached,
            "job {name:?}: no actions/cache step before `bash .ci/run` caches {libtorch} \
             under a key naming torch {version}"
        );
    }
    assert_eq!(gates, 1, "one job runs `bash .ci/run`");

    // .ci/run is scripts/test.sh, which writes the gate's summary where GitHub asks.
    assert!(read(".ci/run").lines().any(|l| l == "bash scripts/test.sh"));
    let test_sh = read("scripts/test.sh");
    assert!(
        test_sh.lines().any(|l| l.contains("bench -- compare")
            && l.contains("baselines/smoke.json")
            && l.ends_with("--summary \"$GITHUB_STEP_SUMMARY\"")),
        "scripts/test.sh does not pass --summary \"$GITHUB_STEP_SUMMARY\" to the gate"
    );
}
