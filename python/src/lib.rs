//! `mecbench._core`: the harness's UAV-MEC simulator (`mecbench_sdk::UavMecEnv`) for Python.
//! The Gymnasium classes of `mecbench/` are thin layers over `Simulator` (one environment)
//! and `VectorSimulator` (N copies stepped in one call into preallocated numpy arrays, on
//! threads; `vector.rs`).
//!
//! Seeds follow the harness (`src/run/mod.rs`): a cell seed `s` puts the GDs on the map of
//! `derive_seed(s, "map", 0)`; its `k`-th evaluation episode is `derive_seed(s, "eval", k)`
//! and the `k`-th reset (from 1) of a single-policy training `VecEnv` is
//! `derive_seed(derive_seed(s, "train", 0), "train-episode", k)`.

mod options;
mod vector;

use mecbench_sdk::env::{feasible_box, max_episode_energy_j, BitsFeature, EpisodeStats};
use mecbench_sdk::{derive_seed, EnvConfig, Scheduler, UavMecEnv};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use options::{parse_options, Options};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::sync::Arc;

/// The seed of evaluation episode `episode` of cell `cell_seed`.
fn eval_episode_seed(cell_seed: u64, episode: u64) -> u64 {
    derive_seed(cell_seed, "eval", episode)
}

/// The seed of the `k`-th reset (from 1) of the harness's training VecEnv of cell `cell_seed`.
pub(crate) fn train_episode_seed(cell_seed: u64, k: u64) -> u64 {
    derive_seed(derive_seed(cell_seed, "train", 0), "train-episode", k)
}

/// The simulator on the map of cell `cell_seed`.
pub(crate) fn simulator(o: &Options, cell_seed: u64) -> UavMecEnv {
    UavMecEnv::new(
        &o.env,
        derive_seed(cell_seed, "map", 0),
        o.scheduler.clone(),
    )
}

/// Reads an action of three numbers from a numpy array (float32 or float64, any layout) or a
/// sequence.
fn action3(a: &Bound<'_, PyAny>) -> PyResult<[f64; 3]> {
    if let Ok(arr) = a.cast::<PyArray1<f32>>() {
        if arr.len() == 3 {
            // SAFETY: read under the GIL straight away; no Rust reference is kept.
            if let Ok(s) = unsafe { arr.as_slice() } {
                return Ok([s[0] as f64, s[1] as f64, s[2] as f64]);
            }
        }
    } else if let Ok(arr) = a.cast::<PyArray1<f64>>() {
        if arr.len() == 3 {
            // SAFETY: as above.
            if let Ok(s) = unsafe { arr.as_slice() } {
                return Ok([s[0], s[1], s[2]]);
            }
        }
    }
    let v: Vec<f64> = a.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "mecbench: an action is 3 numbers in [-1, 1], got {}",
            a.repr().map_or("?".into(), |r| r.to_string())
        ))
    })?;
    v.try_into().map_err(|v: Vec<f64>| {
        PyValueError::new_err(format!(
            "mecbench: an action is 3 numbers in [-1, 1], got {} numbers",
            v.len()
        ))
    })
}

/// The lowest reward vector a slot can give: the most delay (every GD's task of every slot
/// outstanding for the whole slot, N T tau task-s) and the most energy of a slot
/// ([`max_episode_energy_j`] / T), scaled, minus the penalty W on each component.
fn reward_low(c: &EnvConfig) -> [f64; 2] {
    let no_drain = EnvConfig {
        drain: false,
        ..c.clone()
    };
    let energy = max_episode_energy_j(&no_drain).unwrap_or(f64::INFINITY) / c.slots as f64;
    let delay = (c.gds * c.slots) as f64 * c.slot_s;
    [
        -delay / c.delay_scale - c.penalty,
        -energy / c.energy_scale - c.penalty,
    ]
}

