//! The evaluators: how a policy is scored on a cell's evaluation episodes. An agent's
//! deterministic policy ([`evaluate_agent`]) and a heuristic policy ([`evaluate_heuristic`])
//! run on the cell's map and its `eval_episodes` episodes, whose seeds depend only on the cell
//! seed (so every method of a seed sees the same episodes); a heuristic front is its policies
//! evaluated one by one ([`evaluate_front`]).

use super::outcome::{CellError, PolicyRun};
use super::CellBar;
use crate::results::{FrontMember, Objectives};
use crate::suite::{Cell, MethodSpec, Suite};
use mecbench_sdk::env::{EnvKind, EpisodeStats};
use mecbench_sdk::mo::{Pendulum, UavMecMoEnv};
use mecbench_sdk::{Agent, EnvConfig, HeuristicPolicy, MoEnv, UavMecEnv};

/// An environment an agent is evaluated on, kept concrete so that the UAV's statistics can be
/// read after each episode.
enum EvalEnv {
    Uav(Box<UavMecMoEnv>),
    Pendulum(Pendulum),
}

impl EvalEnv {
    fn new(env: &EnvConfig, method: &MethodSpec, map_seed: u64) -> EvalEnv {
        match env.kind {
            EnvKind::UavMec => EvalEnv::Uav(Box::new(UavMecMoEnv::new(
                env,
                map_seed,
                method.scheduler.clone(),
            ))),
            EnvKind::Pendulum => EvalEnv::Pendulum(Pendulum::new(env.pendulum_objectives == 2)),
        }
    }

    fn mo(&mut self) -> &mut dyn MoEnv {
        match self {
            EvalEnv::Uav(e) => e.as_mut(),
            EvalEnv::Pendulum(e) => e,
        }
    }
}

/// Evaluation of a policy: the return vector of each episode, and for UAV-MEC the episode
/// statistics and the first episode's path.
#[derive(Default)]
pub(super) struct Evaluation {
    returns: Vec<Vec<f64>>,
    episodes: Vec<EpisodeStats>,
    trajectory: Vec<[f64; 2]>,
    /// Environment steps the evaluation took.
    pub steps: u64,
}

impl Evaluation {
    /// The cost vector F: (f1, f2) means for UAV-MEC, the negated mean return otherwise.
    pub fn costs(&self) -> Vec<f64> {
        if self.episodes.is_empty() {
            self.mean_return().iter().map(|r| -r).collect()
        } else {
            let o = Objectives::mean_of(&self.episodes);
            vec![o.f1_task_s, o.f2_j]
        }
    }

    /// The mean return vector over the episodes.
    pub fn mean_return(&self) -> Vec<f64> {
        mean_of(&self.returns)
    }

    /// What the cell records of the policy.
    pub fn into_run(self) -> PolicyRun {
        PolicyRun {
            returns: self.mean_return(),
            episodes: self.episodes,
            trajectory: self.trajectory,
            steps: self.steps,
        }
    }
}

/// The component-wise mean of equally long vectors (empty for none).
fn mean_of(returns: &[Vec<f64>]) -> Vec<f64> {
    let n = returns.len().max(1) as f64;
    let m = returns.first().map_or(0, Vec::len);
    (0..m)
        .map(|k| returns.iter().map(|r| r[k]).sum::<f64>() / n)
        .collect()
}

