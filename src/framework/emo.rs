//! The evolutionary multi-objective framework (EMODRL; the paper's Algorithms 2 and 3, after
//! PGMORL, Xu et al. 2020): it turns one learner into a set of non-dominated policies.
//!
//! 1. Warm-up: `tasks` (N_p) fresh agents, one per evenly spread weight, each trained
//!    `warmup_iters` (M_w) iterations, evaluated, and put into the population and the external
//!    Pareto archive EP.
//! 2. For `generations` (G) generations: the task selection ([`super::selection`]) picks N_p
//!    (parent, weight) pairs: by default TaskUpdate, for each weight w_i the population member
//!    with the best (lowest) weighted cost w_i . F; with `selection: prediction` PGMORL's
//!    prediction-guided pairs. A child of each parent trains under its weight for
//!    `iters_per_generation` iterations (the tasks of a generation run in parallel); the
//!    population is renewed through PGMORL's performance buffer; every offspring is offered to
//!    EP. Each generation records EP, the best weighted cost per task, env steps and wall time.
//!    As in PGMORL's reference code, EP is also offered the policy after every earlier
//!    iteration of each task's run (warm-up included), evaluated on a copy; the population
//!    receives only each run's last policy.
//! 3. Pareto analysis: k-means on EP's normalised objectives, linear interpolation inside each
//!    cluster, and the balanced policy (nearest the ideal point after normalisation).
//!
//! Objectives F are costs (minimised): for UAV-MEC (f1 total delay in task-s, f2 energy in J),
//! means over the evaluation episodes; for other environments the negated mean return vector.
//! Every random draw comes from seeds derived from the cell seed, task and generation, so a run
//! is reproducible whatever the thread schedule.

use super::meter::Meter;
use super::population::PerformanceBuffer;
use super::selection::{self, History, Selection};
use crate::results::reference::front_metrics;
use crate::results::{FrontMember, GenerationRecord, TaskRecord};
use crate::suite::{FrameworkConfig, PredictionConfig};
use mecbench_pareto::{self as pareto, Archive, PopulationError, ReferenceRule};
use mecbench_sdk::{derive_seed, Agent, PluginError, VecEnv};
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use thiserror::Error;

