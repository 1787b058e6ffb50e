//! How much work a suite is: its environment steps, and rough estimates of its time and memory
//! on the machine the limits are sized for ([`crate::suite::limits`]). `bench validate` prints it, and
//! a suite whose memory estimate is over what that machine can hold is refused before anything
//! runs.

use crate::suite::limits::{MACHINE_CORES, MACHINE_MEMORY_BYTES};
use crate::suite::rates::{training_cost, HostSpeed, EVAL_ACTOR_S};
use crate::suite::Suite;
use mecbench_sdk::env::EnvKind;
use mecbench_sdk::LearnerWorkload;
use std::fmt;

/// Steps of one Pendulum-v1 episode.
const PENDULUM_STEPS: u64 = 200;

/// Seconds of one simulator step: a fixed part (the scheduler, SA being the dearest) ...
const STEP_S: f64 = 10e-6;
/// ... and a part per GD (channel, arrivals, the trajectory's nearest-GD search).
const STEP_PER_GD_S: f64 = 1e-6;

/// Bytes the simulator holds per GD (position, buffer, scratch).
const BYTES_PER_GD: f64 = 120.0;
/// Bytes of one task waiting in a buffer or the UAV's queue.
const BYTES_PER_TASK: f64 = 64.0;
/// Bytes per slot of the recorded first-episode path: 16 in memory, about 40 in its record.
const BYTES_PER_PATH_SLOT: f64 = 56.0;

/// The part of the machine's memory a suite may plan to use (three quarters: the OS, libtorch
/// and the report need the rest).
pub const MEMORY_BUDGET_BYTES: u64 = MACHINE_MEMORY_BYTES / 4 * 3;

/// The estimated work of a suite.
#[derive(Clone, Debug, PartialEq)]
pub struct Workload {
    /// Cells: methods x seeds.
    pub cells: usize,
    /// Environment steps of the evaluation episodes over all cells (a framework cell evaluates
    /// every task after every iteration).
    pub eval_steps: f64,
    /// Environment steps of training over all cells.
    pub train_steps: f64,
    /// Whether some method learns.
    pub learners: bool,
    /// Methods that learn with a learner of no measured rate ([`crate::suite::rates`]): their
    /// training time is not in `seconds`.
    pub unrated: Vec<String>,
    /// Estimated wall time of the suite on [`MACHINE_CORES`] cores (s): training from the
    /// learners' measured rates, plus evaluation.
    pub seconds: f64,
    /// The estimated wall time of each cell on [`MACHINE_CORES`] cores, in the matrix order
    /// of [`crate::suite::cells`] (s).
    pub cell_seconds: Vec<f64>,
    /// The estimated CPU time of each cell (s), in the same order.
    pub cell_cpu_s: Vec<f64>,
    /// Estimated peak memory (bytes): the cells running at once, each with every task of an
    /// episode still waiting (the worst case), plus the records of all cells.
    pub peak_bytes: f64,
    /// The index of the method with the largest memory per cell.
    pub largest_method: usize,
    /// Each method's name and the estimated wall time of one of its cells (s), in the suite's
    /// order.
    pub method_seconds: Vec<(String, f64)>,
    /// Whether the suite runs in the reproducible mode, whose measured rates the training
    /// time is estimated from.
    pub reproducible: bool,
    /// This host's measured speed the rates were scaled by (`bench validate --calibrate`), or
    /// `None` for the rates as recorded.
    pub host: Option<HostSpeed>,
}

impl Workload {
    /// The name of the method whose cell takes longest (the first of equals; empty for a
    /// suite without methods).
    pub fn slowest_method(&self) -> &str {
        let mut slowest: Option<&(String, f64)> = None;
        for m in &self.method_seconds {
            if slowest.is_none_or(|s| m.1 > s.1) {
                slowest = Some(m);
            }
        }
        slowest.map_or("", |m| m.0.as_str())
    }
}

/// Estimates the work of `suite` (its grid already expanded into methods) from the rates as
/// recorded on the machine they were measured on.
pub fn estimate(suite: &Suite) -> Workload {
    estimate_impl(suite, None)
}

