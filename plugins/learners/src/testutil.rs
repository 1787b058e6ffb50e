//! Environments and helpers shared by every learner's tests (compiled for tests only): one-step
//! bandits with a known optimum, a clock that ends by truncation or by a terminal, Pendulum,
//! evaluation of a deterministic policy, parameter comparison, and the environment-driven
//! budgets of the ignored validation tests.

use mecbench_sdk::mo::{MoEnv, Pendulum};
use mecbench_sdk::{derive_seed, Agent, BuildContext, EnvFactory, VecEnv};
use std::sync::Arc;
use tch::nn;

/// A one-step bandit with a constant observation and two objectives r_k = -(a - targets_k)^2
/// of the action a, clamped to [-1, 1] first where `clamp` is set.
pub struct Bandit {
    targets: [f64; 2],
    clamp: bool,
}

impl Bandit {
    /// Objectives (-(a - 0.9)^2, -(a + 0.5)^2): the optimum of w . r is a* = 0.9 w1 - 0.5 w2.
    pub fn free() -> Bandit {
        Bandit {
            targets: [0.9, -0.5],
            clamp: false,
        }
    }

    /// Objectives (-(a - 0.2)^2, -(a - 0.8)^2) of the action clamped to [-1, 1]: under
    /// w = (0.5, 0.5) the best action is 0.5 (the off-policy tests).
    pub fn clamped() -> Bandit {
        Bandit {
            targets: [0.2, 0.8],
            clamp: true,
        }
    }
}

impl MoEnv for Bandit {
    fn obs_dim(&self) -> usize {
        1
    }
    fn act_dim(&self) -> usize {
        1
    }
    fn num_objectives(&self) -> usize {
        2
    }
    fn reset(&mut self, _seed: u64, obs: &mut [f32]) {
        obs[0] = 1.0;
    }
    fn step(&mut self, action: &[f32], obs: &mut [f32], reward: &mut [f64]) -> bool {
        let a = if self.clamp {
            action[0].clamp(-1.0, 1.0)
        } else {
            action[0]
        } as f64;
        // a - (-0.5) is a + 0.5 exactly.
        reward[0] = -(a - self.targets[0]).powi(2);
        reward[1] = -(a - self.targets[1]).powi(2);
        obs[0] = 1.0;
        true
    }
}

/// A clock: the observation is the step count t, the reward (1, 0.5), and the episode
/// ends after `len` steps, by a time limit it does not show (`truncates`) or as a terminal.
pub struct Clock {
    t: usize,
    len: usize,
    truncates: bool,
}

impl MoEnv for Clock {
    fn obs_dim(&self) -> usize {
        1
    }
    fn act_dim(&self) -> usize {
        1
    }
    fn num_objectives(&self) -> usize {
        2
    }
    fn reset(&mut self, _seed: u64, obs: &mut [f32]) {
        self.t = 0;
        obs[0] = 0.0;
    }
    fn step(&mut self, _action: &[f32], obs: &mut [f32], reward: &mut [f64]) -> bool {
        self.t += 1;
        obs[0] = self.t as f32;
        reward[0] = 1.0;
        reward[1] = 0.5;
        self.t >= self.len
    }
    fn truncated(&self) -> bool {
        self.truncates && self.t >= self.len
    }
}

/// Factory of [`Clock`].
pub fn clock(len: usize, truncates: bool) -> EnvFactory {
    Arc::new(move || {
        Box::new(Clock {
            t: 0,
            len,
            truncates,
        }) as Box<dyn MoEnv>
    })
}

/// Factory of [`Bandit::free`].
pub fn bandit() -> EnvFactory {
    Arc::new(|| Box::new(Bandit::free()) as Box<dyn MoEnv>)
}

/// Factory of the one-objective pendulum.
pub fn pendulum() -> EnvFactory {
    Arc::new(|| Box::new(Pendulum::new(false)) as Box<dyn MoEnv>)
}

/// Mean return vector of the deterministic policy over `episodes` episodes with seeds
/// 10_000 + i.
pub fn evaluate(agent: &mut dyn Agent, factory: &EnvFactory, episodes: usize) -> Vec<f64> {
    let mut env = factory();
    let mut obs = vec![0f32; env.obs_dim()];
    let mut act = vec![0f32; env.act_dim()];
    let mut r = vec![0f64; env.num_objectives()];
    let mut total = vec![0f64; env.num_objectives()];
    for i in 0..episodes {
        env.reset(10_000 + i as u64, &mut obs);
        loop {
            agent.act(&obs, true, &mut act);
            let done = env.step(&act, &mut obs, &mut r);
            total.iter_mut().zip(&r).for_each(|(t, x)| *t += x);
            if done {
                break;
            }
        }
    }
    total.iter().map(|t| t / episodes as f64).collect()
}