/// Why a framework run failed.
#[derive(Debug, Error)]
pub enum EmoError {
    /// An agent could not be built, trained, copied or saved.
    #[error(transparent)]
    Plugin(#[from] PluginError),
    /// A task's final policy has an objective that is not finite.
    #[error("task {task} of generation {generation}: objective {value} is not finite")]
    NotFinite {
        /// The task.
        task: usize,
        /// The generation (0: warm-up).
        generation: usize,
        /// The objective's value.
        value: f64,
    },
    /// EP refused a policy's objectives.
    #[error(transparent)]
    Archive(#[from] PopulationError),
}

/// The framework's settings (the suite's `framework:` block).
#[derive(Clone, Debug, PartialEq)]
pub struct EmoSettings {
    /// N_p: tasks (weights) per generation.
    pub tasks: usize,
    /// M_w: warm-up iterations of each task.
    pub warmup_iters: usize,
    /// G: generations after the warm-up.
    pub generations: usize,
    /// Iterations of each task per generation.
    pub iters_per_generation: usize,
    /// Angular bins of the performance buffer.
    pub buffer_bins: usize,
    /// Members kept per bin.
    pub buffer_size: usize,
    /// k of the k-means Pareto analysis (at most |EP|).
    pub clusters: usize,
    /// Reference point (costs) of the hypervolume and of the performance buffer; derived from
    /// the warm-up population when absent.
    pub reference: Option<Vec<f64>>,
    /// The task selection (`emodrl`, the paper's, or PGMORL's `prediction`).
    pub selection: Selection,
    /// PGMORL's settings of the prediction-guided selection.
    pub prediction: PredictionConfig,
    /// Iterations per generation of a task under a corner weight (one objective only);
    /// `None`: `iters_per_generation`, as every other task.
    pub extreme_iters: Option<usize>,
}

impl EmoSettings {
    /// The settings of a suite's `framework:` block.
    pub fn from_config(c: &FrameworkConfig) -> EmoSettings {
        EmoSettings {
            tasks: c.tasks,
            warmup_iters: c.warmup_iters,
            generations: c.generations,
            iters_per_generation: c.iters_per_generation,
            buffer_bins: c.buffer_bins,
            buffer_size: c.buffer_size,
            clusters: c.clusters,
            reference: c.reference.clone(),
            selection: c.selection,
            prediction: c.prediction.clone(),
            extreme_iters: c.extreme_iters,
        }
    }
}

/// A policy's evaluation, as the harness computes it.
#[derive(Clone, Debug, Default)]
pub struct PolicyEval {
    /// Cost vector F (minimised).
    pub objectives: Vec<f64>,
    /// Mean return vector.
    pub returns: Vec<f64>,
    /// Environment steps the evaluation took.
    pub steps: u64,
}

/// What the framework needs from the harness.
pub trait EmoHooks: Sync {
    /// A fresh agent for `weight`, seeded for `task`.
    fn new_agent(&self, weight: &[f64], task: usize) -> Result<Box<dyn Agent>, PluginError>;
    /// The training environments of `task` in `generation` (0: warm-up).
    fn train_envs(&self, agent: &dyn Agent, generation: usize, task: usize) -> VecEnv;
    /// Evaluates the deterministic policy.
    fn evaluate(&self, agent: &mut dyn Agent) -> PolicyEval;
    /// A progress message.
    fn progress(&self, msg: String);
    /// The reference point (costs) the prediction-guided selection measures its hypervolume
    /// against when the suite gives none: for a UAV-MEC cell its feasible box. `None` (the
    /// default): the run's reference point.
    fn selection_reference(&self) -> Option<Vec<f64>> {
        None
    }
}

/// What a framework run produced.
pub struct EmoOutcome {
    /// EP's members.
    pub front: Vec<FrontMember>,
    /// The per-generation curves.
    pub generations: Vec<GenerationRecord>,
    /// k-means cluster of each EP member.
    pub clusters: Vec<usize>,
    /// One interpolated polyline per cluster.
    pub interpolated: Vec<Vec<Vec<f64>>>,
    /// Index into `front` of the balanced policy.
    pub balanced: usize,
    /// The balanced agent.
    pub balanced_agent: Arc<Mutex<Box<dyn Agent>>>,
    /// Every EP agent, in `front` order (for saving).
    pub agents: Vec<Arc<Mutex<Box<dyn Agent>>>>,
    /// The reference point the run used.
    pub reference: Vec<f64>,
    /// Environment steps, training and evaluation.
    pub env_steps: u64,
}

type Shared = Arc<Mutex<Box<dyn Agent>>>;

/// A trained and evaluated task.
struct Trained {
    agent: Shared,
    eval: PolicyEval,
    weight: Vec<f64>,
    steps: u64,
    /// The policy after each earlier iteration of the task's run, evaluated: PGMORL offers
    /// every intermediate policy to EP (the population gets the last one only).
    intermediate: Vec<(Shared, PolicyEval)>,
    /// The costs after every iteration of the run, the last one `eval`'s: the history of the
    /// prediction-guided selection.
    checkpoints: Vec<Vec<f64>>,
    /// The node of the last policy in the selection's history (0 under `emodrl`).
    node: usize,
    /// The parent's costs (None for a warm-up task).
    parent: Option<Vec<f64>>,
    /// The selection's prediction of `eval`'s costs.
    predicted: Option<Vec<f64>>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn lock(a: &Shared) -> std::sync::MutexGuard<'_, Box<dyn Agent>> {
    // A poisoned lock means a task panicked; its agent is still whole for reading.
    a.lock().unwrap_or_else(|p| p.into_inner())
}

/// Tasks trained in lockstep together where the learner's lockstep path batches them
/// ([`Agent::lockstep_batches`]): a generation's N_p tasks are cut into this many groups of
/// consecutive tasks (fixed, not the thread count, so that a result never depends on the
/// machine), each group trained as one batched population ([`Agent::train_lockstep`]).
const LOCKSTEP_GROUPS: usize = 2;

/// A task to train: its agent, weight and index in the generation.
type Task = (Box<dyn Agent>, Vec<f64>, usize);

/// A task's weight and index in the generation.
type TaskMeta = (Vec<f64>, usize);

/// A copy of a policy after an iteration, evaluated.
type Snapshot = (Box<dyn Agent>, PolicyEval);

/// What the tasks of one training call share: the generation (0: warm-up), the iterations
/// each task trains, the cell seed and the cell's progress meter.
#[derive(Clone, Copy)]
struct Round<'a> {
    generation: usize,
    iters: usize,
    seed: u64,
    meter: &'a Meter,
}

/// Trains each task of `tasks` for `iters` iterations on its own environments and evaluates
/// it. Where the learner's lockstep path batches agents ([`Agent::lockstep_batches`]) the tasks
/// are cut into [`LOCKSTEP_GROUPS`] groups, each training one iteration at a time in lockstep
/// ([`Agent::train_lockstep`]); otherwise (the fused CPU paths, whose lockstep runs each agent's
/// own computation) each task is a group of its own. A group's iterations are a chain of units
/// on the thread pool ([`super::chains`]), so that the threads stay busy without a barrier
/// after each round of iterations; either way each task's arithmetic is its own. As in PGMORL's
/// reference code, each policy is also evaluated after every earlier iteration, on a snapshot
/// ([`Agent::snapshot`]), for EP. Snapshots dominated by another policy of the same run are
/// dropped at once (EP would drop them anyway), and so are snapshots whose objectives are not
/// finite; only the run's last policy must be finite.
fn train_tasks(
    hooks: &dyn EmoHooks,
    tasks: Vec<Task>,
    round: Round<'_>,
) -> Result<Vec<Trained>, EmoError> {
    let batches = tasks.first().is_some_and(|t| t.0.lockstep_batches());
    let per = if batches {
        tasks.len().div_ceil(LOCKSTEP_GROUPS).max(1)
    } else {
        1
    };
    let mut cut: Vec<Vec<Task>> = Vec::new();
    let mut it = tasks.into_iter().peekable();
    while it.peek().is_some() {
        cut.push(it.by_ref().take(per).collect());
    }
    let mut groups: Vec<Group> = cut
        .into_par_iter()
        .map(|g| Group::new(hooks, g, round))
        .collect();
    super::chains::run(&mut groups, round.iters, |g, it| {
        g.iterate(hooks, round, it)
    })?;
    let mut out = Vec::new();
    for g in groups {
        out.extend(g.finish(hooks, round)?);
    }
    Ok(out)
}

/// Tasks of [`train_tasks`] trained together, and what their iterations have gathered.
struct Group {
    agents: Vec<Box<dyn Agent>>,
    meta: Vec<TaskMeta>,
    envs: Vec<VecEnv>,
    /// Each task's undominated snapshots so far.
    intermediate: Vec<Vec<(Shared, PolicyEval)>>,
    /// Each task's costs after each iteration so far.
    checkpoints: Vec<Vec<Vec<f64>>>,
    /// Each task's evaluation steps so far.
    eval_steps: Vec<u64>,
    /// Each task's final evaluation, after its last iteration.
    finals: Option<Vec<PolicyEval>>,
}

impl Group {
    fn new(hooks: &dyn EmoHooks, tasks: Vec<Task>, round: Round<'_>) -> Group {
        let envs: Vec<VecEnv> = tasks
            .iter()
            .map(|(a, _, task)| hooks.train_envs(a.as_ref(), round.generation, *task))
            .collect();
        let n = tasks.len();
        let (agents, meta): (Vec<Box<dyn Agent>>, Vec<TaskMeta>) =
            tasks.into_iter().map(|(a, w, t)| (a, (w, t))).unzip();
        Group {
            agents,
            meta,
            envs,
            intermediate: vec![Vec::new(); n],
            checkpoints: vec![Vec::with_capacity(round.iters); n],
            eval_steps: vec![0; n],
            finals: None,
        }
    }

