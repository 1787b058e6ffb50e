//! One cell, start to end: its learner is built and run as one of the three kinds of method
//! (a heuristic policy, a heuristic front, an agent trained under a fixed weight, or an agent
//! through the framework), giving a [`CellOutcome`] or a [`CellError`]; [`execute`] times it,
//! catches a panic and turns the result into the cell's record.

use super::evaluate::{evaluate_agent, evaluate_front, evaluate_heuristic};
use super::outcome::{
    CellError, CellOutcome, FrameworkFront, HeuristicFront, PolicyRun, SinglePolicy, Training,
};
use super::record::cell_record;
use super::CellBar;
use crate::framework::{emo, EmoHooks, EmoSettings, PolicyEval};
use crate::results::CellRecord;
use crate::suite::{build_context, Cell, Suite};
use mecbench_sdk::env::{feasible_box, EnvKind};
use mecbench_sdk::mo::{Pendulum, UavMecMoEnv};
use mecbench_sdk::VecEnv;
use mecbench_sdk::{Agent, EnvFactory, HeuristicPolicy, LearnerInstance, MoEnv, PluginError};
use std::panic::AssertUnwindSafe;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// One cell to run: the suite it belongs to, the cell, its line to the reporter, and the
/// folder its framework policies are saved under (none: not saved).
#[derive(Clone, Copy)]
pub(super) struct Job<'a> {
    pub suite: &'a Suite,
    pub cell: &'a Cell,
    pub bar: &'a CellBar<'a>,
    pub policy_dir: Option<&'a Path>,
}

/// Runs the job's cell, catching a panic, and returns its record (failed when the cell failed).
pub(super) fn execute(job: Job<'_>) -> CellRecord {
    let start = Instant::now();
    let result = std::panic::catch_unwind(AssertUnwindSafe(|| run_cell(job))).unwrap_or_else(|p| {
        let msg = p
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "unknown panic".into());
        Err(CellError::Panicked(msg))
    });
    cell_record(job.suite, job.cell, result, start.elapsed().as_secs_f64())
}

