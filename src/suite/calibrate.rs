//! How fast this host trains, against the machine [`RATES`](crate::suite::rates::RATES) were
//! measured on. `bench validate` (`--calibrate`, or by default for a suite the recorded rates
//! put over 10 minutes) trains each rated learner a suite uses on the reference workload of its
//! rate: the arith bench's `alone` line (`plugins/learners/benches/arith.rs`: 64-64, the UAV-MEC paper environment with
//! first-come-first-served, a one-thread pool), one agent on each core at once as a suite's
//! cells share the cores. The env steps per CPU second reached here over the recorded rate is
//! the learner's factor ([`HostSpeed`]), which multiplies every rate of that learner.
//!
//! The host's speed is not a constant of the machine type: the same binary on the same VM type
//! ran 1.6-3x slower on one day than on another, and two agents at once run each at about 0.6
//! of one alone (docs/studies/validate-calibrate.md), so a rate recorded on one day
//! plans another day's run only through such a factor. The workload runs in the native kernel
//! mode, by each learner's default backend (`auto`: the CPU kernels); the factor is applied to
//! both modes' rates.

use crate::suite::limits::MACHINE_CORES;
use crate::suite::rates::{rate, HostSpeed, RATE_WIDTH};
use mecbench_learners::{Ppo, Sac, Td3, Tdl};
use mecbench_schedulers::Fcfs;
use mecbench_sdk::mo::{MoEnv, UavMecMoEnv};
use mecbench_sdk::{Agent, BuildContext, EnvConfig, EnvFactory, Learner, LearnerInstance, VecEnv};
use std::sync::{Arc, Barrier};
use thiserror::Error;

/// Why the host could not be measured.
#[derive(Debug, Error)]
pub enum CalibrationError {
    /// The one-thread pool the workload runs in could not start.
    #[error("calibrating: cannot start a one-thread pool: {0}")]
    Pool(String),
    /// The reference learner failed to build or train.
    #[error("calibrating `{kind}`: {message}")]
    Train {
        /// The learner's kind.
        kind: String,
        /// What went wrong.
        message: String,
    },
}

/// How many times one iteration is timed (after one untimed) on each core; the rate is the
/// median, since this host's speed changes from one second to the next (the same agent's
/// iterations by up to 1.8x).
const REPEATS: usize = 3;

/// One learner's reference workload: the learner at its rate's settings, the envs it steps and
/// the env steps of one iteration.
struct Reference {
    learner: Box<dyn Learner>,
    envs: usize,
    steps_per_iter: f64,
}

/// The reference workload of `kind`, as the arith bench measures its `alone` rate.
fn reference(kind: &str) -> Option<Reference> {
    let hidden = vec![RATE_WIDTH, RATE_WIDTH];
    let (learner, envs, steps_per_iter): (Box<dyn Learner>, usize, f64) = match kind {
        "ppo" => (
            Box::new(Ppo {
                hidden,
                ..Ppo::default()
            }),
            4,
            2048.0,
        ),
        "tdl" => (Box::new(Tdl::default()), 1, 2048.0),
        // 400 steps of one update of batch 256 each (the untimed first iteration holds the
        // 256-step random warm-up).
        "sac" => (
            Box::new(Sac {
                hidden,
                learning_starts: 256,
                steps_per_iter: 400,
                ..Sac::default()
            }),
            1,
            400.0,
        ),
        "td3" => (
            Box::new(Td3 {
                hidden,
                learning_starts: 256,
                steps_per_iter: 400,
                ..Td3::default()
            }),
            1,
            400.0,
        ),
        _ => return None,
    };
    Some(Reference {
        learner,
        envs,
        steps_per_iter,
    })
}

/// CPU seconds of the calling thread so far: `CLOCK_THREAD_CPUTIME_ID` where there is one,
/// otherwise wall seconds since the first call.
fn thread_cpu_s() -> f64 {
    #[cfg(unix)]
    {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: `t` is a valid, writable timespec; the call only writes it.
        if unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) } == 0 {
            return t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9;
        }
    }
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_secs_f64()
}

/// The reference agent of `kind` (seed `seed`), its env factory and its pool of one thread.
type Setup = (Reference, rayon::ThreadPool, Box<dyn Agent>, EnvFactory);