    /// Iteration `it` (from 1) of every task of the group, then the evaluation of a snapshot
    /// of each, or after the last iteration each task's final evaluation; then the meter
    /// counts the steps of both, once for the whole unit.
    fn iterate(
        &mut self,
        hooks: &dyn EmoHooks,
        round: Round<'_>,
        it: usize,
    ) -> Result<(), EmoError> {
        let Round {
            generation,
            iters,
            seed,
            meter,
        } = round;
        let trained = |envs: &[VecEnv]| envs.iter().map(VecEnv::steps).sum::<u64>();
        let before = trained(&self.envs);
        let finite = |eval: &PolicyEval| eval.objectives.iter().all(|x| x.is_finite());
        let together = match self.agents.split_first_mut() {
            Some((first, rest)) => first.train_lockstep(rest, &mut self.envs, 1),
            None => return Ok(()),
        };
        match together {
            Some(r) => {
                r?;
            }
            None => {
                self.agents
                    .par_iter_mut()
                    .zip(self.envs.par_iter_mut())
                    .map(|(a, e)| a.train(e, 1).map(|_| ()))
                    .collect::<Result<Vec<()>, _>>()?;
            }
        }
        let mut steps = trained(&self.envs) - before;
        if it >= iters {
            let finals = self.final_evals(hooks);
            hooks.progress(meter.add(steps + finals.iter().map(|e| e.steps).sum::<u64>()));
            self.finals = Some(finals);
            return Ok(());
        }
        let evals: Vec<Result<Snapshot, EmoError>> = self
            .agents
            .par_iter_mut()
            .zip(&self.meta)
            .map(|(agent, (_, task))| {
                let stream = (generation as u64) << 40 | (*task as u64) << 20 | it as u64;
                let mut copy = agent.snapshot(derive_seed(seed, "snapshot", stream))?;
                let eval = hooks.evaluate(copy.as_mut());
                Ok((copy, eval))
            })
            .collect();
        for (k, r) in evals.into_iter().enumerate() {
            let (copy, eval) = r?;
            steps += eval.steps;
            self.eval_steps[k] += eval.steps;
            self.checkpoints[k].push(eval.objectives.clone());
            if finite(&eval) && keep_undominated(&mut self.intermediate[k], &eval.objectives) {
                self.intermediate[k].push((Arc::new(Mutex::new(copy)), eval));
            }
        }
        hooks.progress(meter.add(steps));
        Ok(())
    }