/// Per observation value, its lower and upper bound (env-model.md, "Observation"); with
/// `observation.bits: log` the bits feature's bound is that of T tasks of the largest size.
fn obs_bounds(c: &EnvConfig) -> (Vec<f32>, Vec<f32>) {
    let n = c.gds;
    let mut lo = vec![0f32; 5 + 2 * n];
    let mut hi = vec![1f32; 5 + 2 * n];
    if c.bits_feature() == BitsFeature::Log {
        // A GD buffers at most one task a slot, each of at most task_bits.max bits.
        let most = (c.slots as f64 * c.task_bits.max / c.bits_scale_bits()).ln_1p();
        for i in 0..n {
            hi[6 + 2 * i] = (most * (1.0 + 1e-6)) as f32;
        }
    }
    if c.observes_gd_positions() {
        lo.extend(std::iter::repeat_n(-1.0, 2 * n));
        hi.extend(std::iter::repeat_n(1.0, 2 * n));
    }
    if c.observes_nearest_gd() {
        lo.extend([-1.0, -1.0, 0.0, 0.0]);
        hi.extend([1.0; 4]);
    }
    if c.observes_gd_set() {
        // Per GD: relative x and y, the head task's age, the bits feature, in the disc, the
        // current target.
        let bits_hi = hi.get(6).copied().unwrap_or(1.0);
        for _ in 0..n {
            lo.extend([-1.0, -1.0, 0.0, 0.0, 0.0, 0.0]);
            hi.extend([1.0, 1.0, 1.0, bits_hi, 1.0, 1.0]);
        }
    }
    debug_assert_eq!(lo.len(), c.obs_dim());
    (lo, hi)
}

/// The episode's objectives and breakdowns, as `info` carries them at its end.
pub(crate) fn stats_dict<'py>(py: Python<'py>, s: &EpisodeStats) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (key, value) in stats_items(s) {
        match value {
            Stat::Real(x) => d.set_item(key, x)?,
            Stat::Count(n) => d.set_item(key, n)?,
        }
    }
    Ok(d)
}

/// One end-of-episode figure: a real number or a count.
#[derive(Clone, Copy)]
pub(crate) enum Stat {
    Real(f64),
    Count(u64),
}

/// The end-of-episode figures the environments report, by name, in their order in `info`.
pub(crate) fn stats_items(s: &EpisodeStats) -> [(&'static str, Stat); 11] {
    use Stat::{Count, Real};
    [
        ("f1", Real(s.f1_task_s)),
        ("f2", Real(s.f2_j)),
        ("flight_j", Real(s.flight_j)),
        ("compute_j", Real(s.compute_j)),
        ("receive_j", Real(s.receive_j)),
        ("generated", Count(s.generated)),
        ("uploaded", Count(s.uploaded)),
        ("completed", Count(s.completed)),
        ("unfinished", Count(s.unfinished)),
        ("penalised_slots", Count(s.penalised_slots)),
        ("mean_task_delay_s", Real(s.mean_task_delay_s())),
    ]
}

/// One UAV-MEC environment. `reset_episode_seed(cell_seed, eval_episode_seed(cell_seed, k))`
/// starts evaluation episode `k` of cell `cell_seed` (its map and arrivals, as the harness
/// evaluates every method of that seed);
/// `step(action)` runs one slot and returns Gymnasium's 5-tuple.
#[pyclass(module = "mecbench._core")]
struct Simulator {
    options: Options,
    env: UavMecEnv,
    /// The cell whose map `env` holds.
    map_of: u64,
    /// True between a reset and the episode's end.
    running: bool,
    /// The actions of the episode so far (a pickled environment replays them).
    actions: Vec<[f64; 3]>,
    obs_dim: usize,
}

impl Simulator {
    fn new_obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        // SAFETY: every value is written by `observe` before the array is handed out.
        let arr = unsafe { PyArray1::<f32>::new(py, self.obs_dim, false) };
        // SAFETY: the array was just made here and is not shared.
        if let Ok(s) = unsafe { arr.as_slice_mut() } {
            self.env.observe(s);
        }
        arr
    }

    fn run_slot(&mut self, a: [f64; 3]) -> PyResult<mecbench_sdk::env::SlotOutcome> {
        if !self.running {
            return Err(PyRuntimeError::new_err(
                "mecbench: the episode is over (or never began): call reset() first",
            ));
        }
        let out = self
            .env
            .step(a)
            .map_err(|e| PyRuntimeError::new_err(format!("mecbench: {e}")))?;
        self.actions.push(a);
        self.running = !out.done;
        Ok(out)
    }
}

