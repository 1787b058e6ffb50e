//! The hypervolume reference of a UAV-MEC cell is its feasible box, fixed by the problem: a
//! method's hypervolume does not depend on the other methods of the run.

mod common;

use common::run_suite;
use mecbench::results::reference::share_reference;
use mecbench::results::{CellRecord, CellStatus, FrontMember};
use std::path::Path;

fn member(f1: f64, f2: f64) -> FrontMember {
    FrontMember {
        objectives: vec![f1, f2],
        returns: vec![],
        weight: vec![0.5, 0.5],
        generation: 0,
        policy: None,
        label: None,
    }
}

fn suite(extra: &str) -> mecbench::suite::Suite {
    mecbench::plugins::linked();
    let yaml = format!(
        "name: ref\nseeds: [1]\n{extra}methods:\n  - {{name: a, learner: {{kind: greedy}}}}\n"
    );
    mecbench::suite::parse(&yaml, Path::new("suite.yaml"))
        .expect("parses")
        .suite
}

#[test]
fn hypervolume_and_fraction_against_the_box_hand_worked() {
    // Front (2, 6), (4, 3) in the box [8, 10]: (4 - 2) x (10 - 6) + (8 - 4) x (10 - 3) = 8 + 28
    // = 36, of a box of 80: 0.45.
    let rec = CellRecord {
        method: "a".into(),
        seed: 1,
        status: CellStatus::Ok,
        front: vec![member(2.0, 6.0), member(4.0, 3.0)],
        feasible_box: Some([8.0, 10.0]),
        ..CellRecord::default()
    };
    // A record without a box (written before it existed) keeps the suite rule: the worst cost
    // of the boxless fronts plus 10% of their range: (5 + 0.1 x 4, 7 + 0.1 x 6) = (5.4, 7.6).
    let old = CellRecord {
        method: "b".into(),
        front: vec![member(1.0, 7.0), member(5.0, 1.0)],
        ..rec.clone()
    };
    let old = CellRecord {
        feasible_box: None,
        ..old
    };
    let mut records = vec![rec.clone(), old.clone()];
    share_reference(&suite(""), &mut records);
    assert_eq!(records[0].hypervolume, Some(36.0));
    assert_eq!(records[0].hv_fraction, Some(0.45));
    assert_eq!(records[0].reference_point, vec![8.0, 10.0]);
    let r = &records[1].reference_point;
    assert!(
        (r[0] - 5.4).abs() < 1e-12 && (r[1] - 7.6).abs() < 1e-12,
        "{r:?}"
    );
    // (5 - 1) x (7.6 - 7) + (5.4 - 5) x (7.6 - 1) = 2.4 + 2.64 = 5.04.
    assert!((records[1].hypervolume.expect("hv") - 5.04).abs() < 1e-12);
    assert_eq!(records[1].hv_fraction, None);
    // framework.reference overrides the box; the fraction is then of [0, reference]:
    // (10 - 2) x (20 - 6) + (10 - 4) x (6 - 3) = 112 + 18 = 130, of 200: 0.65.
    let mut records = vec![rec];
    share_reference(&suite("framework: {reference: [10, 20]}\n"), &mut records);
    assert_eq!(records[0].hypervolume, Some(130.0));
    assert_eq!(records[0].hv_fraction, Some(0.65));
    // A record of format 1 without the box still reads.
    let line = r#"{"format":1,"method":"m","seed":1,"status":"ok","config_hash":"x","learner":null,"scheduler":null,"env_steps":0,"wall_s":0.0,"steps_per_s":0.0}"#;
    let back: CellRecord = serde_json::from_str(line).expect("old record reads");
    assert_eq!(back.feasible_box, None);
    assert_eq!(back.hv_fraction, None);
}

/// A record's hypervolume, its fraction and its box.
type Measured = (Option<f64>, Option<f64>, Option<[f64; 2]>);

const TINY: &str = "name: drop
seeds: [1, 2]
env: {gds: 3, slots: 30}
framework: {eval_episodes: 2}
methods:
  - {name: circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 200}}, scheduler: {kind: fcfs}}
  - {name: tour, learner: {kind: greedy, trajectory: {kind: tour}}, scheduler: {kind: fcfs}}
";

#[test]
fn dropping_a_method_leaves_the_others_hypervolume_alone() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let both = run_suite(TINY, &tmp.path().join("both"), 2);
    let one_yaml = TINY
        .lines()
        .filter(|l| !l.contains("name: tour"))
        .collect::<Vec<_>>()
        .join("\n");
    let one = run_suite(&one_yaml, &tmp.path().join("one"), 2);
    let circle = |recs: &[CellRecord]| -> Vec<Measured> {
        recs.iter()
            .filter(|r| r.method == "circle")
            .map(|r| (r.hypervolume, r.hv_fraction, r.feasible_box))
            .collect()
    };
    assert_eq!(circle(&both.records).len(), 2);
    assert_eq!(circle(&both.records), circle(&one.records));
    let env = mecbench::sdk::EnvConfig {
        gds: 3,
        slots: 30,
        ..Default::default()
    };
    let f2_box = mecbench::sdk::env::max_episode_energy_j(&env).expect("bound");
    for r in &both.records {
        let bx = r.feasible_box.expect("box");
        let o = r.objectives.as_ref().expect("objectives");
        // The box bounds every policy of the cell, and the seed's methods share it.
        assert_eq!(bx[1], f2_box);
        assert!(
            o.f1_task_s <= bx[0] && o.f2_j < bx[1],
            "{} {:?}",
            r.method,
            bx
        );
        let fraction = r.hv_fraction.expect("fraction");
        assert!((0.0..1.0).contains(&fraction));
        assert_eq!(fraction, r.hypervolume.expect("hv") / (bx[0] * bx[1]));
    }
    // The tour serves tasks: its point lies inside the box.
    assert!(both
        .records
        .iter()
        .any(|r| r.method == "tour" && r.hv_fraction > Some(0.0)));
}
