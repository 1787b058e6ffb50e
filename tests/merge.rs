//! Beyond one machine: `bench run --shard K/N`, `bench merge` and `bench plan --slurm N`. Three
//! shards of a suite merge into what an unsharded run writes (wall times aside), the shared
//! reference point included; an incomplete merge, a merge of two suites and bad flags are
//! reported.

mod common;

use common::{
    bench, bench_ran, run_into, runs_without_wall_time, s, suite_in_tempdir, summary_without_speed,
    text, write_suite, Ran,
};

use std::path::{Path, PathBuf};
use std::process::Command;

/// Two greedy methods and a tiny learner with the framework, so that the shared reference
/// point (over every method's front) matters.
const TINY: &str = "name: tiny-merge
seeds: [1, 2]
env: {gds: 3, area_m: [300, 300], slots: 20}
framework: {eval_episodes: 1, tasks: 2, warmup_iters: 1, generations: 1, iters_per_generation: 1, buffer_bins: 2, buffer_size: 1, clusters: 2}
methods:
  - {name: tdl, learner: {kind: tdl, steps_per_iter: 64, epochs: 2, minibatch_size: 32, hidden: [8]}}
  - {name: greedy-tour, learner: {kind: greedy}}
  - {name: greedy-circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 100}}}
";

/// Runs `suite` as shards 0/n .. n-1/n into `root/shard-K`; their directories.
fn run_shards(suite: &Path, root: &Path, n: usize) -> Vec<PathBuf> {
    (0..n)
        .map(|k| {
            let dir = root.join(format!("shard-{k}"));
            let flag = format!("{k}/{n}");
            let o = run_into(suite, &dir, &["--shard", &flag]);
            assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
            assert!(
                text(&o.stdout).contains(&format!("shard {k}/{n}: ")),
                "{}",
                text(&o.stdout)
            );
            dir
        })
        .collect()
}

/// `bench merge DIRS... --out OUT EXTRA...`.
fn merge(dirs: &[&Path], out: &Path, extra: &[&str]) -> Ran {
    let mut args = vec!["merge"];
    args.extend(dirs.iter().map(|d| s(d)));
    args.extend(["--out", s(out)]);
    args.extend_from_slice(extra);
    bench_ran(&args)
}

/// `dir/suite.resolved.yaml` without its provenance.
fn resolved_without_provenance(dir: &Path) -> String {
    let t = std::fs::read_to_string(dir.join("suite.resolved.yaml")).expect("resolved");
    let end = t.find("provenance:").unwrap_or(t.len());
    t[..end].to_string()
}

#[test]
fn three_shards_merge_into_the_unsharded_run() {
    let (tmp, suite) = suite_in_tempdir(TINY);
    let full = tmp.path().join("full");
    let o = run_into(&suite, &full, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let expect = runs_without_wall_time(&full);
    assert_eq!(expect.len(), 6);

    let shards = run_shards(&suite, tmp.path(), 3);
    for (k, dir) in shards.iter().enumerate() {
        // Each shard holds its cells only (matrix index % 3 == k), and says which it is.
        let runs = runs_without_wall_time(dir);
        assert_eq!(runs.len(), 2, "shard {k}");
        for (r, i) in runs.iter().zip([k, k + 3]) {
            assert_eq!(r["method"], expect[i]["method"]);
            assert_eq!(r["seed"], expect[i]["seed"]);
        }
        let shard: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("shard.json")).expect("shard.json"),
        )
        .expect("shard json");
        assert_eq!(shard, serde_json::json!({"k": k, "n": 3}));
        for f in ["summary.json", "summary.csv", "report.md"] {
            assert!(dir.join(f).is_file(), "shard {k}: {f} missing");
        }
    }
    // A shard measures its fronts against a reference point over its own cells only.
    let shard_refs: Vec<serde_json::Value> = shards
        .iter()
        .flat_map(|d| runs_without_wall_time(d))
        .map(|r| r["reference_point"].clone())
        .collect();
    assert!(
        shard_refs
            .iter()
            .any(|r| *r != expect[0]["reference_point"]),
        "every shard found the suite's reference point: the test shows nothing"
    );

    let merged = tmp.path().join("merged");
    let dirs: Vec<&Path> = shards.iter().map(PathBuf::as_path).collect();
    merge(&dirs, &merged, &[]).says(0, &["6 of 6 cells, 0 missing, 0 failed"]);

    // Each shard holds one cell of each seed, so there every front is its seed's reference
    // front (MUL and IGD 0); the merge measures them again over all the seed's fronts.
    for d in &shards {
        for r in runs_without_wall_time(d) {
            assert_eq!(r["igd"], serde_json::json!(0.0), "{}", r["method"]);
            assert_eq!(r["max_utility_loss"], serde_json::json!(0.0));
        }
    }
    assert!(
        expect
            .iter()
            .any(|r| r["igd"].as_f64().is_some_and(|x| x > 0.0)),
        "no front of the full run is off its seed's reference front: the test shows nothing"
    );

    // Record by record, the reference point, hypervolumes and the field's metrics included.
    let got = runs_without_wall_time(&merged);
    assert_eq!(got.len(), expect.len());
    for (i, (g, e)) in got.iter().zip(&expect).enumerate() {
        assert_eq!(g, e, "record {i}");
    }
    assert_eq!(summary_without_speed(&merged), summary_without_speed(&full));
    assert_eq!(
        resolved_without_provenance(&merged),
        resolved_without_provenance(&full)
    );
    assert!(resolved_without_provenance(&merged).contains("name: tiny-merge"));
    assert!(!merged.join("shard.json").exists());
    for f in ["summary.csv", "report.md"] {
        assert!(merged.join(f).is_file(), "{f} missing");
    }
    // The framework's saved policies come along, where the records say.
    for r in &got {
        for m in r["front"].as_array().into_iter().flatten() {
            if let Some(p) = m["policy"].as_str() {
                assert!(merged.join(p).is_dir(), "policy {p} not copied");
            }
        }
    }
    assert!(merged.join("policies/tdl/seed-1").is_dir());
    assert!(merged.join("policies/tdl/seed-2").is_dir());

    // The merged directory is a results directory like any: merging it again changes nothing.
    let again = tmp.path().join("again");
    merge(&[&merged], &again, &[]).says(0, &[]);
    assert_eq!(runs_without_wall_time(&again), expect);
}

