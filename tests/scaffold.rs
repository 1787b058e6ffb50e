//! `bench new`: a scaffolded plugin crate (a scheduler, and a learner that trains, `--template
//! reinforce`) builds and passes its tests without libtorch, the harness it is linked into
//! builds and lists it and runs its suite; bad names, existing crates or tags and a template
//! of another kind are refused with nothing changed.
//!
//! The build test copies the repository (the files git tracks, and the new ones it does not
//! ignore) into a temporary folder and builds there in a target folder kept between runs
//! (`target/tmp/scaffold-target`), so that only the workspace's own crates are compiled again.
//! The copied harness is built in the dev profile: its workspace crates compile in about a
//! third of the release time, and what it checks (the crate is linked, registered, listed and
//! runs its suite) does not depend on the profile.

mod common;

use common::{bench, s, text};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Copies the files git tracks in the repository, and the untracked ones it does not ignore (a
/// crate not yet committed), into `to`.
fn copy_tracked(to: &Path) {
    let o = Command::new("git")
        .args([
            "ls-files",
            "-z",
            "--cached",
            "--others",
            "--exclude-standard",
        ])
        .current_dir(root())
        .output()
        .expect("git ls-files");
    assert!(o.status.success(), "{}", text(&o.stderr));
    for rel in o.stdout.split(|&b| b == 0).filter(|r| !r.is_empty()) {
        let rel = Path::new(std::str::from_utf8(rel).expect("utf8 path"));
        let from = root().join(rel);
        if !from.is_file() {
            continue; // tracked but deleted in this checkout
        }
        let dest = to.join(rel);
        std::fs::create_dir_all(dest.parent().expect("parent")).expect("mkdir");
        std::fs::copy(&from, &dest).expect("copy");
    }
}

/// Every file under `dir` with its content.
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read_dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.clone(), std::fs::read(&p).expect("read"));
            }
        }
    }
    out
}

/// The files `bench new` reads and edits, copied into a fresh folder.
fn small_repo() -> tempfile::TempDir {
    let tmp = tempfile::tempdir().expect("tempdir");
    for rel in ["Cargo.toml", "src/plugins.rs", "tests/registry.rs"] {
        let dest = tmp.path().join(rel);
        std::fs::create_dir_all(dest.parent().expect("parent")).expect("mkdir");
        std::fs::copy(root().join(rel), dest).expect("copy");
    }
    std::fs::create_dir_all(tmp.path().join("plugins/random-order")).expect("mkdir");
    tmp
}

/// `cargo ARGS` in `dir` with the shared target folder and `libtorch` as LIBTORCH.
fn cargo(dir: &Path, libtorch: &Path, args: &[&str]) -> Output {
    let target = Path::new(env!("CARGO_TARGET_TMPDIR")).join("scaffold-target");
    Command::new(std::env::var("CARGO").unwrap_or_else(|_| "cargo".into()))
        .args(args)
        .current_dir(dir)
        .env("CARGO_TARGET_DIR", &target)
        .env("LIBTORCH", libtorch)
        .output()
        .expect("run cargo")
}

/// Asserts that `rel` in `repo` is the repository's file plus the lines `added`, nothing else
/// changed.
fn assert_only_added(repo: &Path, rel: &str, added: &[&str]) {
    let new = std::fs::read_to_string(repo.join(rel)).expect("read");
    let old = std::fs::read_to_string(root().join(rel)).expect("read");
    assert_eq!(
        new.lines().count(),
        old.lines().count() + added.len(),
        "{rel}"
    );
    for line in added {
        assert!(new.lines().any(|l| l == *line), "{rel} lacks `{line}`");
    }
    let kept: Vec<&str> = new.lines().filter(|l| !added.contains(l)).collect();
    assert_eq!(
        kept,
        old.lines().collect::<Vec<_>>(),
        "{rel} changed beyond its new lines"
    );
}