/// Estimates the work of `suite` on a host of measured speed `host`
/// ([`crate::suite::calibrate::measure`]): each learner's rates times its factor.
pub fn estimate_on(suite: &Suite, host: &HostSpeed) -> Workload {
    estimate_impl(suite, Some(host))
}

/// The learner kinds of `suite`'s methods, each once, in the methods' order.
pub fn learner_kinds(suite: &Suite) -> Vec<&'static str> {
    let mut kinds: Vec<&'static str> = Vec::new();
    for m in &suite.methods {
        let k = m.learner.typetag_name();
        if !kinds.contains(&k) {
            kinds.push(k);
        }
    }
    kinds
}

fn estimate_impl(suite: &Suite, host: Option<&HostSpeed>) -> Workload {
    let seeds = suite.seeds.len() as f64;
    let episodes = suite.framework.eval_episodes as f64;
    let mut w = Workload {
        cells: suite.methods.len() * suite.seeds.len(),
        eval_steps: 0.0,
        train_steps: 0.0,
        learners: false,
        unrated: Vec::new(),
        seconds: 0.0,
        cell_seconds: Vec::new(),
        cell_cpu_s: Vec::new(),
        peak_bytes: 0.0,
        largest_method: 0,
        method_seconds: Vec::new(),
        reproducible: suite.reproducible,
        host: host.cloned(),
    };
    let mut cpu_s = 0.0;
    let mut largest_cell = 0.0f64;
    let mut records = 0.0;
    for (i, m) in suite.methods.iter().enumerate() {
        let env = suite.env_for(m);
        let learns = !matches!(m.learner.typetag_name(), "greedy" | "constant");
        w.learners |= learns;
        let (slots, gds) = match env.kind {
            EnvKind::UavMec => (env.slots as f64, env.gds as f64),
            EnvKind::Pendulum => (PENDULUM_STEPS as f64, 0.0),
        };
        let step_s = STEP_S + STEP_PER_GD_S * gds + if learns { EVAL_ACTOR_S } else { 0.0 };
        let speed = host.map_or(1.0, |h| h.factor(m.learner.typetag_name()));
        let cell = cell_work(suite, m, slots, episodes, speed);
        if learns && cell.train_cpu_s.is_none() {
            w.unrated.push(m.name.clone());
        }
        let cell_cpu = cell.eval_steps * step_s + cell.train_cpu_s.unwrap_or(0.0);
        w.eval_steps += seeds * cell.eval_steps;
        w.train_steps += seeds * cell.train_steps;
        cpu_s += seeds * cell_cpu;
        // A framework cell trains its lockstep groups on both cores; a single policy on one.
        let threads = if cell.framework { MACHINE_CORES } else { 1 } as f64;
        w.method_seconds.push((m.name.clone(), cell_cpu / threads));
        w.cell_seconds
            .extend(std::iter::repeat_n(cell_cpu / threads, suite.seeds.len()));
        w.cell_cpu_s
            .extend(std::iter::repeat_n(cell_cpu, suite.seeds.len()));
        let path = slots * BYTES_PER_PATH_SLOT;
        let cell = gds * BYTES_PER_GD + env.arrival_prob * gds * slots * BYTES_PER_TASK + path;
        if cell > largest_cell {
            largest_cell = cell;
            w.largest_method = i;
        }
        records += seeds * path;
    }
    let at_once = w.cells.clamp(1, MACHINE_CORES) as f64;
    let longest = w.cell_seconds.iter().copied().fold(0.0, f64::max);
    // The cells share the cores (a framework cell fills both itself); none ends before its
    // longest cell.
    w.seconds = (cpu_s / MACHINE_CORES as f64).max(longest);
    w.peak_bytes = at_once * largest_cell + records;
    w
}

/// The work of one cell of method `m`.
struct CellWork {
    /// Env steps of evaluation.
    eval_steps: f64,
    /// Env steps of training.
    train_steps: f64,
    /// CPU seconds of training, `None` when the learner has no measured rate.
    train_cpu_s: Option<f64>,
    /// Whether it runs through the evolutionary framework.
    framework: bool,
}