    fn final_evals(&mut self, hooks: &dyn EmoHooks) -> Vec<PolicyEval> {
        self.agents
            .par_iter_mut()
            .map(|a| hooks.evaluate(a.as_mut()))
            .collect()
    }

    /// The trained tasks, each with its final evaluation.
    fn finish(mut self, hooks: &dyn EmoHooks, round: Round<'_>) -> Result<Vec<Trained>, EmoError> {
        let generation = round.generation;
        let finals = match self.finals.take() {
            Some(f) => f,
            None => {
                let finals = self.final_evals(hooks);
                hooks.progress(round.meter.add(finals.iter().map(|e| e.steps).sum()));
                finals
            }
        };
        let Group {
            agents,
            meta,
            envs,
            mut intermediate,
            mut checkpoints,
            eval_steps,
            ..
        } = self;
        let mut out = Vec::with_capacity(agents.len());
        for (k, ((agent, eval), (weight, task))) in
            agents.into_iter().zip(finals).zip(meta).enumerate()
        {
            if let Some(bad) = eval.objectives.iter().find(|x| !x.is_finite()) {
                return Err(EmoError::NotFinite {
                    task,
                    generation,
                    value: *bad,
                });
            }
            let mut inter = std::mem::take(&mut intermediate[k]);
            keep_undominated(&mut inter, &eval.objectives);
            let mut checks = std::mem::take(&mut checkpoints[k]);
            checks.push(eval.objectives.clone());
            out.push(Trained {
                steps: envs[k].steps() + eval_steps[k] + eval.steps,
                agent: Arc::new(Mutex::new(agent)),
                eval,
                weight,
                intermediate: inter,
                checkpoints: checks,
                node: 0,
                parent: None,
                predicted: None,
            });
        }
        Ok(out)
    }
}

/// Drops the members of `set` that `f` dominates (minimisation); true when no member dominates
/// `f`, i.e. when `f` belongs with the rest.
fn keep_undominated(set: &mut Vec<(Shared, PolicyEval)>, f: &[f64]) -> bool {
    if set.iter().any(|(_, e)| pareto::dominates(&e.objectives, f)) {
        return false;
    }
    set.retain(|(_, e)| !pareto::dominates(f, &e.objectives));
    true
}

/// The reference point: the given one, or [`ReferenceRule::WARMUP`] over the warm-up costs (the
/// worst cost plus 10% of the warm-up range plus 1% of its magnitude, so that a degenerate
/// range still gives a box).
pub fn derive_reference(given: Option<&[f64]>, points: &[Vec<f64>]) -> Vec<f64> {
    match given {
        Some(r) => r.to_vec(),
        None => ReferenceRule::WARMUP.apply(points),
    }
}

/// EP: every policy offered, with its agent, returns, weight and generation.
type Ep = Archive<(Shared, Vec<f64>, Vec<f64>, usize)>;

/// One framework run's fixed parts: settings, seed, hooks, the N_p weights and the references.
struct Ctx<'a> {
    s: &'a EmoSettings,
    seed: u64,
    hooks: &'a dyn EmoHooks,
    weights: Vec<Vec<f64>>,
    meter: Meter,
}