/// Asserts that `krate`'s dependency graph in `repo` has no torch-sys, and runs its tests with
/// no libtorch anywhere; returns their output.
fn tests_without_libtorch(repo: &Path, krate: &str) -> String {
    let nowhere = Path::new("/nonexistent/libtorch");
    let o = cargo(
        repo,
        nowhere,
        &["tree", "--offline", "-p", krate, "--prefix", "none"],
    );
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        !text(&o.stdout).contains("torch-sys"),
        "{}",
        text(&o.stdout)
    );
    let o = cargo(repo, nowhere, &["test", "--offline", "-p", krate]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    text(&o.stdout)
}

/// One copy of the repository and one build of its harness for both scaffolds (the harness's
/// workspace crates compile again for each copy's path).
#[test]
fn new_crates_build_without_libtorch_and_the_harness_lists_and_runs_them() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let repo = tmp.path().join("repo");
    copy_tracked(&repo);

    let o = bench(&["new", "scheduler", "demo", "--dir", s(&repo)]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    for line in [
        "  wrote  plugins/demo/Cargo.toml",
        "  wrote  plugins/demo/src/lib.rs",
        "  wrote  plugins/demo/suite.yaml",
        "  edited Cargo.toml",
        "  edited src/plugins.rs",
        "  edited tests/registry.rs",
        "  cargo build --release",
        "  ./target/release/bench list scheduler demo",
        "  ./target/release/bench run plugins/demo/suite.yaml",
    ] {
        assert!(
            out.contains(&format!("{line}\n")),
            "`{line}` missing:\n{out}"
        );
    }
    // The lines added to each edited file, nothing else changed.
    let added_by_demo = [
        (
            "Cargo.toml",
            &[
                "mecbench-demo = { path = \"plugins/demo\" }",
                "mecbench-demo.workspace = true",
            ][..],
        ),
        ("src/plugins.rs", &["use mecbench_demo as _;"][..]),
        (
            "tests/registry.rs",
            &["    (PluginKind::Scheduler, \"demo\"),"][..],
        ),
    ];
    for (rel, added) in added_by_demo {
        assert_only_added(&repo, rel, added);
    }

    // The crate alone, with no libtorch anywhere: its dependency graph has no torch-sys, and
    // it builds and passes its own test.
    let tests = tests_without_libtorch(&repo, "mecbench-demo");
    assert!(
        tests.contains("test tests::orders_by_arrival_and_costs_what_the_hand_computes ... ok")
            && tests.contains("test result: ok. 1 passed"),
        "{tests}"
    );

    // A learner that trains, in the same copy: `--template reinforce`.
    let o = bench(&[
        "new",
        "learner",
        "rl-demo",
        "--template",
        "reinforce",
        "--dir",
        s(&repo),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    for line in [
        "new learner `rl-demo` in crate mecbench-rl-demo (template reinforce):",
        "  wrote  plugins/rl-demo/Cargo.toml",
        "  wrote  plugins/rl-demo/src/lib.rs",
        "  wrote  plugins/rl-demo/suite.yaml",
        "  edited tests/registry.rs",
    ] {
        assert!(
            out.contains(&format!("{line}\n")),
            "`{line}` missing:\n{out}"
        );
    }
    for (rel, added) in [
        (
            "Cargo.toml",
            &[
                "mecbench-rl-demo = { path = \"plugins/rl-demo\" }",
                "mecbench-rl-demo.workspace = true",
            ][..],
        ),
        ("src/plugins.rs", &["use mecbench_rl_demo as _;"][..]),
        (
            "tests/registry.rs",
            &["    (PluginKind::Learner, \"rl-demo\"),"][..],
        ),
    ] {
        let both: Vec<&str> = added_by_demo
            .iter()
            .find(|(r, _)| *r == rel)
            .map_or(&[][..], |(_, a)| *a)
            .iter()
            .chain(added)
            .copied()
            .collect();
        assert_only_added(&repo, rel, &both);
    }
    let manifest =
        std::fs::read_to_string(repo.join("plugins/rl-demo/Cargo.toml")).expect("manifest");
    for dep in ["mecbench-backend", "mecbench-kernels"] {
        assert!(
            manifest.contains(&format!("{dep}.workspace = true\n")),
            "{manifest}"
        );
    }
    // It trains to its stated optimum, without libtorch (plus its hand-worked returns, its
    // gradient against finite differences, and save and load).
    let tests = tests_without_libtorch(&repo, "mecbench-rl-demo");
    for name in [
        "learns_the_weighted_target_of_a_one_step_task",
        "the_returns_by_hand",
        "the_policy_gradient_matches_finite_differences",
        "save_and_load_give_the_same_policy_and_a_child_takes_its_weight",
    ] {
        assert!(
            tests.contains(&format!("test tests::{name} ... ok")),
            "{tests}"
        );
    }
    assert!(tests.contains("test result: ok. 4 passed"), "{tests}");

    // The copied harness, with libtorch: it links the crate, lists it and runs its suite.
    let libtorch = std::env::var_os("LIBTORCH")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join(".libtorch/torch"));
    let o = cargo(&repo, &libtorch, &["build", "--offline", "--bin", "bench"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let exe = Path::new(env!("CARGO_TARGET_TMPDIR")).join("scaffold-target/debug/bench");
    let run = |args: &[&str]| {
        Command::new(&exe)
            .args(args)
            .current_dir(&repo)
            .env("LD_LIBRARY_PATH", libtorch.join("lib"))
            .output()
            .expect("run the copied bench")
    };
    let o = run(&["list", "scheduler", "demo"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let listed = text(&o.stdout);
    assert!(
        listed.contains("scheduler:\n  kind: demo\n  newest_first: false "),
        "{listed}"
    );
    assert!(text(&run(&["list"]).stdout).contains("\n  demo "));
    let o = run(&[
        "run",
        "plugins/demo/suite.yaml",
        "--out",
        "results/demo",
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let report = text(&o.stdout);
    assert!(
        report.contains("tour-demo") && report.contains("tour-fcfs"),
        "{report}"
    );
    // Both methods order by arrival, so they give the same results: the scheduler is FCFS.
    let runs = std::fs::read_to_string(repo.join("results/demo/runs.jsonl")).expect("runs");
    let objectives: Vec<serde_json::Value> = runs
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).expect("json")["objectives"].clone())
        .collect();
    assert_eq!(objectives.len(), 4);
    assert_eq!(objectives[0..2], objectives[2..4]);

    // The learner: listed with its defaults, its suite valid, and trained by the harness (a
    // smaller network and batch than its suite's, since this harness is a debug build): one
    // policy under a weight, and a front in the framework.
    let o = run(&["list", "learner", "rl-demo"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let listed = text(&o.stdout);
    assert!(
        listed.contains("learner:\n  kind: rl-demo\n  hidden: [64, 64] "),
        "{listed}"
    );
    let o = run(&["validate", "plugins/rl-demo/suite.yaml", "--no-calibrate"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let quick = "name: rl-demo-quick\nseeds: [1]\nenv: {gds: 3, slots: 20}\n\
        framework: {eval_episodes: 1, iterations: 3, tasks: 2, warmup_iters: 1, generations: 1, \
        iters_per_generation: 1}\nmethods:\n\
        - {name: rl-w55, learner: {kind: rl-demo, hidden: [8], steps_per_iter: 64}, \
        scheduler: {kind: fcfs}, weight: [0.5, 0.5]}\n\
        - {name: EMO-rl, learner: {kind: rl-demo, hidden: [8], steps_per_iter: 64}, \
        scheduler: {kind: fcfs}}\n";
    std::fs::write(repo.join("quick-rl.yaml"), quick).expect("write the suite");
    let o = run(&["run", "quick-rl.yaml", "--out", "results/rl", "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let runs = std::fs::read_to_string(repo.join("results/rl/runs.jsonl")).expect("runs");
    let records: Vec<serde_json::Value> = runs
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    assert_eq!(records.len(), 2, "{runs}");
    let of = |method: &str| {
        records
            .iter()
            .find(|r| r["method"] == method)
            .unwrap_or_else(|| panic!("no record of {method}: {runs}"))
    };
    // The single policy trained its 3 iterations; the framework's front has a member.
    assert_eq!(of("rl-w55")["train_iterations"], 3, "{runs}");
    assert!(
        of("EMO-rl")["front"]
            .as_array()
            .is_some_and(|f| !f.is_empty()),
        "{runs}"
    );
}

#[test]
fn bad_names_and_existing_crates_or_tags_are_refused_and_nothing_changes() {
    let repo = small_repo();
    let dir = s(repo.path());
    let before = snapshot(repo.path());
    for (args, message) in [
        (
            vec!["new", "scheduler", "Demo"],
            "error: `Demo` is not a valid plugin name: it must start with a lowercase letter",
        ),
        (
            vec!["new", "scheduler", "a_b"],
            "error: `a_b` is not a valid plugin name: `_` is not a lowercase letter, digit or `-`",
        ),
        (
            vec!["new", "scheduler", "a--b"],
            "error: `a--b` is not a valid plugin name: hyphens must join words",
        ),
        (
            vec!["new", "scheduler", "random-order"],
            "/plugins/random-order already exists: choose another name",
        ),
        (
            vec!["new", "scheduler", "sa"],
            "error: a scheduler `sa` is already registered (the schedulers are fcfs, priority, \
             random, sa, sjf): choose another name",
        ),
        (
            vec!["new", "learner", "tdl"],
            "error: a learner `tdl` is already registered",
        ),
        (
            vec!["new", "planner", "x"],
            "error: unknown plugin kind `planner`",
        ),
        (
            vec!["new", "scheduler", "x", "--template", "reinforce"],
            "error: --template reinforce writes a learner, not a scheduler: `bench new learner \
             x --template reinforce`, or `bench new scheduler x` for the scheduler skeleton",
        ),
    ] {
        let mut args = args.clone();
        args.extend(["--dir", dir]);
        let o = bench(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let e = text(&o.stderr);
        assert!(e.contains(message), "{args:?}: {e}");
        assert!(o.stdout.is_empty());
    }
    // Not the repository root: no workspace Cargo.toml there.
    let elsewhere = tempfile::tempdir().expect("tempdir");
    let o = bench(&["new", "scheduler", "demo", "--dir", s(elsewhere.path())]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("--dir must be the repository root"),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(snapshot(repo.path()), before);
    assert_eq!(std::fs::read_dir(elsewhere.path()).expect("ls").count(), 0);
}

#[test]
fn a_write_that_fails_half_way_puts_everything_back() {
    use mecbench::cli::new::{apply, plan};
    use mecbench::sdk::registry::PluginKind;
    mecbench::plugins::linked();
    let repo = small_repo();
    let before = snapshot(repo.path());
    let scaffold = plan(
        repo.path(),
        PluginKind::Trajectory,
        "hover",
        mecbench::cli::new::Template::Heuristic,
    )
    .expect("plan");
    // The crate and Cargo.toml are written first; src/plugins.rs then cannot be, because a
    // folder stands where its temporary file goes.
    let blocker = repo.path().join("src/plugins.bench-new.tmp");
    std::fs::create_dir(&blocker).expect("mkdir");
    let e = apply(repo.path(), &scaffold).expect_err("blocked");
    // The I/O error is kept as the source, its kind intact.
    assert!(
        matches!(
            &e,
            mecbench::cli::new::NewError::Io {
                action: "write",
                ..
            }
        ),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(e.contains("src/plugins.rs: cannot write"), "{e}");
    std::fs::remove_dir(&blocker).expect("rmdir");
    assert_eq!(snapshot(repo.path()), before);
    assert!(!repo.path().join("plugins/hover").exists());
    // Unblocked, the same plan writes.
    apply(repo.path(), &scaffold).expect("writes");
    assert!(repo.path().join("plugins/hover/src/lib.rs").is_file());
}