#[test]
fn an_incomplete_merge_names_the_missing_cells() {
    let (tmp, suite) = suite_in_tempdir(TINY);
    let shards = run_shards(&suite, tmp.path(), 3);

    // Shard 2 holds cells 2 (greedy-tour seed 1) and 5 (greedy-circle seed 2).
    let out = tmp.path().join("partial");
    merge(&[&shards[0], &shards[1]], &out, &[])
        .says_on_stderr(
            1,
            &[
                "cell missing: greedy-tour seed 1 (cell 2)",
                "cell missing: greedy-circle seed 2 (cell 5)",
                "2 cell(s) missing",
            ],
        )
        .says(1, &["4 of 6 cells, 2 missing"]);
    // It is written all the same, its 4 records in matrix order.
    let runs = runs_without_wall_time(&out);
    let seen: Vec<(String, u64)> = runs
        .iter()
        .map(|r| {
            (
                r["method"].as_str().unwrap_or("").to_string(),
                r["seed"].as_u64().unwrap_or(0),
            )
        })
        .collect();
    let want: Vec<(String, u64)> = [
        ("tdl", 1),
        ("tdl", 2),
        ("greedy-tour", 2),
        ("greedy-circle", 1),
    ]
    .iter()
    .map(|(m, s)| (m.to_string(), *s))
    .collect();
    assert_eq!(seen, want);

    // OUT holds results now: refused without --force (exit 2), then --allow-missing exits 0.
    let first_two = [shards[0].as_path(), shards[1].as_path()];
    merge(&first_two, &out, &["--allow-missing"]).says_on_stderr(2, &["--force"]);
    merge(&first_two, &out, &["--allow-missing", "--force"])
        .says_on_stderr(0, &["cell missing: greedy-tour seed 1"]);

    // The last shard merged into the partial result completes it (OUT is also an input).
    merge(&[&out, &shards[2]], &out, &["--force"]).says(0, &[]);
    assert_eq!(runs_without_wall_time(&out).len(), 6);
}

#[test]
fn only_results_of_one_suite_merge() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let greedy = "name: g\nseeds: [1]\nenv: {gds: 3, area_m: [300, 300], slots: 20}\nframework: {eval_episodes: 1}\nmethods:\n  - {name: tour, learner: {kind: greedy}}\n";
    let a_suite = write_suite(tmp.path(), "a.yaml", greedy);
    let b_suite = write_suite(
        tmp.path(),
        "b.yaml",
        &greedy.replace("slots: 20", "slots: 21"),
    );
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    assert_eq!(run_into(&a_suite, &a, &[]).status.code(), Some(0));
    assert_eq!(run_into(&b_suite, &b, &[]).status.code(), Some(0));

    let out = tmp.path().join("out");
    merge(&[&a, &b], &out, &[]).says_on_stderr(2, &["different suites", "slots"]);
    assert!(!out.exists(), "nothing is written");

    // Two runs of one suite (different provenance) merge.
    let a2 = tmp.path().join("a2");
    assert_eq!(run_into(&a_suite, &a2, &[]).status.code(), Some(0));
    merge(&[&a, &a2], &out, &[]).says(0, &[]);

    // A folder that is not a results directory.
    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).expect("mkdir");
    merge(&[&a, &empty], &tmp.path().join("out2"), &[])
        .says_on_stderr(2, &["not a results directory"]);
}