/// The work of one cell of `m` (`slots` steps an episode, `episodes` per evaluation), its
/// learner's rates times `speed`.
fn cell_work(
    suite: &Suite,
    m: &crate::suite::MethodSpec,
    slots: f64,
    episodes: f64,
    speed: f64,
) -> CellWork {
    let learns = !matches!(m.learner.typetag_name(), "greedy" | "constant");
    let evaluated = m.learner.evaluated_policies() as f64;
    if !learns {
        return CellWork {
            eval_steps: episodes * slots * evaluated,
            train_steps: 0.0,
            train_cpu_s: Some(0.0),
            framework: false,
        };
    }
    let cost = training_cost(
        m.learner.typetag_name(),
        &m.learner.workload(),
        suite.reproducible,
        speed,
    );
    let steps_per_iter = cost.as_ref().map_or(0.0, |c| c.steps_per_iter);
    if m.weight.is_some() {
        // One policy: its iterations, evaluated before and after training.
        let train_steps = suite.iterations_for(m) as f64 * steps_per_iter;
        return CellWork {
            eval_steps: 2.0 * episodes * slots,
            train_steps,
            train_cpu_s: cost.map(|c| train_steps * c.alone_s),
            framework: false,
        };
    }
    // The framework: every task trains warmup_iters, then iters_per_generation (or
    // extreme_iters for a corner weight) each generation, and is evaluated after every
    // iteration (EP sees every iteration's policy). The method's own `framework` values, where
    // it gives any, replace the suite's.
    let f = &suite.framework_for(m);
    let corners = match f.extreme_iters {
        Some(_) if f.tasks > 1 => 2usize.min(f.tasks),
        _ => 0,
    };
    let per_gen = |corner: bool| match (corner, f.extreme_iters) {
        (true, Some(k)) => k,
        _ => f.iters_per_generation,
    };
    let iters: f64 = (0..f.tasks)
        .map(|t| (f.warmup_iters + f.generations * per_gen(t < corners)) as f64)
        .sum();
    let train_steps = iters * steps_per_iter;
    CellWork {
        eval_steps: iters * episodes * slots,
        train_steps,
        train_cpu_s: cost.map(|c| train_steps * c.lockstep_s),
        framework: true,
    }
}

/// A day, the unit of the shard advice (s).
pub const DAY_S: f64 = 86_400.0;

/// The fewest shards (`--shard K/N`: shard K runs the cells whose matrix index % N == K,
/// each on a machine like this one) that bring every shard of `w` under a day; `None` when a
/// single cell takes longer than a day.
pub fn shards_for_a_day(w: &Workload) -> Option<usize> {
    if w.cell_seconds.iter().any(|&s| s > DAY_S) {
        return None;
    }
    let n_cells = w.cell_seconds.len().max(1);
    (1..=n_cells).find(|&n| (0..n).all(|k| shard_seconds(w, k, n) <= DAY_S))
}

/// The estimated wall time of shard `k` of `n` of `w`: its cells' CPU time over
/// [`MACHINE_CORES`] cores, or its longest cell when that is longer.
pub fn shard_seconds(w: &Workload, k: usize, n: usize) -> f64 {
    let cpu: f64 = w.cell_cpu_s.iter().skip(k).step_by(n).sum();
    let longest = w
        .cell_seconds
        .iter()
        .skip(k)
        .step_by(n)
        .copied()
        .fold(0.0, f64::max);
    (cpu / MACHINE_CORES as f64).max(longest)
}

/// A suite whose memory estimate is over [`MEMORY_BUDGET_BYTES`].
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error(
    "the suite needs an estimated {} of memory (its slots x GDs x arrival_prob tasks and \
     recorded paths, {MACHINE_CORES} cells at once), over the limit of {} (3/4 of a {} machine)",
    bytes(*peak_bytes),
    bytes(MEMORY_BUDGET_BYTES as f64),
    bytes(MACHINE_MEMORY_BYTES as f64)
)]
pub struct OverMemory {
    /// The estimated peak memory (bytes).
    pub peak_bytes: f64,
}