/// Builds the cell's learner and runs it as its kind of method says.
fn run_cell(job: Job<'_>) -> Result<CellOutcome, CellError> {
    let Job {
        suite, cell, bar, ..
    } = job;
    let ctx = build_context(&cell.env, suite.device, &cell.method, cell.seed);
    let n_eval = suite.framework.eval_episodes;
    match cell.method.learner.build(&ctx)? {
        LearnerInstance::Heuristic(mut policy) => {
            let run = evaluate_heuristic(cell, n_eval, policy.as_mut(), bar, None)?;
            Ok(CellOutcome::Single(SinglePolicy {
                env_steps: run.steps,
                run,
                training: None,
            }))
        }
        LearnerInstance::HeuristicFront(policies) => heuristic_front(cell, n_eval, policies, bar),
        LearnerInstance::Agent(_) if cell.method.weight.is_none() => run_framework(job),
        LearnerInstance::Agent(agent) => train_single(suite, cell, agent, bar),
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// An agent evaluated, trained `iterations` times under the method's weight, and evaluated
/// again on the same episodes.
fn train_single(
    suite: &Suite,
    cell: &Cell,
    mut agent: Box<dyn Agent>,
    bar: &CellBar<'_>,
) -> Result<CellOutcome, CellError> {
    let before = evaluate_agent(suite, cell, agent.as_mut());
    let factory = env_factory(cell);
    let mut venv = VecEnv::new(&factory, agent.num_envs(), cell.train_seed(0));
    let iters = cell.iterations;
    let mut curve = Vec::with_capacity(iters);
    let start = std::time::Instant::now();
    for it in 0..iters {
        let rep = agent.train(&mut venv, 1)?;
        let w = agent.weight().to_vec();
        let mean = (!rep.episode_returns.is_empty()).then(|| {
            rep.episode_returns.iter().map(|r| dot(&w, r)).sum::<f64>()
                / rep.episode_returns.len() as f64
        });
        curve.push(mean);
        bar.set_message(format!(
            "{} seed {}: iteration {}/{iters}, training return {}; {} env steps, {:.0} env steps/s",
            cell.method.name,
            cell.seed,
            it + 1,
            mean.map_or("-".into(), |m| format!("{m:.2}")),
            venv.steps(),
            venv.steps() as f64 / start.elapsed().as_secs_f64().max(1e-9)
        ));
    }
    let after = evaluate_agent(suite, cell, agent.as_mut());
    Ok(CellOutcome::Single(SinglePolicy {
        env_steps: venv.steps() + before.steps + after.steps,
        training: Some(Training {
            returns_before: before.mean_return(),
            iterations: iters,
            curve,
        }),
        run: after.into_run(),
    }))
}

/// Every policy of a heuristic front evaluated ([`evaluate_front`]); the cell's objectives,
/// episodes, returns and trajectory are then the balanced member's: the one nearest the ideal
/// point after min-max normalisation, the rule the framework applies to EP
/// (`mecbench_pareto::balanced`).
fn heuristic_front(
    cell: &Cell,
    n_eval: usize,
    policies: Vec<(String, Box<dyn HeuristicPolicy>)>,
    bar: &CellBar<'_>,
) -> Result<CellOutcome, CellError> {
    let (members, mut runs): (Vec<_>, Vec<PolicyRun>) =
        evaluate_front(cell, n_eval, policies, bar)?
            .into_iter()
            .unzip();
    let points: Vec<Vec<f64>> = members.iter().map(|m| m.objectives.clone()).collect();
    let balanced = mecbench_pareto::balanced(&points).unwrap_or(0);
    let env_steps = runs.iter().map(|r| r.steps).sum();
    Ok(CellOutcome::HeuristicFront(HeuristicFront {
        run: runs.swap_remove(balanced),
        members,
        balanced,
        env_steps,
    }))
}

/// A learning method without a fixed weight run through the framework; the cell's objectives,
/// returns and trajectory are then the balanced policy's. Its EP policies are saved under
/// `policy_dir` when given.
fn run_framework(job: Job<'_>) -> Result<CellOutcome, CellError> {
    let Job {
        suite,
        cell,
        bar,
        policy_dir,
    } = job;
    let hooks = CellHooks {
        suite,
        cell,
        factory: env_factory(cell),
        bar,
    };
    let settings = EmoSettings::from_config(&suite.framework_for(&cell.method));
    let m = cell.env.num_objectives();
    let mut out = emo::run(&settings, m, cell.seed, &hooks)?;
    if let Some(dir) = policy_dir {
        let d = dir
            .join(slug(&cell.method.name))
            .join(format!("seed-{}", cell.seed));
        let root = dir.parent().unwrap_or(dir);
        emo::save_front(&mut out, &d, root)?;
    }
    let balanced = {
        let mut a = out.balanced_agent.lock().unwrap_or_else(|p| p.into_inner());
        evaluate_agent(suite, cell, a.as_mut())
    };
    Ok(CellOutcome::FrameworkFront(FrameworkFront {
        env_steps: out.env_steps + balanced.steps,
        run: balanced.into_run(),
        iterations: settings.warmup_iters + settings.generations * settings.iters_per_generation,
        front: out.front,
        interpolated: out.interpolated,
        clusters: out.clusters,
        balanced: out.balanced,
        generations: out.generations,
    }))
}

/// The harness side of the framework for one cell: building, training environments and
/// evaluation on the cell's map and evaluation episodes.
struct CellHooks<'a> {
    suite: &'a Suite,
    cell: &'a Cell,
    factory: EnvFactory,
    bar: &'a CellBar<'a>,
}

impl EmoHooks for CellHooks<'_> {
    fn new_agent(&self, weight: &[f64], task: usize) -> Result<Box<dyn Agent>, PluginError> {
        let mut ctx = build_context(&self.cell.env, self.suite.device, &self.cell.method, 0);
        ctx.weight = weight.to_vec();
        ctx.seed = self.cell.agent_seed(task);
        match self.cell.method.learner.build(&ctx)? {
            LearnerInstance::Agent(a) => Ok(a),
            LearnerInstance::Heuristic(_) | LearnerInstance::HeuristicFront(_) => Err(
                PluginError::Unsupported("a heuristic learner has no framework".into()),
            ),
        }
    }

    fn train_envs(&self, agent: &dyn Agent, generation: usize, task: usize) -> VecEnv {
        let stream = (generation as u64) << 32 | task as u64;
        VecEnv::new(
            &self.factory,
            agent.num_envs(),
            self.cell.train_seed(stream),
        )
    }

    fn evaluate(&self, agent: &mut dyn Agent) -> PolicyEval {
        let ev = evaluate_agent(self.suite, self.cell, agent);
        PolicyEval {
            objectives: ev.costs(),
            returns: ev.mean_return(),
            steps: ev.steps,
        }
    }

    fn progress(&self, msg: String) {
        self.bar.set_message(format!(
            "{} seed {}: {msg}",
            self.cell.method.name, self.cell.seed
        ));
    }

    fn selection_reference(&self) -> Option<Vec<f64>> {
        // The cell's feasible box (UAV-MEC without drain), on its evaluation episodes.
        feasible_box(
            &self.cell.env,
            self.cell.map_seed(),
            &self.cell.eval_seeds(self.suite.framework.eval_episodes),
            self.cell.method.scheduler.clone(),
        )
        .map(|b| b.to_vec())
    }
}

/// The training environments of a cell.
fn env_factory(cell: &Cell) -> EnvFactory {
    let map_seed = cell.map_seed();
    let env_cfg = cell.env.clone();
    let scheduler = cell.method.scheduler.clone();
    match cell.env.kind {
        EnvKind::UavMec => Arc::new(move || {
            Box::new(UavMecMoEnv::new(&env_cfg, map_seed, scheduler.clone())) as Box<dyn MoEnv>
        }),
        EnvKind::Pendulum => {
            let two = cell.env.pendulum_objectives == 2;
            Arc::new(move || Box::new(Pendulum::new(two)) as Box<dyn MoEnv>)
        }
    }
}

/// A file-name-safe form of a method name (the folder of its saved policies).
pub(crate) fn slug(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