/// Runs the framework for `m` objectives with the cell seed `seed`.
pub fn run(
    s: &EmoSettings,
    m: usize,
    seed: u64,
    hooks: &dyn EmoHooks,
) -> Result<EmoOutcome, EmoError> {
    let ctx = Ctx {
        s,
        seed,
        hooks,
        weights: pareto::even_weights(s.tasks.max(1), m),
        meter: Meter::new(),
    };
    // 1. Warm-up.
    let (warm, mut history, mut env_steps) = ctx.warm_up()?;
    let warm_points: Vec<Vec<f64>> = warm.iter().map(|t| t.eval.objectives.clone()).collect();
    let reference = derive_reference(s.reference.as_deref(), &warm_points);
    let selection_reference = match s.selection {
        Selection::Prediction => s.reference.clone().or_else(|| hooks.selection_reference()),
        Selection::Emodrl => None,
    }
    .unwrap_or_else(|| reference.clone());
    let buffer = PerformanceBuffer {
        bins: s.buffer_bins.max(1),
        size: s.buffer_size.max(1),
        reference: reference.clone(),
    };
    let mut archive: Ep = Archive::default();
    let mut generations = Vec::with_capacity(s.generations + 1);
    for t in &warm {
        offer(&mut archive, t, 0)?;
    }
    generations.push(ctx.record(&archive, &reference, 0, &warm, env_steps, warm.len()));
    let mut population: Vec<Trained> = warm;

    // 2. Generations.
    for g in 1..=s.generations {
        hooks.progress(ctx.meter.stage(format!(
            "generation {g}/{}: EP {} policies, hypervolume {:.4e}",
            s.generations,
            archive.len(),
            generations.last().map_or(0.0, |r| r.hypervolume)
        )));
        let tasks = ctx.select(&population, &history, &archive, &selection_reference);
        let offspring = ctx.train_offspring(g, &population, &tasks, &mut history)?;
        env_steps += offspring.iter().map(|t| t.steps).sum::<u64>();
        for t in &offspring {
            offer(&mut archive, t, g)?;
        }
        let mut gen_record = ctx.record(&archive, &reference, g, &offspring, env_steps, 0);
        // Population update: old members and offspring through the performance buffer.
        population.extend(offspring);
        let cand_f: Vec<Vec<f64>> = population
            .iter()
            .map(|t| t.eval.objectives.clone())
            .collect();
        let keep = buffer.select(&cand_f);
        population = population
            .into_iter()
            .enumerate()
            .filter(|(i, _)| keep.contains(i))
            .map(|(_, t)| t)
            .collect();
        gen_record.population = population.len();
        generations.push(gen_record);
    }

    // 3. Pareto analysis.
    Ok(analyse(
        &archive,
        generations,
        reference,
        env_steps,
        seed,
        s.clusters,
    ))
}