#[test]
fn bad_shard_values_are_bad_input() {
    let (tmp, suite) = suite_in_tempdir(TINY);
    for bad in ["3/3", "0/0", "5/2", "1", "a/3", "-1/3", "1/x", "1/2/3", ""] {
        let out = tmp.path().join("out");
        let o = run_into(&suite, &out, &["--shard", bad]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "--shard {bad:?}: {}",
            text(&o.stderr)
        );
        let e = text(&o.stderr);
        assert!(e.contains("--shard"), "--shard {bad:?}: {e}");
        assert_eq!(e.trim().lines().count(), 1, "one line: {e}");
        assert!(!out.exists(), "--shard {bad:?} wrote {}", out.display());
    }
    // Resuming a shard directory as another shard is refused.
    let dir = tmp.path().join("s0");
    assert_eq!(
        run_into(&suite, &dir, &["--shard", "0/3"]).status.code(),
        Some(0)
    );
    Ran::from(run_into(&suite, &dir, &["--shard", "1/3", "--resume"]))
        .says_on_stderr(2, &["holds shard 0/3"]);
    Ran::from(run_into(&suite, &dir, &["--shard", "0/3", "--resume"]))
        .says(0, &["shard 0/3: 0 cells run, 2 kept from before"]);
}

#[test]
fn plan_writes_a_slurm_job_array() {
    let (tmp, suite) = suite_in_tempdir(TINY);
    let script = tmp.path().join("tiny.slurm.sh");
    let out = tmp.path().join("res");
    let o = bench(&[
        "plan",
        s(&suite),
        "--slurm",
        "3",
        "--out",
        s(&out),
        "--script",
        s(&script),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let stdout = text(&o.stdout);
    assert!(
        stdout.contains("sbatch --parsable") && stdout.contains("--dependency=afterany:"),
        "{stdout}"
    );
    let t = std::fs::read_to_string(&script).expect("script");
    assert!(t.starts_with("#!/bin/bash\n"), "{t}");
    assert!(t.contains("#SBATCH --array=0-2\n"), "{t}");
    let o = s(&out);
    assert!(
        t.contains(&format!("shard={o}/shard-$SLURM_ARRAY_TASK_ID\n"))
            && t.contains(&format!(
                " run {} --out \"$shard\" --shard $SLURM_ARRAY_TASK_ID/3 --quiet $resume",
                s(&suite)
            )),
        "{t}"
    );
    // A requeued task finds its shard begun and resumes it.
    assert!(
        t.contains("if [ -e \"$shard/runs.jsonl\" ]; then resume=--resume; fi"),
        "{t}"
    );
    assert!(
        t.contains(&format!(" merge {o}/shard-* --out {o}/merged")),
        "{t}"
    );
    assert!(t.contains("--dependency=afterany:"), "{t}");
    // Every #SBATCH line comes before the first command, or sbatch ignores it.
    let lines: Vec<&str> = t.lines().collect();
    let first_command = lines
        .iter()
        .position(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .expect("a command");
    let last_sbatch = lines
        .iter()
        .rposition(|l| l.starts_with("#SBATCH"))
        .expect("#SBATCH lines");
    assert!(last_sbatch < first_command, "{t}");

    // Default script name: <suite name>.slurm.sh in the current folder.
    let o = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["plan", s(&suite), "--slurm", "2"])
        .current_dir(tmp.path())
        .output()
        .expect("run bench");
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let t = std::fs::read_to_string(tmp.path().join("tiny-merge.slurm.sh")).expect("script");
    assert!(t.contains("#SBATCH --array=0-1\n"), "{t}");

    // A bad suite and --slurm 0 are bad input.
    let bad = write_suite(tmp.path(), "bad.yaml", "name: x\nseeds: []\n");
    bench_ran(&["plan", s(&bad), "--slurm", "3", "--script", s(&script)]).says_on_stderr(2, &[]);
    bench_ran(&["plan", s(&suite), "--slurm", "0", "--script", s(&script)])
        .says_on_stderr(2, &["--slurm"]);
}
