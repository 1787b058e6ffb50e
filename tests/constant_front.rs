//! The `constant` learner: a constant action flown through the environment's regular action
//! (`action: gd-speed` here), one front member per listed value, each member's objectives those
//! of the environment stepped by hand with that action.

mod common;

use common::{bench, run_in_tempdir, run_suite, suite_in_tempdir, text, validate_refuses};
use mecbench::results::CellRecord;
use mecbench::sdk::env::UavMecEnv;
use mecbench::suite::{cells, parse};
use std::path::Path;

/// A small `learnable-gd` env under `gd_rank: tour`; a2 listed, a1 = -1 (the tour's next GD),
/// a3 = 1 (every eligible GD uploads).
const FRONT: &str = "name: cfront
seeds: [2]
env: {preset: learnable-gd, gd_rank: tour, gds: 4, slots: 40}
framework: {eval_episodes: 2}
methods:
  - {name: const-front, learner: {kind: constant, action: [-1, [-1, -0.2, 0.6, 1], 1]}, scheduler: {kind: sa}}
  - {name: const-one, learner: {kind: constant, action: [-1, 0.6, 1]}, scheduler: {kind: sa}}
";

fn record<'a>(records: &'a [CellRecord], method: &str) -> &'a CellRecord {
    records
        .iter()
        .find(|r| r.method == method)
        .unwrap_or_else(|| panic!("no record of {method}"))
}

/// The mean (f1, f2) over the cell's `episodes` evaluation episodes of its env stepped by hand
/// with the constant action `a` (the cell's map, episodes and scheduler).
fn by_hand(method: &str, episodes: usize, a: [f64; 3]) -> [f64; 2] {
    mecbench::plugins::linked();
    let suite = parse(FRONT, Path::new("suite.yaml")).expect("suite").suite;
    let all = cells(&suite);
    let cell = all
        .iter()
        .find(|c| c.method.name == method)
        .expect("the cell");
    let mut env = UavMecEnv::new(&cell.env, cell.map_seed(), cell.method.scheduler.clone());
    let (mut f1, mut f2) = (Vec::new(), Vec::new());
    for e in 0..episodes {
        env.reset(cell.eval_seed(e));
        while !env.is_done() {
            env.step(a).expect("step");
        }
        f1.push(env.stats().f1_task_s);
        f2.push(env.stats().f2_j);
    }
    let n = episodes as f64;
    [f1.iter().sum::<f64>() / n, f2.iter().sum::<f64>() / n]
}

#[test]
fn each_member_is_the_env_stepped_by_hand_with_its_action_bit_for_bit() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = run_suite(FRONT, &tmp.path().join("out"), 2);
    assert_eq!(out.failed, 0);
    let front = record(&out.records, "const-front");
    let labels: Vec<&str> = front
        .front
        .iter()
        .map(|m| m.label.as_deref().expect("label"))
        .collect();
    assert_eq!(labels, ["a2 = -1", "a2 = -0.2", "a2 = 0.6", "a2 = 1"]);
    for (m, a2) in front.front.iter().zip([-1.0, -0.2, 0.6, 1.0]) {
        let want = by_hand("const-front", 2, [-1.0, a2, 1.0]);
        assert_eq!(
            m.objectives.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            want.map(f64::to_bits),
            "a2 = {a2}"
        );
    }
    // The single policy is the front's member of the same action.
    let one = record(&out.records, "const-one");
    let o = one.objectives.as_ref().expect("objectives");
    assert_eq!(vec![o.f1_task_s, o.f2_j], front.front[2].objectives);
    assert_eq!(one.front.len(), 1);
    // No training: evaluation steps only (4 members x 2 episodes x 40 slots).
    assert_eq!(front.env_steps, 4 * 2 * 40);
    assert_eq!(front.train_iterations, 0);
}

/// `bench validate` on a suite whose first method has `learner`; its stderr.
fn validate_error(learner: &str) -> String {
    let yaml = format!(
        "name: bad\nseeds: [1]\nenv: {{preset: learnable-gd, gds: 3, slots: 20}}\nmethods:\n  - {{name: c, learner: {learner}, scheduler: {{kind: fcfs}}}}\n"
    );
    validate_refuses(&yaml)
}

#[test]
fn bad_actions_are_errors_that_name_the_key() {
    for (learner, says) in [
        ("{kind: constant, action: []}", "`action` is an empty list"),
        (
            "{kind: constant, action: [-1, [], 1]}",
            "`action` entry `a2` is an empty list",
        ),
        (
            "{kind: constant, action: [[-1, 0], [0, 1], 1]}",
            "`action` entries a1 and a2 both list values",
        ),
        (
            "{kind: constant, action: [-1, .nan, 1]}",
            "`action` entry a2 is NaN",
        ),
        (
            "{kind: constant, action: [-1, [0, .inf], 1]}",
            "`action` entry a2 is inf",
        ),
        (
            "{kind: constant, action: [-1, 1.5, 1]}",
            "`action` entry a2 is 1.5: every value must lie in [-1, 1]",
        ),
        (
            "{kind: constant, action: [-1, [0, 1]]}",
            "`action` has 2 entries but the environment's action has 3",
        ),
        ("{kind: constant, speed: 1}", "unknown field `speed`"),
    ] {
        let e = validate_error(learner);
        assert!(
            e.contains("methods[0].learner") && e.contains(says),
            "{learner}: {e}"
        );
    }
    // A front takes no weight.
    let yaml = "name: bad\nseeds: [1]\nenv: {preset: learnable-gd, gds: 3, slots: 20}\nmethods:\n  - {name: c, weight: [0.5, 0.5], learner: {kind: constant, action: [-1, [0, 1], 1]}, scheduler: {kind: fcfs}}\n";
    let (_tmp, suite) = suite_in_tempdir(yaml);
    let o = bench(&["validate", suite.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("takes no `weight`"),
        "{}",
        text(&o.stderr)
    );
}

#[test]
fn a_suite_with_a_constant_front_runs_through_the_cli_and_reports_its_front() {
    let yaml = "name: cfront-cli
seeds: [1, 2]
env: {preset: learnable-gd, gd_rank: tour, gds: 3, slots: 20}
framework: {eval_episodes: 1}
methods:
  - {name: const-speeds, learner: {kind: constant, action: [-1, [-1, -0.6, -0.2, 0.2, 0.6, 1], 1]}, scheduler: {kind: sa}}
  - {name: greedy-tour, learner: {kind: greedy, trajectory: {kind: tour}}, scheduler: {kind: sa}}
";
    let (_tmp, out, ran) = run_in_tempdir(yaml, &[]);
    ran.says_on_stderr(0, &[]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary"))
            .expect("json");
    let m = &summary["methods"][0];
    assert_eq!(m["method"], "const-speeds");
    assert_eq!(m["seeds_ok"], 2);
    assert_eq!(m["metrics"]["front_size"]["mean"], serde_json::json!(6.0));
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(md.contains("const-speeds"), "{md}");
    // `bench list` shows the plugin.
    let o = bench(&["list", "learner", "constant"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert!(
        text(&o.stdout).contains("kind: constant"),
        "{}",
        text(&o.stdout)
    );
    assert!(text(&o.stdout).contains("action:"), "{}", text(&o.stdout));
}
