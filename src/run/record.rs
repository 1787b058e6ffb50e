//! A cell's record, built from what the cell computed: its [`CellOutcome`] (the shown policy's
//! objectives, returns and trajectory; its front; its training) or its [`CellError`].

use super::outcome::{CellError, CellOutcome, PolicyRun};
use crate::results::{CellRecord, CellStatus, FrontMember, MapRecord, Objectives};
use crate::suite::{Cell, Suite};
use mecbench_sdk::env::{feasible_box, EnvKind};
use mecbench_sdk::UavMecEnv;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The record of `cell`, which ran `wall_s` seconds to `result`.
pub(super) fn cell_record(
    suite: &Suite,
    cell: &Cell,
    result: Result<CellOutcome, CellError>,
    wall_s: f64,
) -> CellRecord {
    let base = CellRecord {
        method: cell.method.name.clone(),
        seed: cell.seed,
        config_hash: cell.hash.clone(),
        learner: serde_json::to_value(&cell.method.learner).unwrap_or_default(),
        scheduler: serde_json::to_value(&cell.method.scheduler).unwrap_or_default(),
        weight: cell.method.weight_for(cell.env.num_objectives()),
        wall_s,
        ..CellRecord::default()
    };
    match result {
        Ok(outcome) => outcome_record(suite, cell, outcome, base),
        Err(e) => CellRecord {
            status: CellStatus::Failed,
            error: Some(e.to_string()),
            ..base
        },
    }
}

/// The record of a finished cell: `base` (its identity) filled in from `outcome`.
fn outcome_record(
    suite: &Suite,
    cell: &Cell,
    outcome: CellOutcome,
    base: CellRecord,
) -> CellRecord {
    let objectives = {
        let run = outcome.shown();
        (!run.episodes.is_empty()).then(|| Objectives::mean_of(&run.episodes))
    };
    // The box of the cell's evaluation episodes (UAV-MEC without drain only).
    let feasible_box = feasible_box(
        &cell.env,
        cell.map_seed(),
        &cell.eval_seeds(suite.framework.eval_episodes),
        cell.method.scheduler.clone(),
    );
    let base = CellRecord {
        feasible_box,
        map: map_of(cell),
        ..base
    };
    match outcome {
        CellOutcome::Single(s) => {
            // A single policy is a front of one point.
            let front = objectives
                .as_ref()
                .map(|o| FrontMember {
                    objectives: vec![o.f1_task_s, o.f2_j],
                    returns: s.run.returns.clone(),
                    weight: base.weight.clone(),
                    generation: 0,
                    policy: None,
                    label: None,
                })
                .into_iter()
                .collect();
            let record = CellRecord { front, ..base };
            let record = match s.training {
                Some(t) => CellRecord {
                    weighted_return_before: Some(dot(&record.weight, &t.returns_before)),
                    returns_before: Some(t.returns_before),
                    train_iterations: t.iterations,
                    train_curve: t.curve,
                    ..record
                },
                None => record,
            };
            with_run(record, s.run, objectives, s.env_steps)
        }
        CellOutcome::HeuristicFront(h) => {
            let record = CellRecord {
                front: h.members,
                balanced: Some(h.balanced),
                ..base
            };
            with_run(record, h.run, objectives, h.env_steps)
        }
        CellOutcome::FrameworkFront(f) => {
            let record = CellRecord {
                front: f.front,
                interpolated_front: f.interpolated,
                clusters: f.clusters,
                balanced: Some(f.balanced),
                generations: f.generations,
                train_iterations: f.iterations,
                ..base
            };
            with_run(record, f.run, objectives, f.env_steps)
        }
    }
}

/// The cell's map (UAV-MEC only): the GD positions of its map seed and the coverage radius.
pub(crate) fn map_of(cell: &Cell) -> Option<MapRecord> {
    if cell.env.kind != EnvKind::UavMec {
        return None;
    }
    let env = UavMecEnv::new(&cell.env, cell.map_seed(), cell.method.scheduler.clone());
    Some(MapRecord {
        gds: env.gd_positions().iter().map(|p| [p.x, p.y]).collect(),
        coverage_radius_m: env.physics().coverage_radius_m,
    })
}

/// `record` with the shown policy's run, its objectives and the cell's steps.
fn with_run(
    record: CellRecord,
    run: PolicyRun,
    objectives: Option<Objectives>,
    env_steps: u64,
) -> CellRecord {
    CellRecord {
        objectives,
        weighted_return: dot(&record.weight, &run.returns),
        returns: run.returns,
        episodes: run.episodes,
        trajectory: run.trajectory,
        env_steps,
        steps_per_s: env_steps as f64 / record.wall_s.max(1e-9),
        ..record
    }
}