#[pymethods]
impl Simulator {
    /// A simulator for the given options (a suite's `env:` keys and `scheduler`); a bad option
    /// raises ValueError naming it.
    #[new]
    #[pyo3(signature = (**kwargs))]
    fn py_new(kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let options = parse_options(kwargs)?;
        let env = simulator(&options, 0);
        let obs_dim = env.obs_dim();
        Ok(Simulator {
            options,
            env,
            map_of: 0,
            running: false,
            actions: Vec::new(),
            obs_dim,
        })
    }

    /// Starts the episode of seed `episode_seed` (as `UavMecEnv::reset`) on the map of cell
    /// `cell_seed`; returns the first observation.
    fn reset_episode_seed<'py>(
        &mut self,
        py: Python<'py>,
        cell_seed: u64,
        episode_seed: u64,
    ) -> Bound<'py, PyArray1<f32>> {
        self.reset_to(cell_seed, episode_seed);
        self.new_obs(py)
    }

    /// Runs one slot: `(obs, reward, terminated, truncated, info)` with `reward` the float64
    /// vector (-D_t / D_ref, -E_t / E_ref) minus penalties; at the episode's end (`terminated`)
    /// `info` carries the episode's f1, f2 and energy parts.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let out = self.run_slot(action3(action)?)?;
        let obs = self.new_obs(py);
        // SAFETY: written in full before it is handed out.
        let rew = unsafe { PyArray1::<f64>::new(py, 2, false) };
        // SAFETY: just made, not shared.
        if let Ok(r) = unsafe { rew.as_slice_mut() } {
            r.copy_from_slice(&out.reward);
        }
        let info = if out.done {
            stats_dict(py, self.env.stats())?
        } else {
            PyDict::new(py)
        };
        (obs, rew, out.done, false, info).into_pyobject(py)
    }

    /// Replays `actions` (a list of 3-number actions) from the current state without building
    /// observations; used to restore a pickled environment mid-episode.
    fn replay(&mut self, actions: Vec<[f64; 3]>) -> PyResult<()> {
        for a in actions {
            self.run_slot(a)?;
        }
        Ok(())
    }

    /// The actions of the episode so far.
    fn actions(&self) -> Vec<[f64; 3]> {
        self.actions.clone()
    }

    /// The current observation (a new array).
    fn observe<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.new_obs(py)
    }

    /// The episode's statistics so far (the keys of the end-of-episode `info`).
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        stats_dict(py, self.env.stats())
    }

    /// True while an episode runs.
    #[getter]
    fn running(&self) -> bool {
        self.running
    }

    /// The next slot's index t.
    #[getter]
    fn slot(&self) -> usize {
        self.env.slot()
    }

    /// The UAV's position (m).
    #[getter]
    fn uav_position(&self) -> (f64, f64) {
        let p = self.env.uav_position();
        (p.x, p.y)
    }

    /// The GD positions (m), an (N, 2) array.
    #[getter]
    fn gd_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self
            .env
            .gd_positions()
            .iter()
            .map(|p| vec![p.x, p.y])
            .collect();
        PyArray2::from_vec2(py, &rows).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// Observation length.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Per observation value its (low, high) bounds, float32 arrays.
    fn obs_bounds<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>) {
        let (lo, hi) = obs_bounds(self.env.config());
        (PyArray1::from_vec(py, lo), PyArray1::from_vec(py, hi))
    }

    /// The reward vector's (low, high) bounds.
    fn reward_bounds(&self) -> ([f64; 2], [f64; 2]) {
        (reward_low(self.env.config()), [0.0, 0.0])
    }

    /// The resolved configuration (the preset's departures filled in) as the YAML a suite's
    /// `env:` would hold, and the scheduler as a method's `scheduler:`.
    fn config_yaml(&self) -> PyResult<String> {
        let env = serde_yaml::to_string(self.env.config())
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let sched = serde_yaml::to_string(&self.options.scheduler)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(format!(
            "env:\n{}scheduler:\n{}",
            indent(&env),
            indent(&sched)
        ))
    }
}