/// Builds what [`time_agent`] trains.
fn setup(kind: &str, seed: u64) -> Result<Setup, CalibrationError> {
    let fail = |message: String| CalibrationError::Train {
        kind: kind.to_string(),
        message,
    };
    let r = reference(kind).ok_or_else(|| fail("no reference workload".into()))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| CalibrationError::Pool(e.to_string()))?;
    let factory: EnvFactory = Arc::new(|| {
        Box::new(UavMecMoEnv::new(
            &EnvConfig::default(),
            1,
            Arc::new(Fcfs {}),
        )) as Box<dyn MoEnv>
    });
    let ctx = BuildContext {
        obs_dim: factory().obs_dim(),
        act_dim: 3,
        num_objectives: 2,
        weight: vec![0.5, 0.5],
        seed,
        cuda: false,
    };
    let agent = match r.learner.build(&ctx).map_err(|e| fail(e.to_string()))? {
        LearnerInstance::Agent(a) => a,
        _ => return Err(fail("the learner built no trainable agent".into())),
    };
    Ok((r, pool, agent, factory))
}

/// The env steps per CPU second of each of [`REPEATS`] timed iterations of one agent of
/// `kind` (seed `seed`) on a pool of one thread, after one untimed iteration. Every agent of
/// the calibration waits at `barrier` before each timed iteration, so that the iterations are
/// timed while all cores work (and the barrier is passed `1 + REPEATS` times whatever fails).
fn time_agent(kind: &str, seed: u64, barrier: &Barrier) -> Result<Vec<f64>, CalibrationError> {
    let fail = |e: String| CalibrationError::Train {
        kind: kind.to_string(),
        message: e,
    };
    let (r, pool, mut agent, factory) = match setup(kind, seed) {
        Ok(s) => s,
        Err(e) => {
            for _ in 0..=REPEATS {
                barrier.wait();
            }
            return Err(e);
        }
    };
    // The whole training runs on the pool's one thread, whose CPU clock times it.
    pool.install(|| {
        let mut envs = VecEnv::new(&factory, r.envs, 6 + seed);
        let mut err = agent.train(&mut envs, 1).err().map(|e| e.to_string());
        let mut rates = Vec::with_capacity(REPEATS);
        for _ in 0..REPEATS {
            barrier.wait();
            if err.is_some() {
                continue;
            }
            let t = thread_cpu_s();
            match agent.train(&mut envs, 1) {
                Ok(_) => rates.push(r.steps_per_iter / (thread_cpu_s() - t).max(1e-9)),
                Err(e) => err = Some(e.to_string()),
            }
        }
        barrier.wait();
        match err {
            Some(e) => Err(fail(e)),
            None => Ok(rates),
        }
    })
}

/// Env steps per CPU second of `kind`'s reference workload on this host, or `None` for a
/// learner without a recorded rate: [`MACHINE_CORES`] agents train at once, one a thread, as a
/// suite's cells share the cores (two at once run each at about 0.6 of one alone on this VM:
/// docs/studies/validate-calibrate.md), and the rate is the median of their three timed iterations each.
pub fn measure_rate(kind: &str) -> Result<Option<f64>, CalibrationError> {
    if reference(kind).is_none() {
        return Ok(None);
    }
    tch::set_num_threads(1);
    let barrier = Barrier::new(MACHINE_CORES);
    let per_thread: Vec<Result<Vec<f64>, CalibrationError>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..MACHINE_CORES as u64)
            .map(|i| {
                let barrier = &barrier;
                s.spawn(move || time_agent(kind, 1 + i, barrier))
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join().unwrap_or_else(|_| {
                    Err(CalibrationError::Train {
                        kind: kind.to_string(),
                        message: "the training thread panicked".into(),
                    })
                })
            })
            .collect()
    });
    let mut rates = Vec::new();
    for r in per_thread {
        rates.extend(r?);
    }
    rates.sort_by(f64::total_cmp);
    Ok(rates.get(rates.len() / 2).copied())
}

/// Measures this host for every learner of `kinds` that has a recorded rate (each once): the
/// factor is the rate reached here over [`RATES`](crate::suite::rates::RATES)' `alone`.
pub fn measure(kinds: &[&str]) -> Result<HostSpeed, CalibrationError> {
    let mut host = HostSpeed::default();
    for r in kinds.iter().filter_map(|k| rate(k)) {
        if host.factors.contains_key(r.kind) {
            continue;
        }
        if let Some(here) = measure_rate(r.kind)? {
            host.factors.insert(r.kind.to_string(), here / r.alone);
        }
    }
    Ok(host)
}
