//! What training costs on the machine the limits are sized for: each learner's measured rate
//! (environment steps per second of one core, with its updates), from which `bench validate`
//! estimates the training time of every cell ([`crate::suite::workload`]).
//!
//! The rates come from `cargo bench -p mecbench-learners --bench arith` on this 2-core machine
//! (docs/studies/arithmetic-limit.md): CPU time, UAV-MEC paper environment (N = 10 GDs,
//! 25 observations), the learners' defaults at 64-64, in each kernel mode (native, and the
//! reproducible mode of `reproducible: true`). Each learner has two rates per mode: an agent
//! trained alone and one of a lockstep population ([`mecbench_sdk::Agent::train_lockstep`]: of
//! five for the on-policy learners, the framework's groups at N_p = 10; of three for the
//! off-policy ones, the larger group of quick.yaml's N_p = 5 on two threads). Another
//! width is estimated from the measured fraction `arith` of a step's time that is arithmetic at
//! the core's GEMM rate: that part grows with the network's multiply-adds (25 w + w^2 + 3 w for
//! hidden layers of width w), the rest (libtorch's calls, the simulator) stays.

use mecbench_sdk::LearnerWorkload;
use std::collections::BTreeMap;
use std::fmt;

/// One learner's measured rate at 64-64.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rate {
    /// The learner's `kind`.
    pub kind: &'static str,
    /// Env steps per CPU second of one agent trained alone, one update per iteration
    /// (on-policy) or one update of batch 256 per env step (off-policy).
    pub alone: f64,
    /// The same per agent of a lockstep population (the framework's path): of five on-policy
    /// agents, of three off-policy ones.
    pub lockstep: f64,
    /// The fraction of a step's time that is arithmetic at this core's GEMM rate on the
    /// learner's shapes (its achieved GFLOP/s over that rate; docs/studies/arithmetic-limit.md).
    pub arith: f64,
    /// `alone` in the reproducible mode (libtorch's portable kernels, MKL's COMPATIBLE branch).
    pub repro_alone: f64,
    /// `lockstep` in the reproducible mode.
    pub repro_lockstep: f64,
}

/// The width [`RATES`] were measured at.
pub const RATE_WIDTH: usize = 64;

/// The measured rates (docs/studies/arithmetic-limit.md, "Estimates by kernel mode"): the
/// median of three runs of the arith bench on this machine with nothing else running,
/// 2026-12-22, CPU time, in each kernel mode; the lockstep rates per agent of a population of
/// five (on-policy) or three (off-policy, the groups quick.yaml's N_p = 5 trains in). PPO's and
/// TDL's native rates are the fused update's ("The fused update"): 2026-12-22's libtorch rates
/// times the ratio fused / libtorch of medians of three measured alternated on 2026-12-23
/// (alone 5.18x and 2.63x, in lockstep 2.69x and 2.59x); `arith` stays the libtorch update's.
/// SAC's and TD3's native rates are their fused training's ("The fused off-policy training"),
/// likewise (medians of three alternated on 2026-12-23: alone 2.01x and 3.14x, in a lockstep
/// population of three 1.80x and 2.24x), and their `arith` is the fused path's fraction of the
/// limit in that population (15.8 and 18.9 GFLOP/s of 29.6): it sets how their 256-wide cells
/// scale. The reproducible rates are the fused paths' in that mode ("The reproducible mode
/// takes the fused paths"): 2026-12-22's libtorch rates of the mode times the median ratio
/// fused / libtorch of quick.yaml's cells in the mode, measured alternated on 2026-12-24
/// (PPO 3.29x, TDL 3.70x, SAC 3.77x, TD3 2.94x; cell ratios, applied to both the alone and the
/// lockstep rate).
pub const RATES: &[Rate] = &[
    Rate {
        kind: "ppo",
        alone: 37_900.0,
        lockstep: 28_600.0,
        arith: 0.13,
        repro_alone: 14_864.0,
        repro_lockstep: 25_205.0,
    },
    Rate {
        kind: "tdl",
        alone: 8_980.0,
        lockstep: 11_380.0,
        arith: 0.34,
        repro_alone: 7_252.0,
        repro_lockstep: 9_087.0,
    },
    Rate {
        kind: "sac",
        alone: 638.0,
        lockstep: 764.0,
        arith: 0.53,
        repro_alone: 645.0,
        repro_lockstep: 743.0,
    },
    Rate {
        kind: "td3",
        alone: 1_630.0,
        lockstep: 1_612.0,
        arith: 0.64,
        repro_alone: 853.0,
        repro_lockstep: 797.0,
    },
];

/// CPU seconds of one evaluation step of a learned policy beyond the simulator's own: the
/// deterministic actor on the CPU (`CpuMlp`, a 64-64 forward is about 12 kFLOP).
pub const EVAL_ACTOR_S: f64 = 3e-6;

/// How fast this host trains each learner against the machine [`RATES`] were measured on:
/// the factor multiplies every rate of that learner (`bench validate --calibrate` measures it,
/// [`crate::suite::calibrate`]). A learner without a factor keeps its recorded rates.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HostSpeed {
    /// Rate here over the recorded rate, by learner kind.
    pub factors: BTreeMap<String, f64>,
}

impl HostSpeed {
    /// The factor of `kind` (1 when it was not measured).
    pub fn factor(&self, kind: &str) -> f64 {
        self.factors.get(kind).copied().unwrap_or(1.0)
    }
}

impl fmt::Display for HostSpeed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let parts: Vec<String> = self
            .factors
            .iter()
            .map(|(k, v)| format!("{k} {v:.2}x"))
            .collect();
        write!(f, "{}", parts.join(", "))
    }
}