fn indent(s: &str) -> String {
    s.lines().map(|l| format!("  {l}\n")).collect()
}

impl Simulator {
    fn reset_to(&mut self, cell_seed: u64, episode_seed: u64) {
        if cell_seed != self.map_of {
            self.env = simulator(&self.options, cell_seed);
            self.map_of = cell_seed;
        }
        self.env.reset(episode_seed);
        self.actions.clear();
        self.running = true;
    }
}

/// The feasible box `[f1_box, f2_box]` of cell `cell_seed` with `episodes` evaluation episodes
/// (the hypervolume reference the harness measures a UAV-MEC cell against); `None` with
/// `drain: true`.
#[pyfunction]
#[pyo3(name = "feasible_box", signature = (cell_seed, episodes, **kwargs))]
fn py_feasible_box(
    cell_seed: u64,
    episodes: u64,
    kwargs: Option<&Bound<'_, PyDict>>,
) -> PyResult<Option<[f64; 2]>> {
    let o = parse_options(kwargs)?;
    let seeds: Vec<u64> = (0..episodes)
        .map(|e| eval_episode_seed(cell_seed, e))
        .collect();
    Ok(feasible_box(
        &o.env,
        derive_seed(cell_seed, "map", 0),
        &seeds,
        o.scheduler.clone(),
    ))
}

/// The hypervolume of a front of cost vectors (minimised) against `reference`: the harness's
/// `mecbench_pareto::hypervolume`.
#[pyfunction]
fn hypervolume(points: Vec<Vec<f64>>, reference: Vec<f64>) -> PyResult<f64> {
    mecbench_pareto::hypervolume(&points, &reference)
        .map_err(|e| PyValueError::new_err(format!("mecbench: {e}")))
}

/// The timed cell of [`time_rust_slot`] and [`time_rust_vector`]: the paper's constants with
/// `gds` GDs.
fn bench_config(gds: usize) -> EnvConfig {
    EnvConfig {
        gds,
        ..EnvConfig::default()
    }
}

/// The timings' cycle of 256 random actions (seed 7), as `cargo bench --bench slot`'s.
fn bench_actions() -> Vec<[f64; 3]> {
    use mecbench_sdk::rand::{Rng, SeedableRng};
    let mut rng = mecbench_sdk::SimRng::seed_from_u64(7);
    (0..256)
        .map(|_| [(); 3].map(|_| rng.random_range(-1.0..1.0)))
        .collect()
}

/// One timed slot: the next episode when `env`'s has ended (`episode` counts them), then a
/// step under the cycle's next action (`i` its index).
fn bench_slot(
    env: &mut UavMecEnv,
    episode: &mut u64,
    actions: &[[f64; 3]],
    i: &mut usize,
) -> PyResult<()> {
    if env.is_done() {
        *episode += 1;
        env.reset(*episode);
    }
    *i = (*i + 1) & 255;
    std::hint::black_box(env.step(actions[*i]))
        .map(|_| ())
        .map_err(|e| PyRuntimeError::new_err(format!("mecbench: {e}")))
}

