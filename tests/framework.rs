//! The evolutionary framework through the harness, on a tiny UAV-MEC instance: EP is
//! non-dominated at every generation, its hypervolume never decreases, the population respects
//! the performance buffer, the balanced policy is an EP member, EP policies are saved, every
//! method shares one reference point, and a run is reproducible in parallel or not.

mod common;

use common::run_suite;

use mecbench::results::{CellRecord, CellStatus};
use std::path::Path;

const TINY: &str = "name: tiny-emo
seeds: [1, 2]
env: {gds: 3, area_m: [300, 300], slots: 20}
framework: {eval_episodes: 1, tasks: 3, warmup_iters: 2, generations: 3, iters_per_generation: 2,
            buffer_bins: 2, buffer_size: 1, clusters: 2}
methods:
  - {name: tdl, learner: {kind: tdl, steps_per_iter: 64, epochs: 2, minibatch_size: 32, hidden: [8]}, scheduler: {kind: sa}}
  - {name: sac, learner: {kind: sac, learning_starts: 10, steps_per_iter: 20, batch_size: 8, hidden: [8]}}
  - {name: greedy-tour, learner: {kind: greedy}}
";

fn run(jobs: usize, dir: &Path) -> mecbench::run::RunOutcome {
    run_suite(TINY, dir, jobs)
}

/// Minimisation dominance, written out again here so the test does not trust the module.
fn dominates(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| x <= y) && a.iter().zip(b).any(|(x, y)| x < y)
}

fn non_dominated(front: &[Vec<f64>]) -> bool {
    front.iter().all(|p| !front.iter().any(|q| dominates(q, p)))
}

fn check_framework_record(r: &CellRecord, dir: &Path) {
    assert_eq!(r.status, CellStatus::Ok, "{:?}", r.error);
    // Warm-up plus three generations.
    assert_eq!(r.generations.len(), 4, "{}", r.method);
    let mut last_hv = f64::NEG_INFINITY;
    for (g, gen) in r.generations.iter().enumerate() {
        assert_eq!(gen.generation, g);
        assert!(!gen.front.is_empty());
        assert!(non_dominated(&gen.front), "{} generation {g}", r.method);
        // EP only ever gains dominance: its hypervolume against one reference never falls.
        assert!(
            gen.hypervolume >= last_hv,
            "{} generation {g}: {} after {last_hv}",
            r.method,
            gen.hypervolume
        );
        last_hv = gen.hypervolume;
        // 3 tasks after the warm-up; at most 2 bins x 1 member afterwards.
        if g == 0 {
            assert_eq!(gen.population, 3);
        } else {
            assert!((1..=2).contains(&gen.population), "{}", gen.population);
        }
        assert_eq!(gen.best_weighted_cost.len(), 3);
    }
    // The record's front is the last EP; the balanced policy is one of its members, and the
    // record's objectives are that policy's (re-evaluated on the same episodes).
    let last: Vec<Vec<f64>> = r.front.iter().map(|m| m.objectives.clone()).collect();
    assert_eq!(&last, &r.generations[3].front);
    let b = r.balanced.expect("balanced policy");
    let o = r.objectives.as_ref().expect("objectives");
    assert_eq!(r.front[b].objectives, vec![o.f1_task_s, o.f2_j]);
    assert_eq!(r.clusters.len(), r.front.len());
    assert!(!r.interpolated_front.is_empty());
    assert_eq!(r.hypervolume, Some(last_hv));
    // Every EP policy was saved.
    for m in &r.front {
        let p = dir.join(m.policy.as_ref().expect("saved policy"));
        assert!(
            p.join("agent.json").exists() || p.join("state.json").exists(),
            "{p:?}"
        );
    }
}

#[test]
fn the_framework_builds_a_front_reproducibly() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let a = run(2, &tmp.path().join("a"));
    let b = run(1, &tmp.path().join("b"));
    assert_eq!(a.failed, 0);
    assert_eq!(a.records.len(), 6);
    for r in &a.records {
        if r.method == "greedy-tour" {
            // A greedy method is one point.
            assert_eq!(r.front.len(), 1);
            assert!(r.generations.is_empty());
            assert!(r.hypervolume.unwrap_or(0.0) > 0.0);
        } else {
            check_framework_record(r, &tmp.path().join("a"));
        }
    }
    // One reference point per seed: the seed's feasible box, shared by all its methods.
    for r in &a.records {
        let bx = r.feasible_box.expect("a UAV-MEC cell has a box");
        assert_eq!(r.reference_point, bx.to_vec(), "{}", r.method);
        let first = a.records.iter().find(|x| x.seed == r.seed).expect("seed");
        assert_eq!(first.feasible_box, Some(bx), "{}", r.method);
    }
    // Same seed, same fronts and curves, in parallel or not (wall times aside).
    for (x, y) in a.records.iter().zip(&b.records) {
        assert_eq!(x.front, y.front, "{}", x.method);
        assert_eq!(x.objectives, y.objectives, "{}", x.method);
        let strip = |r: &CellRecord| {
            r.generations
                .iter()
                .map(|g| (g.front.clone(), g.best_weighted_cost.clone(), g.env_steps))
                .collect::<Vec<_>>()
        };
        assert_eq!(strip(x), strip(y), "{}", x.method);
    }
    // Different seeds differ.
    let tdl = |seed: u64| {
        a.records
            .iter()
            .find(|r| r.method == "tdl" && r.seed == seed)
            .expect("record")
    };
    assert_ne!(tdl(1).front, tdl(2).front);
    // A saved EP policy loads back and, evaluated as the harness does, gives the costs its
    // front member records.
    let loaded = mecbench::suite::parse(TINY, Path::new("tiny.yaml")).expect("suite parses");
    let suite = &loaded.suite;
    let cells = mecbench::suite::cells(suite);
    for method in ["tdl", "sac"] {
        let cell = cells
            .iter()
            .find(|c| c.method.name == method && c.seed == 2)
            .expect("cell");
        let rec = a
            .records
            .iter()
            .find(|r| r.method == method && r.seed == 2)
            .expect("record");
        let b = rec.balanced.expect("balanced");
        let ctx = mecbench::suite::build_context(&cell.env, suite.device, &cell.method, 99);
        let mut agent = match cell.method.learner.build(&ctx).expect("build") {
            mecbench::sdk::LearnerInstance::Agent(a) => a,
            _ => panic!("{method} is a learner"),
        };
        let path = a.dir.join(rec.front[b].policy.as_ref().expect("policy"));
        agent.load(&path).expect("load");
        let (costs, _) = mecbench::run::evaluate_policy(suite, cell, agent.as_mut());
        assert_eq!(costs, rec.front[b].objectives, "{method}");
    }
    // The summary has the front columns.
    let md = std::fs::read_to_string(a.dir.join("report.md")).expect("report.md");
    assert!(
        md.contains("hypervolume") && md.contains("front size"),
        "{md}"
    );
}