/// Every variable of two var stores is bit-identical.
pub fn same_params(a: &tch::nn::VarStore, b: &tch::nn::VarStore) -> bool {
    let va = a.variables();
    let vb = b.variables();
    va.len() == vb.len()
        && va
            .iter()
            .all(|(k, t)| vb.get(k).is_some_and(|u| t.equal(u)))
}

/// The largest absolute difference between same-named variables of two stores (infinite when
/// their names or shapes differ).
pub fn max_param_diff(a: &tch::nn::VarStore, b: &tch::nn::VarStore) -> f64 {
    let (va, vb) = (a.variables(), b.variables());
    if va.len() != vb.len() {
        return f64::INFINITY;
    }
    va.iter()
        .map(|(k, t)| match vb.get(k) {
            Some(u) if u.size() == t.size() => (t - u).abs().max().double_value(&[]),
            _ => f64::INFINITY,
        })
        .fold(0.0, f64::max)
}

/// The environment variable `name` parsed as a `T`, or `default` when unset or unparsable
/// (the ignored validation tests' budgets).
pub fn env_or<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// A learner config from the YAML in the environment variable `name` (e.g. "gamma: 0.9"),
/// or the defaults when it is unset; panics on bad YAML (the ignored validation tests).
pub fn cfg_from_env<T: serde::de::DeserializeOwned + Default>(name: &str) -> T {
    match std::env::var(name) {
        Ok(y) => serde_yaml::from_str(&y).unwrap_or_else(|e| panic!("{name}: {e}")),
        Err(_) => T::default(),
    }
}

/// A fresh scratch directory under the system temp dir.
pub fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("mecbench-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// One copy of [`Bandit::clamped`].
pub fn bandit_envs() -> VecEnv {
    let f: EnvFactory = Arc::new(|| Box::new(Bandit::clamped()) as Box<dyn MoEnv>);
    VecEnv::new(&f, 1, 1)
}

/// `n` copies of the one-objective pendulum, seeded from `seed`.
pub fn pendulum_envs(n: usize, seed: u64) -> VecEnv {
    let f: EnvFactory = Arc::new(|| Box::new(Pendulum::new(false)) as Box<dyn MoEnv>);
    VecEnv::new(&f, n, seed)
}

/// Mean return of the deterministic policy over `episodes` fixed Pendulum episodes.
pub fn eval_pendulum(agent: &mut dyn Agent, episodes: u64) -> f64 {
    let mut total = 0.0;
    for k in 0..episodes {
        let mut env = Pendulum::new(false);
        let mut obs = [0f32; 3];
        let mut r = [0f64; 1];
        let mut a = [0f32; 1];
        env.reset(derive_seed(2024, "eval-episode", k), &mut obs);
        loop {
            agent.act(&obs.clone(), true, &mut a);
            let done = env.step(&a, &mut obs, &mut r);
            total += r[0];
            if done {
                break;
            }
        }
    }
    total / episodes as f64
}

/// Trains on Pendulum (one objective) for 20,000 steps, evaluating every 2,000; prints the
/// curve and returns the final evaluation.
pub fn pendulum_validation(name: &str, agent: &mut dyn Agent) -> f64 {
    tch::set_num_threads(1);
    let mut envs = pendulum_envs(1, 11);
    let start = std::time::Instant::now();
    let mut last = f64::NEG_INFINITY;
    let mut steps = 0;
    while steps < 20_000 {
        let rep = agent.train(&mut envs, 2).expect("train");
        steps += rep.env_steps;
        last = eval_pendulum(agent, 10);
        println!(
            "{name} pendulum: {steps:>6} steps, deterministic return {last:>8.1} (10 episodes), \
             {:.1} s, losses {:?}",
            start.elapsed().as_secs_f64(),
            rep.losses
        );
    }
    last
}
/// True when both lists of VarStores hold the same names with bit-identical values.
pub(crate) fn stores_equal(a: &[&nn::VarStore], b: &[&nn::VarStore]) -> bool {
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            let (vx, vy) = (x.variables(), y.variables());
            vx.len() == vy.len()
                && vx.iter().all(|(k, t)| {
                    vy.get(k)
                        .is_some_and(|u| t.size() == u.size() && t.equal(u))
                })
        })
}

/// The build context of a one-dimensional, two-objective env (the bandits, the clock) under
/// `weight`, on the CPU.
pub fn bandit_ctx(weight: [f64; 2], seed: u64) -> BuildContext {
    BuildContext {
        obs_dim: 1,
        act_dim: 1,
        num_objectives: 2,
        weight: weight.to_vec(),
        seed,
        cuda: false,
    }
}