/// Checks `w` against [`MEMORY_BUDGET_BYTES`]; the error names the estimate and the limit.
pub fn check(w: &Workload) -> Result<(), OverMemory> {
    if w.peak_bytes > MEMORY_BUDGET_BYTES as f64 {
        return Err(OverMemory {
            peak_bytes: w.peak_bytes,
        });
    }
    Ok(())
}

/// The largest hidden layer a learner may ask for.
pub const MAX_HIDDEN_UNITS: u64 = 4096;

/// The most hidden layers a learner may ask for.
pub const MAX_HIDDEN_LAYERS: usize = 16;

/// The most weights of one network (observation to first hidden layer, and between hidden
/// layers). 2 M f32 weights are 8 MB, and a learner holds some ten copies (actor, critics,
/// targets, Adam's two moments) for every policy of a population; the dry check builds each
/// network, which takes about 0.1 s per million weights. 64-unit layers allow some 15,000 GDs,
/// far beyond the paper's 10.
pub const MAX_NETWORK_WEIGHTS: u64 = 2_000_000;

/// The most environment copies a learner may step together (each a whole simulator).
pub const MAX_NUM_ENVS: u64 = 1024;

/// Checks everything about `suite`'s size that can be checked before building a policy: the
/// learners' networks ([`MAX_HIDDEN_UNITS`], [`MAX_HIDDEN_LAYERS`], [`MAX_NETWORK_WEIGHTS`],
/// [`MAX_NUM_ENVS`]) and the memory estimate ([`MEMORY_BUDGET_BYTES`]). Returns the key and the
/// message.
pub fn check_suite(suite: &Suite) -> Result<(), (String, String)> {
    for (i, m) in suite.methods.iter().enumerate() {
        let env = suite.env_for(m);
        let (obs_dim, act_dim) = match env.kind {
            EnvKind::UavMec => (env.obs_dim() as u64, env.act_dim() as u64),
            EnvKind::Pendulum => (3, 1),
        };
        check_learner(&m.learner.workload(), obs_dim, act_dim)
            .map_err(|(k, msg)| (format!("methods[{i}].learner.{k}"), msg))?;
    }
    let w = estimate(suite);
    check(&w).map_err(|e| (blame_key(suite, &w), e.to_string()))
}

/// The limits on one learner's agent as the learner states it ([`Learner::workload`]), for
/// observations of `obs_dim` and actions of `act_dim` values.
///
/// [`Learner::workload`]: mecbench_sdk::Learner::workload
fn check_learner(w: &LearnerWorkload, obs_dim: u64, act_dim: u64) -> Result<(), (String, String)> {
    let n = w.num_envs as u64;
    if n > MAX_NUM_ENVS {
        return Err((
            "num_envs".into(),
            format!(
                "num_envs = {n} is over the limit of {MAX_NUM_ENVS} (memory: each is a whole \
                 simulator)"
            ),
        ));
    }
    check_hidden(&w.hidden, obs_dim)?;
    // A transition: observation and next observation, action, a reward per objective (at most
    // a few) and the done flag, as f32.
    let replay_bytes = (w.replay as u64).saturating_mul((2 * obs_dim + act_dim + 4 + 1) * 4);
    if replay_bytes > MAX_REPLAY_BYTES {
        return Err((
            "buffer_size".into(),
            format!(
                "a replay buffer of {} transitions takes about {}, over the limit of {} per agent \
                 (a smaller buffer_size)",
                w.replay,
                bytes(replay_bytes as f64),
                bytes(MAX_REPLAY_BYTES as f64)
            ),
        ));
    }
    Ok(())
}

/// The most memory one agent's replay buffer may take: the memory budget shared by the cells
/// running at once.
pub const MAX_REPLAY_BYTES: u64 = MEMORY_BUDGET_BYTES / MACHINE_CORES as u64;