impl Ctx<'_> {
    /// The warm-up: N_p fresh agents, one per weight, trained `warmup_iters` iterations. With
    /// `selection: prediction` the selection's history starts at each fresh policy, evaluated,
    /// then gets a node every `iters_per_generation` iterations and at the end (PGMORL's
    /// `update_iter`). Returns the trained tasks, the history and the env steps spent.
    fn warm_up(&self) -> Result<(Vec<Trained>, History, u64), EmoError> {
        let (s, hooks, weights, meter) = (self.s, self.hooks, &self.weights, &self.meter);
        let n = weights.len();
        hooks.progress(meter.stage(format!(
            "warm-up: {n} tasks x {} iterations",
            s.warmup_iters
        )));
        let predicting = s.selection == Selection::Prediction;
        let fresh: Vec<Result<(Task, Option<PolicyEval>), EmoError>> = (0..n)
            .into_par_iter()
            .map(|i| {
                let mut agent = hooks.new_agent(&weights[i], i)?;
                let eval = predicting.then(|| hooks.evaluate(agent.as_mut()));
                if let Some(e) = &eval {
                    hooks.progress(meter.add(e.steps));
                }
                Ok(((agent, weights[i].clone(), i), eval))
            })
            .collect();
        let (fresh, fresh_evals): (Vec<Task>, Vec<Option<PolicyEval>>) = fresh
            .into_iter()
            .collect::<Result<Vec<_>, EmoError>>()?
            .into_iter()
            .unzip();
        let mut warm = train_tasks(
            hooks,
            fresh,
            Round {
                generation: 0,
                iters: s.warmup_iters,
                seed: self.seed,
                meter,
            },
        )?;
        let mut history = History::default();
        let mut steps = warm.iter().map(|t| t.steps).sum::<u64>();
        for (t, fresh) in warm.iter_mut().zip(fresh_evals) {
            let Some(f) = fresh else { continue };
            steps += f.steps;
            let mut node = history.insert(&t.weight, f.objectives, None);
            let every = s.iters_per_generation.max(1);
            let last = t.checkpoints.len();
            for (k, costs) in t.checkpoints.iter().enumerate() {
                if (k + 1) % every == 0 || k + 1 == last {
                    node = history.insert(&t.weight, costs.clone(), Some(node));
                }
            }
            t.node = node;
        }
        Ok((warm, history, steps))
    }

    /// Which (parent, weight) pairs train this generation.
    fn select(
        &self,
        population: &[Trained],
        history: &History,
        archive: &Ep,
        selection_reference: &[f64],
    ) -> Vec<selection::Task> {
        let pop_f: Vec<Vec<f64>> = population
            .iter()
            .map(|t| t.eval.objectives.clone())
            .collect();
        match self.s.selection {
            Selection::Emodrl => selection::emodrl(&pop_f, &self.weights),
            Selection::Prediction => {
                let nodes: Vec<usize> = population.iter().map(|t| t.node).collect();
                let ep: Vec<Vec<f64>> = archive.members().iter().map(|(f, _)| f.clone()).collect();
                let picked = selection::prediction(
                    &self.s.prediction,
                    history,
                    &nodes,
                    &ep,
                    selection_reference,
                    self.weights.len(),
                );
                selection::top_up(
                    picked,
                    selection::emodrl(&pop_f, &self.weights),
                    self.weights.len(),
                )
            }
        }
    }

    /// Trains a child of each task's parent under its weight in generation `g`, the tasks of
    /// one iteration count in lockstep (with `extreme_iters` the corner weights, some w_j = 1,
    /// form their own set), and adds each to the selection's history.
    fn train_offspring(
        &self,
        g: usize,
        population: &[Trained],
        tasks: &[selection::Task],
        history: &mut History,
    ) -> Result<Vec<Trained>, EmoError> {
        let (s, n) = (self.s, self.weights.len());
        let children: Vec<Result<Task, EmoError>> = (0..tasks.len())
            .into_par_iter()
            .map(|i| {
                let task = &tasks[i];
                let child_seed = derive_seed(self.seed, "child", (g * n + i) as u64);
                let child = lock(&population[task.parent].agent).child(&task.weight, child_seed)?;
                Ok((child, task.weight.clone(), i))
            })
            .collect();
        let iters_of = |t: &Task| match s.extreme_iters {
            Some(k) if t.1.iter().any(|&w| w >= 1.0) => k,
            _ => s.iters_per_generation,
        };
        let mut sets: Vec<(usize, Vec<Task>)> = Vec::new();
        for t in children {
            let t = t?;
            let k = iters_of(&t);
            match sets.iter_mut().find(|(i, _)| *i == k) {
                Some((_, set)) => set.push(t),
                None => sets.push((k, vec![t])),
            }
        }
        let mut trained: Vec<(usize, Trained)> = Vec::with_capacity(n);
        for (k, set) in sets {
            let index: Vec<usize> = set.iter().map(|t| t.2).collect();
            let done = train_tasks(
                self.hooks,
                set,
                Round {
                    generation: g,
                    iters: k,
                    seed: self.seed,
                    meter: &self.meter,
                },
            )?;
            trained.extend(index.into_iter().zip(done));
        }
        trained.sort_by_key(|(i, _)| *i);
        let mut offspring: Vec<Trained> = trained.into_iter().map(|(_, t)| t).collect();
        for (t, task) in offspring.iter_mut().zip(tasks) {
            let parent = &population[task.parent];
            t.parent = Some(parent.eval.objectives.clone());
            t.predicted = task.predicted.clone();
            if s.selection == Selection::Prediction {
                t.node = history.insert(&t.weight, t.eval.objectives.clone(), Some(parent.node));
            }
        }
        Ok(offspring)
    }

    /// The record of `generation`: EP's front and metrics against `reference`, and its tasks.
    fn record(
        &self,
        archive: &Ep,
        reference: &[f64],
        generation: usize,
        tasks: &[Trained],
        steps: u64,
        population: usize,
    ) -> GenerationRecord {
        let front: Vec<Vec<f64>> = archive.members().iter().map(|(f, _)| f.clone()).collect();
        let (hypervolume, sparsity) = front_metrics(&front, reference);
        GenerationRecord {
            generation,
            best_weighted_cost: tasks
                .iter()
                .map(|t| dot(&t.weight, &t.eval.objectives))
                .collect(),
            front,
            hypervolume,
            sparsity,
            population,
            env_steps: steps,
            wall_s: self.meter.elapsed_s(),
            tasks: tasks
                .iter()
                .map(|t| TaskRecord {
                    weight: t.weight.clone(),
                    parent: t.parent.clone(),
                    objectives: t.eval.objectives.clone(),
                    predicted: t.predicted.clone(),
                    steps: t.steps,
                })
                .collect(),
        }
    }
}

/// Offers EP every policy of a task's run, the intermediate ones first, in iteration order.
fn offer(archive: &mut Ep, t: &Trained, generation: usize) -> Result<(), EmoError> {
    let last = (t.agent.clone(), t.eval.clone());
    for (agent, eval) in t.intermediate.iter().cloned().chain(std::iter::once(last)) {
        archive.insert(
            eval.objectives.clone(),
            (agent, eval.returns.clone(), t.weight.clone(), generation),
        )?;
    }
    Ok(())
}