/// Runs the deterministic policy of `agent` on the cell's evaluation episodes.
pub(super) fn evaluate_agent(suite: &Suite, cell: &Cell, agent: &mut dyn Agent) -> Evaluation {
    let mut env = EvalEnv::new(&cell.env, &cell.method, cell.map_seed());
    let mut ev = Evaluation::default();
    let (od, ad, m) = {
        let e = env.mo();
        (e.obs_dim(), e.act_dim(), e.num_objectives())
    };
    let mut obs = vec![0f32; od];
    let mut act = vec![0f32; ad];
    let mut rew = vec![0f64; m];
    for e in 0..suite.framework.eval_episodes {
        if let EvalEnv::Uav(u) = &mut env {
            u.env.set_record_path(e == 0);
        }
        env.mo().reset(cell.eval_seed(e), &mut obs);
        let mut ret = vec![0f64; m];
        loop {
            agent.act(&obs, true, &mut act);
            let done = env.mo().step(&act, &mut obs, &mut rew);
            ev.steps += 1;
            for k in 0..m {
                ret[k] += rew[k];
            }
            if done {
                break;
            }
        }
        ev.returns.push(ret);
        if let EvalEnv::Uav(u) = &env {
            if e == 0 {
                ev.trajectory = u.env.path().iter().map(|p| [p.x, p.y]).collect();
            }
            ev.episodes.push(u.env.stats().clone());
        }
    }
    ev
}

/// Evaluates `agent` as the harness does for `cell` (its map, its evaluation episodes, the
/// deterministic policy): the cost vector F and the mean return vector. A policy saved by a run
/// and loaded back gives the costs its front member records.
pub fn evaluate_policy(suite: &Suite, cell: &Cell, agent: &mut dyn Agent) -> (Vec<f64>, Vec<f64>) {
    let ev = evaluate_agent(suite, cell, agent);
    (ev.costs(), ev.mean_return())
}

/// Evaluates a heuristic policy on `n_eval` episodes on the seed's GD map (the evaluation
/// episodes every method of the seed sees); `label` names the member of a front in progress.
pub(super) fn evaluate_heuristic(
    cell: &Cell,
    n_eval: usize,
    policy: &mut dyn HeuristicPolicy,
    bar: &CellBar<'_>,
    label: Option<&str>,
) -> Result<PolicyRun, CellError> {
    let mut env = UavMecEnv::new(&cell.env, cell.map_seed(), cell.method.scheduler.clone());
    let mut run = PolicyRun::default();
    let mut returns = Vec::new();
    let member = label.map_or(String::new(), |l| format!(" ({l})"));
    for e in 0..n_eval {
        bar.set_message(format!(
            "{}{member} seed {}: episode {}/{}",
            cell.method.name,
            cell.seed,
            e + 1,
            n_eval
        ));
        env.set_record_path(e == 0);
        env.reset(cell.eval_seed(e));
        policy.begin_episode(&env)?;
        let mut rng = cell.policy_rng(e);
        while !env.is_done() {
            match policy.action(&env) {
                Some(a) => env.step(a)?,
                None => {
                    let c = policy.control(&env, &mut rng);
                    env.step_direct(c)?
                }
            };
            run.steps += 1;
        }
        if e == 0 {
            run.trajectory = env.path().iter().map(|p| [p.x, p.y]).collect();
        }
        returns.push(env.stats().reward_sum.to_vec());
        run.episodes.push(env.stats().clone());
    }
    run.returns = mean_of(&returns);
    Ok(run)
}

/// Evaluates every policy of a heuristic front as [`evaluate_heuristic`] does one (each from
/// the same per-episode policy streams, so a member's objectives are those of the same
/// trajectory run as a single greedy method): the members, with the policy of each, weighted by
/// the cell's weight.
pub(super) fn evaluate_front(
    cell: &Cell,
    n_eval: usize,
    policies: Vec<(String, Box<dyn HeuristicPolicy>)>,
    bar: &CellBar<'_>,
) -> Result<Vec<(FrontMember, PolicyRun)>, CellError> {
    let weight = cell.method.weight_for(cell.env.num_objectives());
    let mut members = Vec::with_capacity(policies.len());
    for (label, mut policy) in policies {
        let run = evaluate_heuristic(cell, n_eval, policy.as_mut(), bar, Some(&label))?;
        let o = Objectives::mean_of(&run.episodes);
        let member = FrontMember {
            objectives: vec![o.f1_task_s, o.f2_j],
            returns: run.returns.clone(),
            weight: weight.clone(),
            generation: 0,
            policy: None,
            label: Some(label),
        };
        members.push((member, run));
    }
    Ok(members)
}
