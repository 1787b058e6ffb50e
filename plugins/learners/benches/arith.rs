//! How near each learner runs to this machine's arithmetic limit (docs/design.md, "Arithmetic
//! limit"): the CPU time of one iteration of `ppo`, `tdl`, `sac` and `td3` on the UAV-MEC env
//! (N = 10 GDs, first-come-first-served, obs 25, 3 actions, 2 objectives), 64-64 networks, on
//! one thread, and of five on-policy agents trained together in lockstep
//! ([`Agent::train_lockstep`]). CPU time (`/proc/self/stat`, all threads), not wall time, so
//! that the figures hold while other work shares the cores; each line prints CPU ms per
//! iteration, env steps per CPU second and the GEMM GFLOP/s the iteration's products amount to
//! (FLOP counts from the shapes, docs/design.md).
//!
//! Run: `cargo bench -p mecbench-learners --bench arith [-- FILTER]` (only the lines whose
//! name contains FILTER, e.g. `sac`). Baselines are made in the reproducible mode: set
//! `ATEN_CPU_CAPABILITY=default MKL_CBWR=COMPATIBLE` to measure that.

use mecbench_learners::{Ppo, Sac, Td3, Tdl};
use mecbench_schedulers::Fcfs;
use mecbench_sdk::mo::{MoEnv, UavMecMoEnv};
use mecbench_sdk::{Agent, BuildContext, EnvConfig, EnvFactory, Learner, LearnerInstance, VecEnv};
use std::sync::Arc;

/// CPU seconds of this process so far (user + system, all threads).
fn cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which is in parentheses): utime is the 12th, stime 13th.
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

fn build(learner: &dyn Learner, obs_dim: usize, seed: u64, weight: f64) -> Box<dyn Agent> {
    let ctx = BuildContext {
        obs_dim,
        act_dim: 3,
        num_objectives: 2,
        weight: vec![weight, 1.0 - weight],
        seed,
        cuda: false,
    };
    match learner.build(&ctx).expect("build") {
        LearnerInstance::Agent(a) => a,
        _ => panic!("not an agent"),
    }
}

/// CPU seconds per iteration of `iters` iterations of one agent (after one untimed).
fn alone(learner: &dyn Learner, f: &EnvFactory, od: usize, envs: usize, iters: usize) -> f64 {
    let mut a = build(learner, od, 1, 0.5);
    let mut e = VecEnv::new(f, envs, 7);
    a.train(&mut e, 1).expect("train");
    let t = cpu_s();
    a.train(&mut e, iters).expect("train");
    (cpu_s() - t) / iters as f64
}

/// CPU seconds per agent-iteration of `n` agents trained in lockstep.
fn together(
    learner: &dyn Learner,
    f: &EnvFactory,
    od: usize,
    envs: usize,
    n: usize,
    iters: usize,
) -> f64 {
    let mut agents: Vec<Box<dyn Agent>> = (0..n)
        .map(|i| build(learner, od, 1 + i as u64, (i as f64 + 0.5) / n as f64))
        .collect();
    let mut e: Vec<VecEnv> = (0..n).map(|i| VecEnv::new(f, envs, 7 + i as u64)).collect();
    let (first, rest) = agents.split_first_mut().expect("agents");
    first
        .train_lockstep(rest, &mut e, 1)
        .expect("lockstep")
        .expect("train");
    let t = cpu_s();
    first
        .train_lockstep(rest, &mut e, iters)
        .expect("lockstep")
        .expect("train");
    (cpu_s() - t) / (iters * n) as f64
}

/// The lines to run: those whose name contains the first argument (all without one).
fn wanted(name: &str) -> bool {
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    filter.is_empty() || filter.iter().any(|f| name.contains(f.as_str()))
}

/// Runs and prints the line `name` if it is wanted: `run` gives CPU seconds per iteration.
fn measure(name: &str, steps: f64, gflop_per_iter: f64, run: impl FnOnce() -> f64) {
    if wanted(name) {
        line(name, run(), steps, gflop_per_iter);
    }
}

fn line(name: &str, s_per_iter: f64, steps: f64, gflop_per_iter: f64) {
    println!(
        "{name:<44} {:>9.1} ms {:>9.0} steps/cpu-s {:>7.1} GFLOP/s",
        s_per_iter * 1e3,
        steps / s_per_iter,
        gflop_per_iter / s_per_iter
    );
}

fn main() {
    tch::set_num_threads(1);
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .expect("one-thread pool");
    let f: EnvFactory = Arc::new(|| {
        Box::new(UavMecMoEnv::new(
            &EnvConfig::default(),
            1,
            Arc::new(Fcfs {}),
        )) as Box<dyn MoEnv>
    });
    let od = f().obs_dim();
    assert_eq!(od, 25, "the FLOP counts assume obs 25");
    // GFLOP per iteration (docs/design.md): PPO 10 x 2,048 rows of forward + backward of the
    // actor-critic pair, the evaluation and the rollout's actor; TDL at its defaults 60 epochs.
    let ppo_g = 1.3883;
    let tdl_g = 7.9681;
    let ppo = Ppo {
        hidden: vec![64, 64],
        ..Ppo::default()
    };
    let tdl = Tdl::default();
    let tdl_ppo_shape = Tdl {
        epochs: 10,
        minibatch_size: 64,
        value_epochs: 10,
        num_envs: 4,
        ..Tdl::default()
    };
    let iters = 3;
    measure("ppo alone (4 envs)", 2048.0, ppo_g, || {
        alone(&ppo, &f, od, 4, iters)
    });
    measure("ppo 5 in lockstep, per agent", 2048.0, ppo_g, || {
        together(&ppo, &f, od, 4, 5, iters)
    });
    measure("ppo 3 in lockstep, per agent", 2048.0, ppo_g, || {
        together(&ppo, &f, od, 4, 3, iters)
    });
    measure("tdl defaults alone (1 env)", 2048.0, tdl_g, || {
        alone(&tdl, &f, od, 1, 2)
    });
    measure(
        "tdl defaults 5 in lockstep, per agent",
        2048.0,
        tdl_g,
        || together(&tdl, &f, od, 1, 5, 2),
    );
    measure(
        "tdl defaults 3 in lockstep, per agent",
        2048.0,
        tdl_g,
        || together(&tdl, &f, od, 1, 3, 2),
    );
    measure("tdl ppo-shaped alone (4 envs)", 2048.0, ppo_g, || {
        alone(&tdl_ppo_shape, &f, od, 4, iters)
    });
    // Off-policy: 400 steps after a 256-step random warm-up, one update of batch 256 each.
    let steps = 400;
    let sac = Sac {
        hidden: vec![64, 64],
        learning_starts: 256,
        steps_per_iter: steps,
        ..Sac::default()
    };
    let td3 = Td3 {
        hidden: vec![64, 64],
        learning_starts: 256,
        steps_per_iter: steps,
        ..Td3::default()
    };
    let sf = steps as f64;
    measure("sac alone (400 updates of 256)", sf, 0.046760 * sf, || {
        alone(&sac, &f, od, 1, 1)
    });
    measure("td3 alone (400 updates of 256)", sf, 0.036094 * sf, || {
        alone(&td3, &f, od, 1, 1)
    });
    for n in [3usize, 2] {
        for (name, learner, g) in [
            ("sac", &sac as &dyn Learner, 0.046760),
            ("td3", &td3 as &dyn Learner, 0.036094),
        ] {
            let label = format!("{name} {n} in lockstep, per agent");
            measure(&label, sf, g * sf, || together(learner, &f, od, 1, n, 1));
        }
    }
}