/// Times the Rust slot as `cargo bench --bench slot` does (`slot_step/<scheduler>/<gds>`: the
/// paper's constants, map seed 1, a cycle of 256 random actions, a reset when the episode
/// ends): the mean seconds per `UavMecEnv::step` over `steps` steps.
#[pyfunction]
#[pyo3(signature = (steps, gds = 10, scheduler = "fcfs"))]
fn time_rust_slot(py: Python<'_>, steps: u64, gds: usize, scheduler: &str) -> PyResult<f64> {
    let _ = mecbench_schedulers::Fcfs {};
    let sched: Box<dyn Scheduler> = serde_yaml::from_str(&format!("kind: {scheduler}"))
        .map_err(|e| PyValueError::new_err(format!("mecbench: option `scheduler`: {e}")))?;
    let mut env = UavMecEnv::new(&bench_config(gds), 1, Arc::from(sched));
    let actions = bench_actions();
    py.detach(|| {
        env.reset(1);
        let (mut i, mut episode) = (0usize, 1u64);
        let t = std::time::Instant::now();
        for _ in 0..steps {
            bench_slot(&mut env, &mut episode, &actions, &mut i)?;
        }
        Ok(t.elapsed().as_secs_f64() / steps.max(1) as f64)
    })
}

/// Times `copies` simulators stepped in turn, as the vector environment steps them but with no
/// Python (each slot's step and observation into one buffer), under the random-action cycle of
/// [`time_rust_slot`]: the mean seconds per slot per copy; `observe: false` leaves out the
/// observation. It tells the vector environment's own cost from its copies'.
#[pyfunction]
#[pyo3(signature = (copies, steps, gds = 10, observe = true))]
fn time_rust_vector(
    py: Python<'_>,
    copies: usize,
    steps: u64,
    gds: usize,
    observe: bool,
) -> PyResult<f64> {
    let o = parse_options(None)?;
    let cfg = bench_config(gds);
    // As the vector environment makes and steps them: clones of one simulator, each copy
    // asking for the next one's state before its step.
    let mut envs: Vec<UavMecEnv> =
        vec![UavMecEnv::new(&cfg, 1, o.scheduler.clone()); copies.max(1)];
    let od = envs[0].obs_dim();
    let mut obs = vec![0f32; od * envs.len()];
    let actions = bench_actions();
    py.detach(|| {
        let mut episode = 0u64;
        for e in &mut envs {
            episode += 1;
            e.reset(episode);
        }
        let t = std::time::Instant::now();
        let mut i = 0usize;
        for _ in 0..steps {
            for k in 0..envs.len() {
                if let Some(next) = envs.get(k + 1) {
                    next.prefetch();
                }
                let e = &mut envs[k];
                bench_slot(e, &mut episode, &actions, &mut i)?;
                if observe {
                    e.observe(&mut obs[k * od..(k + 1) * od]);
                }
            }
        }
        std::hint::black_box(&obs);
        Ok(t.elapsed().as_secs_f64() / (steps.max(1) * envs.len() as u64) as f64)
    })
}

/// The harness's seed derivation, `mecbench_sdk::derive_seed(parent, stream, index)`.
#[pyfunction(name = "derive_seed")]
fn py_derive_seed(parent: u64, stream: &str, index: u64) -> u64 {
    derive_seed(parent, stream, index)
}

/// The episode seed of evaluation episode `episode` of cell `cell_seed`
/// (`derive_seed(cell_seed, "eval", episode)`).
#[pyfunction(name = "eval_episode_seed")]
fn py_eval_episode_seed(cell_seed: u64, episode: u64) -> u64 {
    eval_episode_seed(cell_seed, episode)
}

/// The seed of the `k`-th reset (from 1) of the harness's training VecEnv of cell `cell_seed`.
#[pyfunction(name = "train_episode_seed")]
fn py_train_episode_seed(cell_seed: u64, k: u64) -> u64 {
    train_episode_seed(cell_seed, k)
}

/// The extension module.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Simulator>()?;
    m.add_class::<vector::VectorSimulator>()?;
    m.add_function(wrap_pyfunction!(py_feasible_box, m)?)?;
    m.add_function(wrap_pyfunction!(hypervolume, m)?)?;
    m.add_function(wrap_pyfunction!(time_rust_slot, m)?)?;
    m.add_function(wrap_pyfunction!(time_rust_vector, m)?)?;
    m.add_function(wrap_pyfunction!(py_eval_episode_seed, m)?)?;
    m.add_function(wrap_pyfunction!(py_derive_seed, m)?)?;
    m.add_function(wrap_pyfunction!(py_train_episode_seed, m)?)?;
    Ok(())
}
