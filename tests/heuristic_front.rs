//! Heuristic fronts: a greedy method whose trajectory lists the values of one parameter is one
//! method with one front member per value, each evaluated exactly as a single greedy method.

mod common;

use common::{bench, run_suite, suite_in_tempdir, text, validate_refuses};
use mecbench::results::CellRecord;
use std::path::Path;

/// A tiny env; the front and the three single methods it must reproduce, on one seed.
const FRONT: &str = "name: hfront
seeds: [3]
env: {gds: 3, slots: 20}
framework: {eval_episodes: 2}
methods:
  - {name: tour-front, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: [5, 10, 20]}}, scheduler: {kind: sa}}
  - {name: tour-5, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: 5}}, scheduler: {kind: sa}}
  - {name: tour-10, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: 10}}, scheduler: {kind: sa}}
  - {name: tour-20, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: 20}}, scheduler: {kind: sa}}
";

fn record<'a>(records: &'a [CellRecord], method: &str) -> &'a CellRecord {
    records
        .iter()
        .find(|r| r.method == method)
        .unwrap_or_else(|| panic!("no record of {method}"))
}

#[test]
fn front_members_are_the_single_greedy_methods_bit_for_bit() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = run_suite(FRONT, &tmp.path().join("out"), 2);
    assert_eq!(out.failed, 0);
    let front = record(&out.records, "tour-front");
    assert_eq!(front.front.len(), 3);
    for (m, (single, label)) in front.front.iter().zip([
        ("tour-5", "speed_mps = 5"),
        ("tour-10", "speed_mps = 10"),
        ("tour-20", "speed_mps = 20"),
    ]) {
        let s = record(&out.records, single);
        let o = s.objectives.as_ref().expect("objectives");
        // Bit for bit: the same episodes, the same policy streams.
        assert_eq!(m.objectives, vec![o.f1_task_s, o.f2_j], "{label}");
        assert_eq!(m.returns, s.returns, "{label}");
        assert_eq!(m.label.as_deref(), Some(label));
        assert_eq!(s.front[0].objectives, m.objectives);
        assert_eq!(s.front[0].label, None);
    }
    // The cell's objectives and episodes are those of the balanced member, by the framework's
    // rule (nearest the ideal point after min-max normalisation).
    let points: Vec<Vec<f64>> = front.front.iter().map(|m| m.objectives.clone()).collect();
    let b = mecbench::pareto::balanced(&points).expect("balanced");
    assert_eq!(front.balanced, Some(b));
    let single = ["tour-5", "tour-10", "tour-20"][b];
    let s = record(&out.records, single);
    assert_eq!(front.objectives, s.objectives);
    assert_eq!(front.episodes, s.episodes);
    assert_eq!(front.trajectory, s.trajectory);
    // Three times the evaluation steps of one single method.
    assert_eq!(front.env_steps, 3 * s.env_steps);
    // The hypervolume is the front's against the cell's box, which every method of the seed
    // shares; a front holds at least the hypervolume of each of its members.
    let bx = front.feasible_box.expect("box");
    assert_eq!(
        front.hypervolume,
        Some(mecbench::pareto::hypervolume(&points, &bx).expect("hv"))
    );
    for single in ["tour-5", "tour-10", "tour-20"] {
        let s = record(&out.records, single);
        assert_eq!(s.feasible_box, Some(bx));
        assert!(front.hypervolume >= s.hypervolume, "{single}");
    }
    // The summary: a front of 3.
    let m = out
        .summary
        .methods
        .iter()
        .find(|m| m.method == "tour-front")
        .expect("summary");
    assert_eq!(m.metrics["front_size"].mean, 3.0);
    assert_eq!(
        m.metrics["hv_fraction"].mean,
        front.hv_fraction.expect("fraction")
    );
}

