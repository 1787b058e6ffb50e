//! A cell that fails (a panic, a plugin that breaks its contract) is recorded with its error; the
//! other cells go on, and the run reports the failure.

mod common;

use common::run_suite;
use mecbench::results::CellStatus;
use mecbench::sdk::{QueuedTask, Scheduler, SimRng};
use serde::{Deserialize, Serialize};

/// Panics as soon as it sees a queue of more than two tasks.
#[derive(Debug, Default, Serialize, Deserialize)]
struct Panicky;

#[typetag::serde(name = "test-panicky")]
impl Scheduler for Panicky {
    fn order(&self, q: &[QueuedTask], _b: f64, _r: &mut SimRng, o: &mut Vec<usize>) {
        assert!(q.len() <= 2, "test-panicky saw {} tasks", q.len());
        o.clear();
        o.extend(0..q.len());
    }
}

/// Returns an order that is not a permutation.
#[derive(Debug, Default, Serialize, Deserialize)]
struct Broken;

#[typetag::serde(name = "test-broken")]
impl Scheduler for Broken {
    fn order(&self, q: &[QueuedTask], _b: f64, _r: &mut SimRng, o: &mut Vec<usize>) {
        o.clear();
        o.extend(std::iter::repeat_n(0, q.len()));
    }
}

#[test]
fn failing_cells_are_recorded_and_the_others_finish() {
    mecbench::plugins::linked();
    let yaml = "name: fail
seeds: [1, 2]
env: {gds: 6, slots: 60, area_m: [300, 300]}
framework: {eval_episodes: 1}
methods:
  - {name: panics, learner: {kind: greedy}, scheduler: {kind: test-panicky}}
  - {name: broken, learner: {kind: greedy}, scheduler: {kind: test-broken}}
  - {name: fine, learner: {kind: greedy}, scheduler: {kind: fcfs}}
  - name: broken-td3
    learner: {kind: td3, learning_starts: 10, steps_per_iter: 20, batch_size: 8, hidden: [8]}
    scheduler: {kind: test-broken}
    weight: [0.5, 0.5]
    iterations: 1
";
    let tmp = tempfile::tempdir().expect("tempdir");
    // The run itself completes.
    let out = run_suite(yaml, &tmp.path().join("o"), 2);
    assert_eq!(out.records.len(), 8);
    assert_eq!(out.failed, 2 + 2 + 2);
    let by = |m: &str| {
        out.records
            .iter()
            .filter(|r| r.method == m)
            .collect::<Vec<_>>()
    };
    for r in by("panics") {
        assert_eq!(r.status, CellStatus::Failed);
        assert!(
            r.error
                .as_deref()
                .is_some_and(|e| e.contains("panicked") && e.contains("test-panicky saw")),
            "{:?}",
            r.error
        );
    }
    for r in by("broken") {
        assert!(
            r.error
                .as_deref()
                .is_some_and(|e| e.contains("not a permutation")),
            "{:?}",
            r.error
        );
    }
    // Under a learner too: the episode does not end quietly (which would score the broken
    // scheduler as a cheap one); the cell fails with the simulator's message.
    for r in by("broken-td3") {
        assert_eq!(r.status, CellStatus::Failed);
        assert!(
            r.error.as_deref().is_some_and(|e| e
                .contains("scheduler `test-broken` returned an order that is not a permutation")),
            "{:?}",
            r.error
        );
    }
    for r in by("fine") {
        assert_eq!(r.status, CellStatus::Ok);
        assert!(r.objectives.as_ref().is_some_and(|o| o.completed > 0.0));
    }
    // Every finished and failed cell is on disk.
    let (on_disk, _) =
        mecbench::results::read_runs(&tmp.path().join("o/runs.jsonl")).expect("read");
    assert_eq!(on_disk, out.records);
    let summary = &out.summary.methods;
    assert_eq!((summary[0].seeds_ok, summary[0].seeds_failed), (0, 2));
    assert_eq!((summary[2].seeds_ok, summary[2].seeds_failed), (2, 0));
}