/// The recorded rate of the learner of kind `kind`, or `None` for a learner without one.
pub fn rate(kind: &str) -> Option<&'static Rate> {
    RATES.iter().find(|r| r.kind == kind)
}

/// A learner's training cost as its configuration states it.
#[derive(Clone, Debug, PartialEq)]
pub struct TrainingCost {
    /// Env steps of one iteration (`steps_per_iter`).
    pub steps_per_iter: f64,
    /// CPU seconds of one core per training env step, alone.
    pub alone_s: f64,
    /// The same in a lockstep population.
    pub lockstep_s: f64,
}

/// The training cost of a learner of kind `kind` (its tag) from the workload it states
/// ([`Learner::workload`](mecbench_sdk::Learner::workload)), or `None` for a learner without a
/// measured rate (a heuristic, a plugin of another crate) or that does not train. `speed`
/// multiplies the recorded rates (this host's [`HostSpeed::factor`]; 1 for the rates' machine).
pub fn training_cost(
    kind: &str,
    w: &LearnerWorkload,
    reproducible: bool,
    speed: f64,
) -> Option<TrainingCost> {
    if w.steps_per_iter == 0 {
        return None;
    }
    let width = w.hidden.iter().copied().max().unwrap_or(64);
    let (alone, lockstep) = rate_at(kind, width, reproducible)?;
    let (alone, lockstep) = (alone * speed, lockstep * speed);
    // Off-policy: updates per env step (SB3's gradient_steps / (train_freq x num_envs), -1 one
    // per step); the env steps themselves are a small part at one update a step.
    let updates = if w.gradient_steps > 0 {
        w.gradient_steps as f64 / (w.train_freq.max(1) * w.num_envs.max(1)) as f64
    } else {
        1.0
    };
    Some(TrainingCost {
        steps_per_iter: w.steps_per_iter as f64,
        alone_s: updates / alone,
        lockstep_s: updates / lockstep,
    })
}

/// Multiply-adds of one 25-observation, 3-output network of two hidden layers of `w`.
fn macs(w: f64) -> f64 {
    25.0 * w + w * w + 3.0 * w
}

/// The (alone, lockstep) rates of `kind` at hidden width `width`, in the reproducible mode or
/// not.
fn rate_at(kind: &str, width: usize, reproducible: bool) -> Option<(f64, f64)> {
    let r = rate(kind)?;
    let grow = macs(width as f64) / macs(RATE_WIDTH as f64);
    let slow = (1.0 - r.arith) + r.arith * grow;
    let (alone, lockstep) = if reproducible {
        (r.repro_alone, r.repro_lockstep)
    } else {
        (r.alone, r.lockstep)
    };
    Some((alone / slow, lockstep / slow))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn work(
        hidden: usize,
        steps_per_iter: usize,
        gradient_steps: i64,
        train_freq: usize,
    ) -> LearnerWorkload {
        LearnerWorkload {
            num_envs: 1,
            hidden: vec![hidden, hidden],
            replay: 0,
            steps_per_iter,
            gradient_steps,
            train_freq,
        }
    }

    #[test]
    fn rates_read_the_stated_workload() {
        let ppo = training_cost("ppo", &work(64, 2048, 0, 0), false, 1.0).unwrap();
        assert_eq!(ppo.steps_per_iter, 2048.0);
        assert!((ppo.alone_s - 1.0 / RATES[0].alone).abs() < 1e-15);
        assert!((ppo.lockstep_s - 1.0 / RATES[0].lockstep).abs() < 1e-15);
        // The reproducible mode's rates where the suite asks for that mode.
        let repro = training_cost("ppo", &work(64, 2048, 0, 0), true, 1.0).unwrap();
        assert!((repro.alone_s - 1.0 / RATES[0].repro_alone).abs() < 1e-15);
        assert!((repro.lockstep_s - 1.0 / RATES[0].repro_lockstep).abs() < 1e-15);
        let sac = |h: usize, g: i64, f: usize| {
            training_cost("sac", &work(h, 1000, g, f), false, 1.0).unwrap()
        };
        // 256-256 by hand: (25 + 256 + 3) 256 / ((25 + 64 + 3) 64) = 72,704 / 5,888 = 12.35
        // times the multiply-adds; with 53% of the time arithmetic, 0.47 + 0.53 x 12.348 = 7.014
        // times the time of a step.
        let s = RATES.iter().find(|r| r.kind == "sac").unwrap();
        let slow = 0.47 + 0.53 * 72_704.0 / 5_888.0;
        assert!((sac(256, -1, 1).alone_s * s.alone / slow - 1.0).abs() < 1e-12);
        assert!((slow - 7.014).abs() < 1e-3);
        // Four updates every two steps: twice the cost per step.
        assert!((sac(64, 4, 2).alone_s * s.alone - 2.0).abs() < 1e-12);
        // A learner that does not train, or without a measured rate: no estimate.
        assert!(training_cost("greedy", &LearnerWorkload::default(), false, 1.0).is_none());
        // A host that runs the reference workload at 0.45 of the rates' machine: every cost
        // over 0.45, in both modes.
        let slow = training_cost("ppo", &work(64, 2048, 0, 0), true, 0.45).unwrap();
        assert!((slow.alone_s * RATES[0].repro_alone * 0.45 - 1.0).abs() < 1e-12);
        assert!((slow.lockstep_s * RATES[0].repro_lockstep * 0.45 - 1.0).abs() < 1e-12);
        let host = HostSpeed {
            factors: [("ppo".to_string(), 0.45)].into_iter().collect(),
        };
        assert_eq!(host.factor("ppo"), 0.45);
        assert_eq!(host.factor("sac"), 1.0);
        assert_eq!(host.to_string(), "ppo 0.45x");
        assert!(training_cost("other", &work(64, 2048, 0, 0), true, 1.0).is_none());
    }
}
