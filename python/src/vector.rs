//! `VectorSimulator`: N copies of the simulator on one cell's map, stepped in one call into
//! preallocated numpy arrays, on threads with the GIL released.
//!
//! A step splits the copies into fixed jobs of [`COPIES_PER_JOB`] copies; the calling thread
//! and the pool's threads take jobs in turn until none is left. Each copy's slot depends only
//! on its own state and action, and the copies whose episode ended are reset afterwards, in
//! copy order, so the results are the same whatever the thread count.

use crate::options::{parse_options, Options};
use crate::{simulator, stats_dict, stats_items, train_episode_seed, Stat};
use mecbench_sdk::env::{EpisodeStats, StepError};
use mecbench_sdk::UavMecEnv;
use numpy::ndarray::{Array1, Array2};
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Copies per job of a step: the split of the copies into jobs, fixed whatever the thread
/// count (16 copies of the paper's cell are about 5-15 us of work, far more than taking a job).
pub(crate) const COPIES_PER_JOB: usize = 16;

/// A copy's step failed.
struct CopyError {
    copy: usize,
    error: StepError,
}

/// One job of a step: copies `first..first + envs.len()` and their rows of the buffers.
struct Job<'a> {
    first: usize,
    envs: &'a mut [UavMecEnv],
    actions: &'a [f64],
    obs: &'a mut [f32],
    rewards: &'a mut [f64],
    done: &'a mut [bool],
    final_obs: &'a mut [f32],
    final_stats: &'a mut [EpisodeStats],
    result: Result<(), CopyError>,
}

impl Job<'_> {
    /// Steps each copy once, writing its reward, flag and observation; a copy whose episode
    /// ended also leaves its last observation in `final_obs` and its statistics in
    /// `final_stats` (it is reset later, in copy order); the other copies' rows there are left
    /// as they were. Stops at the first copy that fails.
    fn run(&mut self, od: usize) {
        for i in 0..self.envs.len() {
            // The next copy's state comes into the cache while this one steps.
            if let Some(next) = self.envs.get(i + 1) {
                next.prefetch();
            }
            let env = &mut self.envs[i];
            let a = &self.actions[3 * i..3 * i + 3];
            let out = match env.step([a[0], a[1], a[2]]) {
                Ok(out) => out,
                Err(error) => {
                    self.result = Err(CopyError {
                        copy: self.first + i,
                        error,
                    });
                    return;
                }
            };
            self.rewards[2 * i..2 * i + 2].copy_from_slice(&out.reward);
            self.done[i] = out.done;
            let row = &mut self.obs[i * od..(i + 1) * od];
            env.observe(row);
            if out.done {
                self.final_obs[i * od..(i + 1) * od].copy_from_slice(row);
                self.final_stats[i].clone_from(env.stats());
            }
        }
    }
}

/// Runs `jobs` on the calling thread and `pool`'s threads (each takes the next job not yet
/// taken); the first failure in copy order, if any.
fn run_jobs(
    pool: Option<&rayon::ThreadPool>,
    jobs: Vec<Job<'_>>,
    od: usize,
) -> Result<(), CopyError> {
    let jobs: Vec<Mutex<Job<'_>>> = jobs.into_iter().map(Mutex::new).collect();
    let next = AtomicUsize::new(0);
    let work = || loop {
        let j = next.fetch_add(1, Ordering::Relaxed);
        let Some(job) = jobs.get(j) else { break };
        // A job is taken by one thread only: the lock is never contended, nor poisoned (a
        // panic in a step would end the process through pyo3 first).
        if let Ok(mut job) = job.lock() {
            job.run(od);
        }
    };
    match pool {
        Some(pool) if jobs.len() > 1 => pool.in_place_scope(|s| {
            for _ in 0..pool.current_num_threads().min(jobs.len() - 1) {
                s.spawn(|_| work());
            }
            work();
        }),
        _ => work(),
    }
    for job in jobs {
        match job.into_inner() {
            Ok(job) => job.result?,
            Err(_) => unreachable!("a job's lock is never poisoned"),
        }
    }
    Ok(())
}

