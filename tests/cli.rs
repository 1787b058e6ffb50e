//! The CLI end to end: list, validate, env, run (determinism, resume, failed cells).

mod common;

use common::{
    bench, run_in_tempdir, run_into, runs_without_wall_time, suite_in_tempdir, text, write_suite,
};

use std::path::Path;

const TINY: &str = "name: tiny
seeds: [1, 2]
env: {gds: 4, slots: 40}
framework: {eval_episodes: 2}
methods:
  - {name: tour-sa, learner: {kind: greedy, trajectory: {kind: tour}}, scheduler: {kind: sa}}
  - {name: circle-fcfs, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 200}}, scheduler: {kind: fcfs}}
  - {name: walk-random, learner: {kind: greedy, trajectory: {kind: random-walk}}, scheduler: {kind: random}}
";

#[test]
fn list_without_a_kind_is_a_summary_schedulers_first() {
    let o = bench(&["list"]);
    assert!(o.status.success());
    let s = text(&o.stdout);
    let at = |needle: &str| {
        s.find(needle)
            .unwrap_or_else(|| panic!("`{needle}` missing from bench list:\n{s}"))
    };
    assert!(at("schedulers:\n") < at("trajectories:\n"));
    assert!(at("trajectories:\n") < at("learners:\n"));
    for tag in [
        "fcfs",
        "priority",
        "random",
        "sa",
        "sjf",
        "circle",
        "random-walk",
        "spiral",
        "tour",
        "constant",
        "greedy",
        "ppo",
        "sac",
        "td3",
        "tdl",
    ] {
        at(&format!("\n  {tag:<14} "));
    }
    // One line per plugin, the three headings, the blank line after each and the hint.
    assert_eq!(s.lines().count(), 15 + 3 + 3 + 1, "{s}");
}