#[test]
fn the_field_metrics_of_a_front_and_of_its_own_members() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let dir = tmp.path().join("out");
    let out = run_suite(FRONT, &dir, 2);
    assert_eq!(out.failed, 0);
    let front = record(&out.records, "tour-front");
    let bx = front.feasible_box.expect("box");
    let points: Vec<Vec<f64>> = front.front.iter().map(|m| m.objectives.clone()).collect();
    // Cardinality counts the non-dominated members; front size (the front's length) all 3.
    assert_eq!(
        front.cardinality,
        Some(mecbench::pareto::cardinality(&points).expect("valid"))
    );
    // The seed's reference front is the union of the 4 fronts; the singles are the front's own
    // members bit for bit, so it is the front's non-dominated points: the front loses nothing
    // under any weight and is at distance 0 from every reference point.
    assert_eq!(front.max_utility_loss, Some(0.0));
    assert_eq!(front.igd, Some(0.0));
    for single in ["tour-5", "tour-10", "tour-20"] {
        let s = record(&out.records, single);
        assert_eq!(s.cardinality, Some(1), "{single}");
        // One point p over the 50 weights (t, 1 - t), t = i/49, whose mean is (0.5, 0.5):
        // EU = -(0.5 p1 / f1_box + 0.5 p2 / f2_box).
        let p = &s.front[0].objectives;
        let eu = -(0.5 * p[0] / bx[0] + 0.5 * p[1] / bx[1]);
        let got = s.expected_utility.expect("eu");
        assert!((got - eu).abs() < 1e-12, "{single}: {got} vs {eu}");
        // A front holds at least the utility of each of its members.
        assert!(front.expected_utility.expect("eu") >= got, "{single}");
        assert!(s.max_utility_loss.expect("mul") >= 0.0, "{single}");
        assert!(s.igd.expect("igd") >= 0.0, "{single}");
    }
    // `bench report` makes the same numbers again from runs.jsonl.
    let before = std::fs::read_to_string(dir.join("summary.json")).expect("summary");
    let o = bench(&["report", dir.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    let after = std::fs::read_to_string(dir.join("summary.json")).expect("summary");
    let v: serde_json::Value = serde_json::from_str(&after).expect("json");
    assert_eq!(
        v["methods"][0]["metrics"]["igd"]["mean"],
        serde_json::json!(0.0)
    );
    assert_eq!(before, after);
}

#[test]
fn the_list_round_trips_through_the_resolved_suite_and_the_record() {
    mecbench::plugins::linked();
    let loaded = mecbench::suite::parse(FRONT, Path::new("suite.yaml")).expect("parses");
    let learner = serde_json::to_value(&loaded.suite.methods[0].learner).expect("json");
    assert_eq!(learner["trajectory"]["kind"], "tour");
    assert_eq!(
        learner["trajectory"]["speed_mps"],
        serde_json::json!([5, 10, 20])
    );
    // A scalar serialises as before: the trajectory with its defaults.
    let scalar = serde_json::to_value(&loaded.suite.methods[2].learner).expect("json");
    assert_eq!(
        scalar,
        serde_json::json!({"kind": "greedy", "trajectory": {"kind": "tour", "speed_mps": 10.0}})
    );
    // suite.resolved.yaml reads back to the same learner.
    let resolved = loaded.suite.to_resolved_yaml();
    let again = mecbench::suite::parse(&resolved, Path::new("suite.resolved.yaml"))
        .expect("resolved parses");
    for (a, b) in loaded.suite.methods.iter().zip(&again.suite.methods) {
        assert_eq!(
            serde_json::to_value(&a.learner).expect("json"),
            serde_json::to_value(&b.learner).expect("json")
        );
    }
    // A centre is one value, not a list of two.
    let one = FRONT.replace(
        "{kind: tour, speed_mps: [5, 10, 20]}",
        "{kind: circle, centre_m: [500, 500], radius_m: 200}",
    );
    let loaded = mecbench::suite::parse(&one, Path::new("suite.yaml")).expect("parses");
    let ctx = mecbench::suite::build_context(
        &loaded.suite.env,
        loaded.suite.device,
        &loaded.suite.methods[0],
        0,
    );
    assert!(matches!(
        loaded.suite.methods[0].learner.build(&ctx),
        Ok(mecbench::sdk::LearnerInstance::Heuristic(_))
    ));
    // ... and a list of centres is a front.
    let two = FRONT.replace(
        "{kind: tour, speed_mps: [5, 10, 20]}",
        "{kind: circle, centre_m: [[400, 400], [500, 500]], radius_m: 200}",
    );
    let loaded = mecbench::suite::parse(&two, Path::new("suite.yaml")).expect("parses");
    match loaded.suite.methods[0].learner.build(&ctx) {
        Ok(mecbench::sdk::LearnerInstance::HeuristicFront(v)) => {
            let labels: Vec<&str> = v.iter().map(|(l, _)| l.as_str()).collect();
            assert_eq!(labels, ["centre_m = [400,400]", "centre_m = [500,500]"]);
        }
        other => panic!("expected a front, got {other:?}"),
    }
}

/// `bench validate` on a suite whose first method has `learner`; its stderr.
fn validate_error(learner: &str) -> String {
    let yaml = format!(
        "name: bad\nseeds: [1]\nenv: {{gds: 3, slots: 20}}\nmethods:\n  - {{name: g, learner: {learner}, scheduler: {{kind: fcfs}}}}\n"
    );
    validate_refuses(&yaml)
}

#[test]
fn two_lists_an_empty_list_and_a_bad_value_are_errors() {
    let e = validate_error(
        "{kind: greedy, trajectory: {kind: circle, radius_m: [100, 200], speed_mps: [5, 10]}}",
    );
    assert!(
        e.contains("suite.yaml:5:")
            && e.contains("methods[0].learner.trajectory")
            && e.contains("`radius_m` and `speed_mps` both list values"),
        "{e}"
    );
    let e = validate_error("{kind: greedy, trajectory: {kind: tour, speed_mps: []}}");
    assert!(
        e.contains("methods[0].learner.trajectory")
            && e.contains("`speed_mps` is an empty list: give at least one value"),
        "{e}"
    );
    // Each value gets the trajectory's own validation.
    let e = validate_error("{kind: greedy, trajectory: {kind: tour, speed_mps: [5, -1]}}");
    assert!(
        e.contains("speed_mps = -1 (value 2 of 2)") && e.contains("must be"),
        "{e}"
    );
    // A front takes no weight.
    let yaml = "name: bad\nseeds: [1]\nenv: {gds: 3, slots: 20}\nmethods:\n  - {name: g, weight: [0.5, 0.5], learner: {kind: greedy, trajectory: {kind: tour, speed_mps: [5, 10]}}, scheduler: {kind: fcfs}}\n";
    let (_tmp, suite) = suite_in_tempdir(yaml);
    let o = bench(&["validate", suite.to_str().expect("utf8")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o.stderr).contains("takes no `weight`"),
        "{}",
        text(&o.stderr)
    );
}