/// N copies of the environment on the map of one cell, stepped in one call with automatic
/// reset in the same step (Gymnasium's `AutoresetMode.SAME_STEP`, the harness's `VecEnv`): a
/// copy whose episode ends is reset at once, its last observation kept in `final_obs`. The
/// episodes are those of the harness's single-policy training `VecEnv` of the cell: copies
/// reset in turn (copy order, then step order) take the reset counter's next value `k`, episode
/// seed `derive_seed(derive_seed(s, "train", 0), "train-episode", k)`. The copies are stepped
/// on `threads` threads (the calling one included) with the GIL released; the results do not
/// depend on the thread count.
#[pyclass(module = "mecbench._core")]
pub(crate) struct VectorSimulator {
    options: Options,
    envs: Vec<UavMecEnv>,
    cell_seed: u64,
    resets: u64,
    obs_dim: usize,
    /// The threads besides the caller's (`None` with one thread).
    pool: Option<rayon::ThreadPool>,
    threads: usize,
    /// The last step's actions, row by row.
    actions: Vec<f64>,
    // The buffers are numpy arrays over memory that Rust allocated (not numpy's own data), so
    // Python cannot reallocate them (`resize` refuses) while a step writes into them.
    obs: Py<PyArray2<f32>>,
    rewards: Py<PyArray2<f64>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    final_obs: Py<PyArray2<f32>>,
    /// Per copy, the statistics of its last episode that ended (valid where `ended`).
    final_stats: Vec<EpisodeStats>,
    /// Per copy, whether its episode ended at the last step.
    ended: Vec<bool>,
    started: bool,
}

impl VectorSimulator {
    fn next_seed(&mut self) -> u64 {
        self.resets += 1;
        train_episode_seed(self.cell_seed, self.resets)
    }

    /// Reads `actions` ((num_envs, 3), float32 or float64 numpy, or nested sequences) into
    /// `self.actions`.
    fn read_actions(&mut self, actions: &Bound<'_, PyAny>) -> PyResult<()> {
        let n = self.envs.len();
        if let Ok(a) = actions.cast::<PyUntypedArray>() {
            if a.shape() != [n, 3] {
                return Err(PyValueError::new_err(format!(
                    "mecbench: actions must have shape ({n}, 3), got {:?}",
                    a.shape()
                )));
            }
        }
        self.actions.clear();
        if let Ok(a) = actions.cast::<PyArray2<f64>>() {
            let a = a.readonly();
            match a.as_slice() {
                Ok(s) => self.actions.extend_from_slice(s),
                Err(_) => self.actions.extend(a.as_array().iter()),
            }
        } else if let Ok(a) = actions.cast::<PyArray2<f32>>() {
            let a = a.readonly();
            match a.as_slice() {
                Ok(s) => self.actions.extend(s.iter().map(|&x| f64::from(x))),
                Err(_) => self
                    .actions
                    .extend(a.as_array().iter().map(|&x| f64::from(x))),
            }
        } else {
            let rows: Vec<Vec<f64>> = actions
                .extract()
                .map_err(|_| PyValueError::new_err("mecbench: actions must be (num_envs, 3)"))?;
            if rows.iter().any(|r| r.len() != 3) {
                return Err(PyValueError::new_err(
                    "mecbench: actions must be (num_envs, 3)",
                ));
            }
            self.actions.extend(rows.into_iter().flatten());
        }
        if self.actions.len() != 3 * n {
            return Err(PyValueError::new_err(format!(
                "mecbench: actions must have shape ({n}, 3), got {} numbers",
                self.actions.len()
            )));
        }
        Ok(())
    }
}