/// The network limits on hidden layers `layers` over observations of `obs_dim` values.
fn check_hidden(layers: &[usize], obs_dim: u64) -> Result<(), (String, String)> {
    let hidden = |msg: String| ("hidden".to_string(), msg);
    if layers.len() > MAX_HIDDEN_LAYERS {
        return Err(hidden(format!(
            "{} hidden layers are over the limit of {MAX_HIDDEN_LAYERS}",
            layers.len()
        )));
    }
    let mut weights: u64 = 0;
    let mut prev = obs_dim;
    for &h in layers {
        let h = h as u64;
        if h > MAX_HIDDEN_UNITS {
            return Err(hidden(format!(
                "a hidden layer of {h} units is over the limit of {MAX_HIDDEN_UNITS} units"
            )));
        }
        weights = weights.saturating_add(prev.saturating_mul(h));
        prev = h;
    }
    if weights > MAX_NETWORK_WEIGHTS {
        let widths: Vec<String> = layers.iter().map(usize::to_string).collect();
        return Err(hidden(format!(
            "a network of {weights} weights ({obs_dim} observation values into hidden layers \
             [{}]) is over the limit of {MAX_NETWORK_WEIGHTS} weights (memory: about ten copies \
             of it per policy; fewer GDs or smaller layers)",
            widths.join(",")
        )));
    }
    Ok(())
}

/// The key to report a memory error at: the `slots` of the environment of the method with the
/// largest cell.
fn blame_key(suite: &Suite, w: &Workload) -> String {
    match suite.methods.get(w.largest_method) {
        Some(m) if m.env.is_some() => format!("methods[{}].env.slots", w.largest_method),
        _ => "env.slots".into(),
    }
}

/// `bytes` with a binary unit.
fn bytes(b: f64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut v = b;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{v:.1} {}", units[u])
}

/// `s` seconds as a short duration.
fn duration(s: f64) -> String {
    if s < 60.0 {
        format!("{s:.1} s")
    } else if s < 3600.0 {
        format!("{:.1} min", s / 60.0)
    } else if s < 86400.0 * 3.0 {
        format!("{:.1} h", s / 3600.0)
    } else if s < 86400.0 * 100.0 {
        format!("{:.1} days", s / 86400.0)
    } else {
        format!("{:.0} days", s / 86400.0)
    }
}