/// The Pareto analysis of EP: k-means on the normalised objectives, the interpolation inside
/// each cluster and the balanced policy.
fn analyse(
    archive: &Ep,
    generations: Vec<GenerationRecord>,
    reference: Vec<f64>,
    env_steps: u64,
    seed: u64,
    clusters: usize,
) -> EmoOutcome {
    let members = archive.members();
    let points: Vec<Vec<f64>> = members.iter().map(|(f, _)| f.clone()).collect();
    let normalised = pareto::min_max_normalise(&points);
    let k = clusters.clamp(1, points.len().max(1));
    let km = pareto::kmeans(&normalised, k, derive_seed(seed, "kmeans", 0), 100);
    let interpolated = pareto::interpolate(&points, &km.assignments, 10);
    let balanced = pareto::balanced(&points).unwrap_or(0);
    let front = members
        .iter()
        .map(|(f, (_, returns, weight, generation))| FrontMember {
            objectives: f.clone(),
            returns: returns.clone(),
            weight: weight.clone(),
            generation: *generation,
            policy: None,
            label: None,
        })
        .collect();
    let agents: Vec<Shared> = members.iter().map(|(_, (a, ..))| a.clone()).collect();
    EmoOutcome {
        front,
        generations,
        clusters: km.assignments,
        interpolated,
        balanced,
        balanced_agent: agents[balanced].clone(),
        agents,
        reference,
        env_steps,
    }
}