#[pymethods]
impl VectorSimulator {
    /// `num_envs` copies for the given options, stepped on `threads` threads (the calling one
    /// included; one by default, none more than the jobs of 16 copies are used).
    #[new]
    #[pyo3(signature = (num_envs, threads = 1, **kwargs))]
    fn py_new(
        py: Python<'_>,
        num_envs: usize,
        threads: usize,
        kwargs: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err(
                "mecbench: num_envs must be at least 1",
            ));
        }
        if threads == 0 {
            return Err(PyValueError::new_err(
                "mecbench: threads must be at least 1",
            ));
        }
        let options = parse_options(kwargs)?;
        // Clones of one simulator: they share its configuration, physics constants and map.
        let envs: Vec<UavMecEnv> = vec![simulator(&options, 0); num_envs];
        let od = envs[0].obs_dim();
        let jobs = num_envs.div_ceil(COPIES_PER_JOB);
        let threads = threads.min(jobs);
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads - 1)
                    .thread_name(|i| format!("mecbench-vec-{i}"))
                    .build()
                    .map_err(|e| PyRuntimeError::new_err(format!("mecbench: threads: {e}")))?,
            )
        } else {
            None
        };
        let mat = |cols: usize| Array2::<f32>::zeros((num_envs, cols));
        Ok(VectorSimulator {
            obs: PyArray2::from_owned_array(py, mat(od)).unbind(),
            rewards: PyArray2::from_owned_array(py, Array2::<f64>::zeros((num_envs, 2))).unbind(),
            terminated: PyArray1::from_owned_array(py, Array1::from_elem(num_envs, false)).unbind(),
            truncated: PyArray1::from_owned_array(py, Array1::from_elem(num_envs, false)).unbind(),
            final_obs: PyArray2::from_owned_array(py, mat(od)).unbind(),
            final_stats: vec![EpisodeStats::default(); num_envs],
            ended: vec![false; num_envs],
            options,
            envs,
            cell_seed: 0,
            resets: 0,
            obs_dim: od,
            pool,
            threads,
            actions: Vec::with_capacity(3 * num_envs),
            started: false,
        })
    }

    /// Resets every copy onto the map of cell `cell_seed` with the training stream's first
    /// `num_envs` episodes; returns the observation buffer (num_envs, obs_dim).
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        cell_seed: u64,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if cell_seed != self.cell_seed || !self.started {
            let first = simulator(&self.options, cell_seed);
            for e in &mut self.envs {
                e.clone_from(&first);
            }
        }
        self.cell_seed = cell_seed;
        let obs = self.obs.bind(py).clone();
        // SAFETY: the buffer is this object's; no Rust reference outlives the call.
        let o =
            unsafe { obs.as_slice_mut() }.map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let od = self.obs_dim;
        for (i, env) in self.envs.iter_mut().enumerate() {
            env.reset(train_episode_seed(cell_seed, i as u64 + 1));
            env.observe(&mut o[i * od..(i + 1) * od]);
        }
        self.resets = self.envs.len() as u64;
        self.ended.fill(false);
        self.started = true;
        Ok(obs)
    }

    /// Steps every copy with its row of `actions` (num_envs, 3), float32 or float64, into the
    /// preallocated buffers `(obs, rewards, terminated, truncated)`, resetting the copies whose
    /// episode ended; returns the number of copies whose episode ended.
    fn step(&mut self, py: Python<'_>, actions: &Bound<'_, PyAny>) -> PyResult<usize> {
        if !self.started {
            return Err(PyRuntimeError::new_err("mecbench: call reset() first"));
        }
        self.read_actions(actions)?;
        let (od, c) = (self.obs_dim, COPIES_PER_JOB);
        let (obs, rewards, terms, truncs, fin) = (
            self.obs.bind(py).clone(),
            self.rewards.bind(py).clone(),
            self.terminated.bind(py).clone(),
            self.truncated.bind(py).clone(),
            self.final_obs.bind(py).clone(),
        );
        let err = |e: numpy::AsSliceError| PyRuntimeError::new_err(e.to_string());
        // SAFETY: these buffers are this object's and contiguous, over memory Rust allocated,
        // which Python can neither free (this object holds them) nor reallocate; the slices
        // live only for this call. While the GIL is released below, another Python thread that
        // reads or writes them races with the step, as with any environment stepped from two
        // threads at once.
        let (o, r, t, tr, f) = unsafe {
            (
                obs.as_slice_mut().map_err(err)?,
                rewards.as_slice_mut().map_err(err)?,
                terms.as_slice_mut().map_err(err)?,
                truncs.as_slice_mut().map_err(err)?,
                fin.as_slice_mut().map_err(err)?,
            )
        };
        let jobs: Vec<Job<'_>> = self
            .envs
            .chunks_mut(c)
            .zip(self.actions.chunks(3 * c))
            .zip(o.chunks_mut(c * od))
            .zip(r.chunks_mut(2 * c))
            .zip(t.chunks_mut(c))
            .zip(f.chunks_mut(c * od))
            .zip(self.final_stats.chunks_mut(c))
            .enumerate()
            .map(
                |(j, ((((((envs, actions), obs), rewards), done), final_obs), final_stats))| Job {
                    first: j * c,
                    envs,
                    actions,
                    obs,
                    rewards,
                    done,
                    final_obs,
                    final_stats,
                    result: Ok(()),
                },
            )
            .collect();
        let pool = self.pool.as_ref();
        py.detach(|| run_jobs(pool, jobs, od)).map_err(|e| {
            PyRuntimeError::new_err(format!("mecbench: copy {}: {}", e.copy, e.error))
        })?;
        tr.fill(false);
        self.ended.copy_from_slice(t);
        // The copies whose episode ended take the next episode seeds in copy order.
        let mut ended = 0;
        for i in 0..self.envs.len() {
            if t[i] {
                ended += 1;
                let s = self.next_seed();
                self.envs[i].reset(s);
                self.envs[i].observe(&mut o[i * od..(i + 1) * od]);
            }
        }
        Ok(ended)
    }

    /// The buffers `(obs, rewards, terminated, truncated, final_obs)` the steps write into.
    fn buffers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(
            py,
            [
                self.obs.bind(py).clone().into_any(),
                self.rewards.bind(py).clone().into_any(),
                self.terminated.bind(py).clone().into_any(),
                self.truncated.bind(py).clone().into_any(),
                self.final_obs.bind(py).clone().into_any(),
            ],
        )
    }

    /// Per copy, the end-of-episode statistics of the episode the last step ended (`None` for
    /// the others).
    fn final_stats<'py>(&self, py: Python<'py>) -> PyResult<Vec<Option<Bound<'py, PyDict>>>> {
        self.final_stats
            .iter()
            .zip(&self.ended)
            .map(|(s, &ended)| ended.then(|| stats_dict(py, s)).transpose())
            .collect()
    }

    /// The end-of-episode statistics of the episodes the last step ended, as one array per
    /// figure over the copies (float64 for the real figures, int64 for the counts; 0 for the
    /// copies whose episode did not end): what `final_stats` gives, without a dictionary per
    /// copy.
    fn final_info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let rows: Vec<Option<[(&str, Stat); 11]>> = self
            .final_stats
            .iter()
            .zip(&self.ended)
            .map(|(s, &ended)| ended.then(|| stats_items(s)))
            .collect();
        for (k, (key, kind)) in stats_items(&EpisodeStats::default())
            .into_iter()
            .enumerate()
        {
            let column = rows.iter().map(|r| r.map(|r| r[k].1));
            match kind {
                Stat::Real(_) => {
                    let v: Vec<f64> = column
                        .map(|x| match x {
                            Some(Stat::Real(x)) => x,
                            _ => 0.0,
                        })
                        .collect();
                    d.set_item(key, PyArray1::from_vec(py, v))?;
                }
                Stat::Count(_) => {
                    let v: Vec<i64> = column
                        .map(|x| match x {
                            Some(Stat::Count(c)) => c as i64,
                            _ => 0,
                        })
                        .collect();
                    d.set_item(key, PyArray1::from_vec(py, v))?;
                }
            }
        }
        Ok(d)
    }

    /// Number of copies.
    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }

    /// Threads a step runs on (the calling one included).
    #[getter]
    fn threads(&self) -> usize {
        self.threads
    }

    /// Resets taken so far (the training stream's counter k).
    #[getter]
    fn resets(&self) -> u64 {
        self.resets
    }
}