impl fmt::Display for Workload {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "work: {:.3e} env steps of training and {:.3e} of evaluation, about {} on \
             {MACHINE_CORES} cores (training from the learners' measured rates{}{}, \
             docs/studies/validate-calibrate.md), peak memory at most about {}",
            self.train_steps,
            self.eval_steps,
            duration(self.seconds),
            if self.reproducible {
                " in the reproducible mode"
            } else {
                ""
            },
            match &self.host {
                Some(h) if !h.factors.is_empty() => {
                    format!(" times this host's speed measured now: {h} of the rates' machine")
                }
                Some(_) => " (no learner to measure this host by)".to_string(),
                None =>
                    " as recorded on their machine; `--calibrate` measures this host".to_string(),
            },
            bytes(self.peak_bytes)
        )?;
        if self.learners {
            let cells: Vec<String> = self
                .method_seconds
                .iter()
                .map(|(name, s)| format!("{name} {}", duration(*s)))
                .collect();
            write!(f, "\na cell of each method: {}", cells.join(", "))?;
        }
        if !self.unrated.is_empty() {
            write!(
                f,
                "\nnot counted: the training of {} (no measured rate for its learner)",
                self.unrated.join(", ")
            )?;
        }
        if self.seconds > DAY_S {
            let longest = self.cell_seconds.iter().copied().fold(0.0, f64::max);
            match shards_for_a_day(self) {
                Some(n) => write!(
                    f,
                    "\nlonger than a day here: {n} shards (`--shard K/{n}`, `bench plan`) bring \
                     each under one (the longest cell, {}, takes about {})",
                    self.slowest_method(),
                    duration(longest)
                )?,
                None => write!(
                    f,
                    "\nlonger than a day here, and no number of shards brings it under one: its \
                     longest cell alone ({}) takes about {} ({} shards, one cell each, take that)",
                    self.slowest_method(),
                    duration(longest),
                    self.cells
                )?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_limits_read_what_the_learner_states() {
        let w = |num_envs, hidden: &[usize], replay| LearnerWorkload {
            num_envs,
            hidden: hidden.to_vec(),
            replay,
            ..LearnerWorkload::default()
        };
        assert!(check_learner(&LearnerWorkload::default(), 43, 3).is_ok());
        assert!(check_learner(&w(1024, &[4096], 1_000_000), 43, 3).is_ok());
        assert_eq!(
            check_learner(&w(1025, &[], 0), 43, 3).unwrap_err().0,
            "num_envs"
        );
        assert_eq!(
            check_learner(&w(1, &[4097], 0), 43, 3).unwrap_err().0,
            "hidden"
        );
        // 43 x 4096 + 4096 x 4096 weights: over 2 M.
        assert_eq!(
            check_learner(&w(1, &[4096, 4096], 0), 43, 3).unwrap_err().0,
            "hidden"
        );
        // (2 x 43 + 3 + 5) x 4 = 376 bytes a transition: 9 GiB hold 25.7 M of them.
        assert!(check_learner(&w(1, &[], 25_000_000), 43, 3).is_ok());
        let (key, msg) = check_learner(&w(1, &[], 26_000_000), 43, 3).unwrap_err();
        assert_eq!(key, "buffer_size");
        assert!(msg.contains("26000000 transitions"), "{msg}");
    }

    fn suite(yaml: &str) -> Suite {
        crate::suite::parse(yaml, std::path::Path::new("t.yaml"))
            .unwrap()
            .suite
    }

    /// A framework suite at quick.yaml's budget, two seeds of one PPO method.
    fn s_yaml() -> &'static str {
        "name: t\nseeds: [1, 2]\nenv: {preset: paper}\nframework: {eval_episodes: 3, tasks: 5, \
         warmup_iters: 4, generations: 6, iters_per_generation: 2}\nmethods:\n  - {name: P, \
         learner: {kind: ppo}}\n"
    }

    /// quick.yaml's budget (5 tasks x (4 + 6 x 2) iterations, 3 episodes of 300 slots): by
    /// hand, 5 x 16 x 2,048 = 163,840 training steps and 5 x 16 x 3 x 300 = 72,000 of
    /// evaluation per cell; the time is the training at the measured lockstep rate plus the
    /// evaluation steps at the simulator's and the actor's cost, over both cores.
    #[test]
    fn a_framework_cell_counts_every_iteration() {
        let s = suite(s_yaml());
        let w = estimate(&s);
        assert_eq!(w.train_steps, 2.0 * 163_840.0);
        assert_eq!(w.eval_steps, 2.0 * 72_000.0);
        assert!(w.unrated.is_empty());
        let ppo = crate::suite::rates::RATES[0];
        let step = STEP_S + 10.0 * STEP_PER_GD_S + EVAL_ACTOR_S;
        let cell = 163_840.0 / ppo.lockstep + 72_000.0 * step;
        assert!((w.cell_cpu_s[0] / cell - 1.0).abs() < 1e-12);
        assert!((w.seconds / cell - 1.0).abs() < 1e-12, "{}", w.seconds);
        assert!(!w.to_string().contains("longer than a day"));
        // The same suite in the reproducible mode trains at that mode's measured rate.
        let r = estimate(&suite(&format!("reproducible: true\n{}", s_yaml())));
        let cell = 163_840.0 / ppo.repro_lockstep + 72_000.0 * step;
        assert!((r.cell_cpu_s[0] / cell - 1.0).abs() < 1e-12);
        assert!(r.to_string().contains("in the reproducible mode"), "{r}");
    }

    /// A method's own `framework` counts: with `extreme_iters: 5` the two corner tasks of the
    /// five train 4 + 6 x 5 = 34 iterations, the other three 4 + 6 x 2 = 16, 2 x 34 + 3 x 16 =
    /// 116 iterations a cell instead of 80; with `warmup_iters: 10`, 5 x (10 + 12) = 110.
    #[test]
    fn a_methods_own_framework_counts() {
        let per_cell = |over: &str| {
            let y = s_yaml().replace(
                "learner: {kind: ppo}}",
                &format!("learner: {{kind: ppo}}, framework: {{{over}}}}}"),
            );
            estimate(&suite(&y)).train_steps / 2.0 / 2_048.0
        };
        assert_eq!(per_cell("extreme_iters: 5"), 116.0);
        assert_eq!(per_cell("warmup_iters: 10"), 110.0);
    }

    /// On a host measured at 0.4 of the rates' machine for PPO the training takes 1 / 0.4 = 2.5
    /// times as long and the evaluation the same; a factor for a learner the suite does not use
    /// changes nothing.
    #[test]
    fn a_measured_host_scales_the_training_only() {
        let s = suite(s_yaml());
        let ppo = crate::suite::rates::RATES[0];
        let step = STEP_S + 10.0 * STEP_PER_GD_S + EVAL_ACTOR_S;
        let host = |kind: &str, f: f64| HostSpeed {
            factors: [(kind.to_string(), f)].into_iter().collect(),
        };
        let w = estimate_on(&s, &host("ppo", 0.4));
        let cell = 163_840.0 / (0.4 * ppo.lockstep) + 72_000.0 * step;
        assert!((w.cell_cpu_s[0] / cell - 1.0).abs() < 1e-12);
        assert!(
            w.to_string()
                .contains("times this host's speed measured now: ppo 0.40x"),
            "{w}"
        );
        let other = estimate_on(&s, &host("sac", 0.4));
        assert_eq!(other.cell_cpu_s, estimate(&s).cell_cpu_s);
        assert_eq!(learner_kinds(&s), vec!["ppo"]);
        assert_eq!(w.slowest_method(), "P");
        assert_eq!(w.method_seconds, vec![("P".to_string(), cell / 2.0)]);
        assert!(
            w.to_string().contains(&format!(
                "\na cell of each method: P {}",
                duration(cell / 2.0)
            )),
            "{w}"
        );
        assert!(estimate(&s)
            .to_string()
            .contains("`--calibrate` measures this host"));
    }

    /// A cell of two days needs no shards but cannot be brought under a day; ten cells of 0.3
    /// days each (0.15 days of wall on two cores) fit in ceil(10 x 0.15) = 2 shards.
    #[test]
    fn shards_bring_a_suite_under_a_day() {
        let mut w = Workload {
            cells: 10,
            eval_steps: 0.0,
            train_steps: 0.0,
            learners: true,
            unrated: Vec::new(),
            seconds: 0.0,
            cell_seconds: vec![0.15 * DAY_S; 10],
            cell_cpu_s: vec![0.3 * DAY_S; 10],
            peak_bytes: 0.0,
            largest_method: 0,
            method_seconds: vec![("m".to_string(), 0.15 * DAY_S)],
            reproducible: false,
            host: None,
        };
        assert_eq!(shard_seconds(&w, 0, 1), 1.5 * DAY_S);
        assert_eq!(shards_for_a_day(&w), Some(2));
        w.seconds = 1.5 * DAY_S;
        assert!(w.to_string().contains("2 shards (`--shard K/2`"), "{w}");
        w.cell_seconds[3] = 2.0 * DAY_S;
        assert_eq!(shards_for_a_day(&w), None);
        assert!(
            w.to_string().contains(
                "no number of shards brings it under one: its longest cell alone (m) \
                           takes about 48.0 h"
            ),
            "{w}"
        );
    }

    #[test]
    fn units() {
        assert_eq!(bytes(512.0), "512.0 B");
        assert_eq!(bytes(3.0 * 1024.0 * 1024.0), "3.0 MiB");
        assert_eq!(duration(90.0), "1.5 min");
        assert_eq!(duration(7200.0), "2.0 h");
        assert_eq!(duration(16.04 * 86400.0), "16.0 days");
        assert_eq!(duration(136.4 * 86400.0), "136 days");
    }
}