/// Saves every EP policy of `outcome` under `dir/ep-<k>`, filling in `policy` with the path
/// relative to `relative_to`.
pub fn save_front(
    outcome: &mut EmoOutcome,
    dir: &std::path::Path,
    relative_to: &std::path::Path,
) -> Result<(), EmoError> {
    for (k, (member, agent)) in outcome.front.iter_mut().zip(&outcome.agents).enumerate() {
        let d: PathBuf = dir.join(format!("ep-{k}"));
        lock(agent).save(&d)?;
        member.policy = Some(
            d.strip_prefix(relative_to)
                .unwrap_or(&d)
                .display()
                .to_string(),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use mecbench_sdk::{EnvFactory, PluginError, TrainReport};

    /// An agent whose policy after k iterations has the costs `PATH[k]`, whatever its weight:
    /// the second iteration's policy is on the front, the last one (as the first) is not.
    struct Scripted {
        iters: usize,
        weight: Vec<f64>,
    }

    const PATH: [[f64; 2]; 4] = [[9.0, 9.0], [6.0, 6.0], [2.0, 3.0], [5.0, 5.0]];

    impl Agent for Scripted {
        fn train(&mut self, _: &mut VecEnv, iterations: usize) -> Result<TrainReport, PluginError> {
            self.iters += iterations;
            Ok(TrainReport::default())
        }
        fn act(&mut self, _: &[f32], _: bool, action: &mut [f32]) {
            let p = PATH[self.iters.min(PATH.len() - 1)];
            action[0] = p[0] as f32;
            action[1] = p[1] as f32;
        }
        fn child(&self, weight: &[f64], _: u64) -> Result<Box<dyn Agent>, PluginError> {
            Ok(Box::new(Scripted {
                iters: self.iters,
                weight: weight.to_vec(),
            }))
        }
        fn weight(&self) -> &[f64] {
            &self.weight
        }
        fn save(&self, _: &std::path::Path) -> Result<(), PluginError> {
            Ok(())
        }
        fn load(&mut self, _: &std::path::Path) -> Result<(), PluginError> {
            Ok(())
        }
    }

    struct Hooks(EnvFactory);

    impl EmoHooks for Hooks {
        fn new_agent(&self, weight: &[f64], _: usize) -> Result<Box<dyn Agent>, PluginError> {
            Ok(Box::new(Scripted {
                iters: 0,
                weight: weight.to_vec(),
            }))
        }
        fn train_envs(&self, _: &dyn Agent, _: usize, _: usize) -> VecEnv {
            VecEnv::new(&self.0, 1, 0)
        }
        fn evaluate(&self, agent: &mut dyn Agent) -> PolicyEval {
            let mut a = [0f32; 2];
            agent.act(&[], true, &mut a);
            PolicyEval {
                objectives: vec![f64::from(a[0]), f64::from(a[1])],
                returns: vec![],
                steps: 1,
            }
        }
        fn progress(&self, _: String) {}
    }

    /// [`Hooks`] that keep every progress line.
    struct Recording(Hooks, Mutex<Vec<String>>);

    impl EmoHooks for Recording {
        fn new_agent(&self, weight: &[f64], task: usize) -> Result<Box<dyn Agent>, PluginError> {
            self.0.new_agent(weight, task)
        }
        fn train_envs(&self, agent: &dyn Agent, generation: usize, task: usize) -> VecEnv {
            self.0.train_envs(agent, generation, task)
        }
        fn evaluate(&self, agent: &mut dyn Agent) -> PolicyEval {
            self.0.evaluate(agent)
        }
        fn progress(&self, msg: String) {
            self.1.lock().expect("not poisoned").push(msg);
        }
    }

    /// A factory of the tiny two-objective test environment.
    fn pendulum() -> EnvFactory {
        Arc::new(|| Box::new(mecbench_sdk::mo::Pendulum::new(true)) as Box<dyn mecbench_sdk::MoEnv>)
    }

    /// Small settings: one iteration a generation, two bins of one, one cluster, (10, 10).
    fn settings(tasks: usize, warmup_iters: usize, generations: usize) -> EmoSettings {
        EmoSettings {
            tasks,
            warmup_iters,
            generations,
            iters_per_generation: 1,
            buffer_bins: 2,
            buffer_size: 1,
            clusters: 1,
            reference: Some(vec![10.0, 10.0]),
            selection: Selection::Emodrl,
            prediction: PredictionConfig::default(),
            extreme_iters: None,
        }
    }

    #[test]
    fn ep_keeps_the_best_intermediate_policy_of_a_run() {
        let factory = pendulum();
        let s = settings(1, 3, 0);
        let out = run(&s, 2, 1, &Hooks(factory)).expect("runs");
        // Iterations 1, 2, 3 give (6, 6), (2, 3), (5, 5): (2, 3) dominates the others, and it is
        // the second iteration's policy, not the run's last one.
        let front: Vec<Vec<f64>> = out.front.iter().map(|m| m.objectives.clone()).collect();
        assert_eq!(front, vec![vec![2.0, 3.0]]);
        // The archived agent is the snapshot taken after iteration 2: it still acts as (2, 3).
        let mut a = [0f32; 2];
        lock(&out.agents[0]).act(&[], true, &mut a);
        assert_eq!(a, [2.0, 3.0]);
        // Its hypervolume against (10, 10) is 8 x 7.
        assert_eq!(out.generations[0].hypervolume, 56.0);
        // The population holds the run's last policy only (PGMORL's population update).
        assert_eq!(out.generations[0].population, 1);
        // One evaluation per iteration: 3 steps.
        assert_eq!(out.generations[0].env_steps, 3);
    }

    #[test]
    fn the_progress_line_counts_the_cells_env_steps_and_their_rate() {
        let hooks = Recording(Hooks(pendulum()), Mutex::new(Vec::new()));
        let out = run(&settings(3, 2, 2), 2, 1, &hooks).expect("runs");
        // One evaluation step after each iteration: 3 tasks x (2 warm-up + 2 x 1) iterations.
        assert_eq!(out.env_steps, 12);
        let lines = hooks.1.lock().expect("not poisoned").clone();
        let steps = |l: &String| -> Option<u64> {
            let (_, tail) = l.rsplit_once("; ")?;
            tail.split(' ').next()?.parse().ok()
        };
        assert!(
            lines.iter().all(|l| l.ends_with(" env steps/s")),
            "{lines:?}"
        );
        assert!(lines[0].starts_with("warm-up: 3 tasks x 2 iterations; 0 env steps, "));
        assert!(lines.iter().any(|l| l.starts_with("generation 2/2: EP ")));
        // The line's count reaches the run's env steps, one step per evaluation at a time.
        assert_eq!(lines.iter().filter_map(steps).max(), Some(12));
        let counts: std::collections::BTreeSet<u64> = lines.iter().filter_map(steps).collect();
        assert_eq!(counts, (0..=12).collect());
    }

    #[test]
    fn extreme_iters_lengthens_only_the_corner_tasks() {
        let factory = pendulum();
        let mut s = settings(3, 1, 1);
        // One evaluation (1 step) per iteration: a task's steps are its iterations.
        let steps = |s: &EmoSettings| -> Vec<u64> {
            let out = run(s, 2, 1, &Hooks(factory.clone())).expect("runs");
            out.generations[1].tasks.iter().map(|t| t.steps).collect()
        };
        assert_eq!(steps(&s), vec![1, 1, 1]);
        s.extreme_iters = Some(3);
        // Weights (0, 1), (0.5, 0.5), (1, 0): the two corners train 3 iterations.
        assert_eq!(steps(&s), vec![3, 1, 3]);
    }
}