/// The build context of the one-objective pendulum, on the CPU.
pub fn pendulum_ctx(seed: u64) -> BuildContext {
    BuildContext {
        obs_dim: 3,
        act_dim: 1,
        num_objectives: 1,
        weight: vec![1.0],
        seed,
        cuda: false,
    }
}

/// On one thread: `train(seed)` twice, then `train(seed + 1)`, in that order (the determinism
/// tests compare the first two and tell the third apart).
pub fn trained_twice_and_once_more<T>(train: impl Fn(u64) -> T, seed: u64) -> (T, T, T) {
    tch::set_num_threads(1);
    let a = train(seed);
    let b = train(seed);
    let c = train(seed + 1);
    (a, b, c)
}

/// A synthetic set task for the set policy (`policy: set`): `gds` GDs, each with a row of
/// `GD_SET_ROW` features at the end of the observation (the `observation.gd_set` contract) after a head of
/// 5 values; the action is one score per GD, then a speed and a share. A step's reward is
/// (1 if the highest score is the GD with the largest first feature, else 0; minus the
/// squared speed a_{N+1}): the first objective asks for the right GD, the second for a zero
/// speed. Episodes of 8 steps; the features are redrawn every step from the reset's seed.
pub struct SetPick {
    gds: usize,
    /// The pick counts only in every `every`-th step (from the first); 1: every step.
    every: usize,
    t: usize,
    rng: mecbench_sdk::SimRng,
    best: usize,
}

impl SetPick {
    /// A task of `gds` GDs.
    pub fn new(gds: usize) -> SetPick {
        SetPick::sparse(gds, 1)
    }

    /// A task of `gds` GDs whose pick counts only in steps 0, `every`, 2 `every`, ... of an
    /// episode: elsewhere the first objective is 0 whatever the scores, and
    /// [`MoEnv::decided`] says that no score decided (the speed always does).
    pub fn sparse(gds: usize, every: usize) -> SetPick {
        SetPick {
            gds,
            every: every.max(1),
            t: 0,
            rng: mecbench_sdk::rng::stream_rng(0, "set-pick", 0),
            best: 0,
        }
    }

    /// Draws a new observation (and the GD to pick).
    fn draw(&mut self, obs: &mut [f32]) {
        use rand::Rng;
        obs[..5]
            .iter_mut()
            .for_each(|x| *x = self.rng.random::<f32>());
        obs[2] = self.t as f32 / 8.0;
        let mut best = (f32::MIN, 0);
        for i in 0..self.gds {
            let row = &mut obs[5 + ROW * i..5 + ROW * (i + 1)];
            row.iter_mut().for_each(|x| *x = self.rng.random::<f32>());
            if row[0] > best.0 {
                best = (row[0], i);
            }
        }
        self.best = best.1;
    }
}

impl MoEnv for SetPick {
    fn obs_dim(&self) -> usize {
        5 + ROW * self.gds
    }
    fn act_dim(&self) -> usize {
        self.gds + 2
    }
    fn num_objectives(&self) -> usize {
        2
    }
    fn reset(&mut self, seed: u64, obs: &mut [f32]) {
        self.rng = mecbench_sdk::rng::stream_rng(seed, "set-pick", 0);
        self.t = 0;
        self.draw(obs);
    }
    fn step(&mut self, action: &[f32], obs: &mut [f32], reward: &mut [f64]) -> bool {
        let n = self.gds;
        let pick = (0..n).fold(0, |b, i| if action[i] > action[b] { i } else { b });
        let counts = self.t % self.every == 0;
        reward[0] = f64::from(u8::from(counts && pick == self.best));
        reward[1] = -f64::from(action[n] * action[n]);
        self.t += 1;
        self.draw(obs);
        self.t >= 8
    }
    fn truncated(&self) -> bool {
        false
    }
    fn decided(&self, mask: &mut [f32]) -> bool {
        if self.every == 1 {
            return false;
        }
        // After the step, `t` counts it: the step was t - 1 (none before the first step).
        let counted = self.t.checked_sub(1).is_some_and(|t| t % self.every == 0);
        let scores = if counted { 1.0 } else { 0.0 };
        mask[..self.gds].fill(scores);
        mask[self.gds..].fill(1.0);
        true
    }
}

/// The values per GD row of [`SetPick`] (the env's `observation.gd_set` rows).
pub const ROW: usize = mecbench_sdk::env::GD_SET_ROW;

/// Factory of [`SetPick`] with `gds` GDs.
pub fn set_pick(gds: usize) -> EnvFactory {
    Arc::new(move || Box::new(SetPick::new(gds)) as Box<dyn MoEnv>)
}

/// Factory of [`SetPick::sparse`].
pub fn sparse_set_pick(gds: usize, every: usize) -> EnvFactory {
    Arc::new(move || Box::new(SetPick::sparse(gds, every)) as Box<dyn MoEnv>)
}