/// `bench list | head -1`: the reader closes the pipe before bench writes. bench must end
/// quietly (killed by SIGPIPE, as `cat` is, or done) and never panic in `println!`.
#[cfg(unix)]
#[test]
fn a_closed_stdout_pipe_ends_bench_quietly() {
    use std::os::unix::process::ExitStatusExt;
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_bench"))
        .args(["list", "learner", "ppo"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn bench");
    drop(child.stdout.take());
    let o = child.wait_with_output().expect("wait for bench");
    let err = text(&o.stderr);
    assert!(
        !err.contains("panicked"),
        "bench panicked on a closed pipe:\n{err}"
    );
    assert!(
        o.status.success() || o.status.signal() == Some(13),
        "bench ended {:?} on a closed pipe:\n{err}",
        o.status
    );
}

#[test]
fn list_filters_by_kind_and_tag_and_prints_defaults_as_yaml() {
    let o = bench(&["list", "scheduler", "sa"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let s = text(&o.stdout);
    let lines: Vec<&str> = s.lines().map(str::trim_end).collect();
    assert!(lines[0].starts_with("# sa: "), "{s}");
    assert_eq!(lines[1..3], ["scheduler:", "  kind: sa"]);
    // SA's defaults (plugins/schedulers/src/sa.rs), each with its documentation as a comment.
    for (i, p) in [
        "init: random",
        "swaps_per_temperature: 20",
        "cooling: 0.95",
        "max_temperatures: 100",
        "t_min_ratio: 0.001",
    ]
    .iter()
    .enumerate()
    {
        assert!(lines[3 + i].starts_with(&format!("  {p} ")), "{s}");
        assert!(lines[3 + i].contains(" # "), "{s}");
    }
    assert_eq!(lines.len(), 8, "{s}");
    // Nested maps and lists in flow style.
    let s = text(&bench(&["list", "learners", "greedy"]).stdout);
    assert!(
        s.contains("\n  trajectory: {kind: tour, speed_mps: 10.0} "),
        "{s}"
    );
    let s = text(&bench(&["list", "learner"]).stdout);
    assert!(s.contains("\n  hidden: [64, 64] "), "{s}");
    assert!(
        s.starts_with("# learners (6): paste one under a method's `learner:`\n"),
        "{s}"
    );
    assert_eq!(s.matches("\nlearner:\n  kind: ").count(), 6, "{s}");
    // The plural and the singular are the same.
    assert_eq!(
        bench(&["list", "trajectory"]).stdout,
        bench(&["list", "trajectories"]).stdout
    );
}

#[test]
fn list_with_an_unknown_kind_or_tag_is_bad_input() {
    let o = bench(&["list", "schedular"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        text(&o.stderr).trim_end(),
        "error: unknown plugin kind `schedular`: expected one of scheduler, trajectory, learner \
         (or schedulers, trajectories, learners)"
    );
    let o = bench(&["list", "scheduler", "edf"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        text(&o.stderr).trim_end(),
        "error: no scheduler `edf`: the schedulers are fcfs, priority, random, sa, sjf"
    );
    assert!(o.stdout.is_empty());
    let o = bench(&["list", "circle"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("`circle` is a trajectory: `bench list trajectory circle`"),
        "{}",
        text(&o.stderr)
    );
}

/// A parameter its defaults leave out (`backend`, written only when not `auto`) is still listed,
/// as a comment with its documentation.
#[test]
fn list_shows_the_parameters_left_out_of_the_defaults_as_comments() {
    for tag in ["ppo", "tdl", "sac", "td3"] {
        let o = bench(&["list", "learner", tag]);
        assert!(o.status.success(), "{}", text(&o.stderr));
        let s = text(&o.stdout);
        let line = s
            .lines()
            .find(|l| l.trim_start().starts_with("# backend:"))
            .unwrap_or_else(|| panic!("{tag}: no backend line in\n{s}"));
        assert!(
            line.contains("auto, cpu") && line.contains("torch"),
            "{tag}: {line}"
        );
    }
}

/// The YAML block `bench list KIND TAG` prints for one plugin, indented by `indent` spaces.
fn pasted(kind: &str, tag: &str, indent: usize) -> String {
    let o = bench(&["list", kind, tag]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    text(&o.stdout)
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| format!("{}{l}\n", " ".repeat(indent)))
        .collect()
}

#[test]
fn every_printed_default_pastes_into_a_suite_and_reads_back_as_the_default() {
    use mecbench::sdk::registry::{plugins_of, PluginKind};
    mecbench::plugins::linked();
    let mut yaml = String::from("name: pasted\nseeds: [1]\nenv: {gds: 3, slots: 10}\nmethods:\n");
    let mut expected = Vec::new();
    for kind in [
        PluginKind::Scheduler,
        PluginKind::Trajectory,
        PluginKind::Learner,
    ] {
        for p in plugins_of(kind) {
            let i = expected.len();
            match kind {
                PluginKind::Scheduler => yaml.push_str(&format!(
                    "  - name: m{i}\n    learner: {{kind: greedy}}\n{}",
                    pasted("scheduler", p.name, 4)
                )),
                PluginKind::Trajectory => yaml.push_str(&format!(
                    "  - name: m{i}\n    learner:\n      kind: greedy\n{}",
                    pasted("trajectory", p.name, 6)
                )),
                PluginKind::Learner => {
                    yaml.push_str(&format!("  - name: m{i}\n{}", pasted("learner", p.name, 4)))
                }
            }
            expected.push((kind, p));
        }
    }
    assert_eq!(expected.len(), 15);
    let (_tmp, suite) = suite_in_tempdir(&yaml);
    let o = bench(&["validate", suite.to_str().expect("utf8")]);
    assert!(o.status.success(), "{}\n{yaml}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("15 methods x 1 seeds = 15 cells"),
        "{}",
        text(&o.stdout)
    );
    // Each pasted plugin is exactly its defaults.
    let loaded = mecbench::suite::load(&suite).expect("loads");
    for (m, (kind, p)) in loaded.suite.methods.iter().zip(&expected) {
        let got = match kind {
            PluginKind::Scheduler => serde_yaml::to_value(&m.scheduler),
            PluginKind::Trajectory => {
                serde_yaml::to_value(&m.learner).map(|v| v["trajectory"].clone())
            }
            PluginKind::Learner => serde_yaml::to_value(&m.learner),
        };
        let mut got = got.expect("serialises");
        assert_eq!(got["kind"].as_str(), Some(p.name));
        if let serde_yaml::Value::Mapping(map) = &mut got {
            map.remove("kind");
        }
        let mut want = (p.defaults)();
        if let serde_yaml::Value::Mapping(map) = &mut want {
            map.remove("kind");
        }
        assert_eq!(got, want, "{kind} {}", p.name);
    }
}

#[test]
fn a_grid_named_by_a_parameter_validates_and_a_colliding_one_says_where() {
    let yaml = "name: g\nseeds: [1]\nenv: {gds: 3, slots: 10}\ngrid:\n  name: \"sa-{scheduler.cooling}\"\n  learner: [{kind: greedy}]\n  scheduler: [{kind: sa, cooling: 0.8}, {kind: sa}]\n";
    let (tmp, suite) = suite_in_tempdir(yaml);
    let o = bench(&["validate", suite.to_str().expect("utf8")]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let names: Vec<String> = mecbench::suite::load(&suite)
        .expect("loads")
        .suite
        .methods
        .iter()
        .map(|m| m.name.clone())
        .collect();
    assert_eq!(names, ["sa-0.8", "sa-0.95"]);
    let clash = write_suite(
        tmp.path(),
        "clash.yaml",
        &yaml.replace("sa-{scheduler.cooling}", "{learner}-{scheduler}"),
    );
    let o = bench(&["validate", clash.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(
        e.contains("clash.yaml:5:3: key `grid.name`: grid members"),
        "{e}"
    );
    assert!(e.contains("here `{scheduler.cooling}`"), "{e}");
}

#[test]
fn validate_and_env_on_the_shipped_suites() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = bench(&[
        "validate",
        root.join("benchmarks/greedy.yaml").to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("16 methods x 5 seeds = 80 cells"),
        "{}",
        text(&o.stdout)
    );
    let o = bench(&[
        "env",
        root.join("benchmarks/greedy.yaml").to_str().expect("utf8"),
    ]);
    let s = text(&o.stdout);
    assert!(s.contains("hover power P(0): 168.48 W"), "{s}");
    assert!(
        s.contains("max-endurance speed (min P(v)): 10.21 m/s"),
        "{s}"
    );
    assert!(s.contains("rate 137.65 Mbit/s"), "{s}");
    let o = bench(&[
        "validate",
        root.join("benchmarks/smoke.yaml").to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
}

/// `bench validate --calibrate` trains the suite's rated learners on their reference workload
/// and prints each one's speed here against the rates' machine: a positive, finite factor for
/// PPO (the only learner of this suite), nothing for the greedy method. Without a flag it
/// measures only a suite that the recorded rates put over 10 minutes.
#[test]
fn validate_calibrates_on_the_suites_learners() {
    let yaml = "name: t\nseeds: [1]\nenv: {preset: paper}\nframework: {eval_episodes: 3, \
                tasks: 5, warmup_iters: 4, generations: 6, iters_per_generation: 2}\nmethods:\n  \
                - {name: P, learner: {kind: ppo}}\n  - {name: G, learner: {kind: greedy, \
                trajectory: {kind: tour}}}\n";
    let (_tmp, suite) = suite_in_tempdir(yaml);
    let o = bench(&["validate", "--calibrate", suite.to_str().expect("utf8")]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    let tail = out
        .split("times this host's speed measured now: ")
        .nth(1)
        .unwrap_or_else(|| panic!("no measured speed: {out}"));
    let (entry, _) = tail
        .split_once(" of the rates' machine")
        .expect("one entry");
    let factor: f64 = entry
        .strip_prefix("ppo ")
        .and_then(|f| f.strip_suffix('x'))
        .and_then(|f| f.parse().ok())
        .unwrap_or_else(|| panic!("one factor, for ppo: {entry}"));
    assert!(factor.is_finite() && factor > 0.0, "{factor}");
    // Without the flag, a suite the recorded rates put under 10 minutes: those rates, and the
    // hint.
    let o = bench(&["validate", suite.to_str().expect("utf8")]);
    assert!(text(&o.stdout).contains("`--calibrate` measures this host"));
    // 2,000 generations: 5 x 4,004 x 2,048 = 41 M training steps, over 10 minutes at any
    // recorded rate: measured by default, not with `--no-calibrate`.
    let long = yaml.replace("generations: 6", "generations: 2000");
    let (_tmp, suite) = suite_in_tempdir(&long);
    let o = bench(&["validate", suite.to_str().expect("utf8")]);
    assert!(
        text(&o.stdout).contains("times this host's speed measured now: ppo "),
        "{}",
        text(&o.stdout)
    );
    let o = bench(&["validate", "--no-calibrate", suite.to_str().expect("utf8")]);
    assert!(text(&o.stdout).contains("`--calibrate` measures this host"));
    let o = bench(&[
        "validate",
        "--calibrate",
        "--no-calibrate",
        suite.to_str().expect("utf8"),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
}

#[test]
fn run_writes_results_and_is_deterministic() {
    let (tmp, suite) = suite_in_tempdir(TINY);
    let a = tmp.path().join("a");
    let b = tmp.path().join("b");
    let oa = run_into(&suite, &a, &["--jobs", "2"]);
    assert_eq!(oa.status.code(), Some(0), "{}", text(&oa.stderr));
    let ob = run_into(&suite, &b, &["--jobs", "1"]);
    assert_eq!(ob.status.code(), Some(0), "{}", text(&ob.stderr));
    for f in [
        "suite.resolved.yaml",
        "runs.jsonl",
        "summary.json",
        "summary.csv",
        "report.md",
    ] {
        assert!(a.join(f).is_file(), "{f} missing");
    }
    // Same seed, same episode, byte for byte (wall time aside), in parallel or not.
    let ra = runs_without_wall_time(&a);
    assert_eq!(ra, runs_without_wall_time(&b));
    assert_eq!(ra.len(), 6);
    // Different seeds differ.
    assert_ne!(ra[0]["objectives"], ra[1]["objectives"]);
    // The table on stdout names every method.
    let s = text(&oa.stdout);
    for m in [
        "tour-sa",
        "circle-fcfs",
        "walk-random",
        "f1 total delay (task-s)",
        "penalised slots",
    ] {
        assert!(s.contains(m), "{m} missing:\n{s}");
    }
    // The resolved suite has every default filled in and can be run again.
    let resolved = std::fs::read_to_string(a.join("suite.resolved.yaml")).expect("resolved");
    assert!(
        resolved.contains("swaps_per_temperature") && resolved.contains("los_a: 4.88"),
        "{resolved}"
    );
    assert!(resolved.contains("git_commit"));
    let c = tmp.path().join("c");
    let oc = run_into(&a.join("suite.resolved.yaml"), &c, &[]);
    assert_eq!(oc.status.code(), Some(0), "{}", text(&oc.stderr));
    assert_eq!(ra, runs_without_wall_time(&c));
}

#[test]
fn a_stopped_run_resumes_keeping_finished_cells() {
    let (tmp, suite) = suite_in_tempdir(TINY);
    let full = tmp.path().join("full");
    assert_eq!(run_into(&suite, &full, &[]).status.code(), Some(0));
    let expect = runs_without_wall_time(&full);

    // Simulate a run stopped after three cells, the fourth cut off mid-write.
    let part = tmp.path().join("part");
    std::fs::create_dir_all(&part).expect("mkdir");
    let lines: Vec<String> = std::fs::read_to_string(full.join("runs.jsonl"))
        .expect("runs")
        .lines()
        .map(String::from)
        .collect();
    let mut partial = lines[..3].join("\n");
    partial.push('\n');
    partial.push_str(&lines[3][..40]);
    std::fs::write(part.join("runs.jsonl"), partial).expect("write");
    std::fs::copy(
        full.join("suite.resolved.yaml"),
        part.join("suite.resolved.yaml"),
    )
    .expect("copy");

    let o = bench(&[
        "run",
        "--resume",
        "--out",
        part.to_str().expect("utf8"),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("3 cells run, 3 kept from before"),
        "{}",
        text(&o.stdout)
    );
    assert!(
        text(&o.stderr).contains("skipped an unreadable record"),
        "{}",
        text(&o.stderr)
    );
    assert_eq!(runs_without_wall_time(&part), expect);
}

#[test]
fn a_plugin_error_found_before_running_is_bad_input() {
    // A circle of radius 600 m around the centre leaves the 1000 m area: caught by the dry check
    // of `bench validate` and `bench run`, exit 2, nothing written.
    let yaml = "name: fail\nseeds: [1]\nmethods:\n  - {name: bad-circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 600}}, scheduler: {kind: fcfs}}\n";
    let (_tmp, out, ran) = run_in_tempdir(yaml, &[]);
    ran.says_on_stderr(2, &["suite.yaml:4:", "methods[0].learner", "radius_m"]);
    assert!(!out.exists());
}
