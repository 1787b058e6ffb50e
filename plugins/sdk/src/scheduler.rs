//! The scheduler plugin kind: orders the tasks waiting in the UAV's queue (env-model.md, step 5),
//! and the helpers schedulers share ([`sort_by_key_then_arrival`], [`schedule_cost`],
//! [`is_permutation`]).
//!
//! # The contract
//!
//! The UAV has one non-preemptive CPU. A [`Scheduler`] decides the order in which it runs the
//! tasks uploaded to the UAV and not yet started. The simulator ([`UavMecEnv`](crate::UavMecEnv))
//! works with it like this:
//!
//! - **When it is called.** At most once per slot, in step 5, after the slot's uplink (step 4)
//!   and before the move (step 6): only when the queue holds a task and the CPU is free before
//!   the slot ends. While one long task keeps the CPU busy through a whole slot, or the queue
//!   is empty, it is not called. With `drain: true` it is called once more after the last slot,
//!   on what is left, with `cpu_free_s` at or after the horizon T tau.
//! - **What it may assume.** Times are seconds from the episode's start; slot t covers
//!   `[t tau, (t + 1) tau)`. `cpu_free_s` is when the CPU can start the first task: the end of
//!   the task it is running or the start of the slot, whichever is later, and before the end
//!   of the slot. `queue` holds every task uploaded and not yet started, in upload order (`seq`
//!   ascending; not necessarily by `arrival_s`, since GDs upload side by side). The uplink of
//!   the whole slot is worked out before the scheduler runs, so every task uploaded in this
//!   slot is in the queue, with its arrival time, which may lie after `cpu_free_s`, later in
//!   the slot. It knows nothing of later uploads.
//! - **How the CPU runs the order.** Each task starts at the later of the previous task's end
//!   (first: `cpu_free_s`) and its own arrival: the CPU *waits* for a task that has not arrived,
//!   even when a task later in the order is already there. Once started a task runs to its end,
//!   into later slots if need be. The first task in the order that would start at or after
//!   the slot's end, and every task after it, is not started: those stay in the queue, with the
//!   next slot's uploads, and are ordered again from scratch at the next call (the previous
//!   order is not kept). [`schedule_cost`] is the cost of an order under these rules.
//! - **What it must return.** A permutation of `0..queue.len()` in `order` (the buffer holds
//!   the previous call's order: clear it first). Anything else (a missing, repeated or
//!   out-of-range index) stops the episode with [`StepError::BadOrder`](crate::env::StepError),
//!   ``scheduler `<tag>` returned an order that is not a permutation of its queue``, in every
//!   slot and in the drain alike; the harness records it as that cell's error and fails the
//!   cell (exit 1), while the other cells run on.
//! - **Rejecting a parameter.** A scheduler has no build step and never sees the map, so its
//!   parameters are checked by serde while the suite is read (`deny_unknown_fields`, and
//!   `#[serde(deserialize_with = "mecbench_sdk::validate::positive")]` and its siblings for
//!   ranges): the error names the file, line and key, and nothing runs (exit 2).
//! - **Determinism.** `order` takes `&self`: a scheduler is plain configuration, one value shared
//!   by every cell and thread (`Send + Sync`), and keeps no state between calls (per-thread
//!   scratch space is fine if the result does not depend on it). Every random draw comes from
//!   `rng`, the episode's scheduler stream: it is seeded from the episode's seed at every
//!   [`reset`](crate::UavMecEnv::reset), and only the scheduler draws from it, so a seed gives
//!   the same orders on every run, for every method and thread.

use crate::SimRng;
use std::fmt::Debug;

/// A task uploaded to the UAV and not yet started.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QueuedTask {
    /// Time its last bit reaches the UAV, a_k (s). May lie later in the current slot.
    pub arrival_s: f64,
    /// Its computing time on the UAV's CPU, D^U_k = O_k mu_k / f_U (s).
    pub work_s: f64,
    /// Time it was generated at its GD, lambda_k (s).
    pub generated_s: f64,
    /// Upload order: a counter over the episode, unique per task.
    pub seq: u64,
    /// Index of the GD that generated it.
    pub gd: u32,
}

/// Orders the UAV's queue. Implementations are plain configuration (stateless between calls),
/// so one value serves every cell and thread. See the [module documentation](self) for when
/// it is called, what the queue holds and how the CPU runs the order.
///
/// ```ignore
/// #[derive(Debug, Default, Serialize, Deserialize)]
/// #[serde(deny_unknown_fields)]
/// struct Lifo {}
///
/// #[typetag::serde(name = "lifo")]
/// impl Scheduler for Lifo {
///     fn order(&self, queue: &[QueuedTask], _cpu_free_s: f64, _rng: &mut SimRng, order: &mut Vec<usize>) {
///         order.clear();
///         order.extend((0..queue.len()).rev());
///     }
/// }
/// ```
#[typetag::serde(tag = "kind")]
pub trait Scheduler: Send + Sync + Debug {
    /// Writes into `order` (cleared first) a permutation of `0..queue.len()`: the order in which
    /// the CPU, free from `cpu_free_s` (s), runs the queue. `rng` is the episode's scheduler
    /// stream, the only source of randomness allowed. Called at most once per slot.
    fn order(
        &self,
        queue: &[QueuedTask],
        cpu_free_s: f64,
        rng: &mut SimRng,
        order: &mut Vec<usize>,
    );
}

/// The cost of running `order` from `cpu_free_s`: the sum over tasks of completion minus arrival
/// at the UAV, sum_j (s_j + D^U_j - a_j) with s_j = max(s_{j-1} + D^U_{j-1}, a_j) (env-model.md).
pub fn schedule_cost(queue: &[QueuedTask], order: &[usize], cpu_free_s: f64) -> f64 {
    let mut t = cpu_free_s;
    let mut cost = 0.0;
    for &i in order {
        let task = &queue[i];
        let start = if task.arrival_s > t {
            task.arrival_s
        } else {
            t
        };
        t = start + task.work_s;
        cost += t - task.arrival_s;
    }
    cost
}

/// Writes into `order` (cleared first) the indices of `queue` sorted by `key` ascending, ties
/// broken by arrival time at the UAV, then by upload order `seq`, then by index (env-model.md,
/// "Small choices"): the order of the shipped `fcfs` (key `arrival_s`), `sjf` (`work_s`) and
/// `priority` (`generated_s`). The comparison is total (`f64::total_cmp`), so the result is
/// unique and the same on every run; it draws nothing at random.
///
/// ```
/// use mecbench_sdk::scheduler::sort_by_key_then_arrival;
/// use mecbench_sdk::QueuedTask;
///
/// let task = |arrival_s, work_s, seq| QueuedTask { arrival_s, work_s, generated_s: 0.0, seq, gd: 0 };
/// // Work 0.2, 0.1, 0.2: the short task first, then the tie by arrival (index 2 came first).
/// let queue = [task(0.5, 0.2, 0), task(0.9, 0.1, 1), task(0.3, 0.2, 2)];
/// let mut order = vec![7, 7];
/// sort_by_key_then_arrival(&queue, &mut order, |t| t.work_s);
/// assert_eq!(order, [1, 2, 0]);
/// ```
pub fn sort_by_key_then_arrival(
    queue: &[QueuedTask],
    order: &mut Vec<usize>,
    key: impl Fn(&QueuedTask) -> f64,
) {
    order.clear();
    order.extend(0..queue.len());
    order.sort_unstable_by(|&i, &j| {
        let (a, b) = (&queue[i], &queue[j]);
        key(a)
            .total_cmp(&key(b))
            .then_with(|| a.arrival_s.total_cmp(&b.arrival_s))
            .then_with(|| a.seq.cmp(&b.seq))
            .then_with(|| i.cmp(&j))
    });
}

/// True when `order` is a permutation of `0..n`: what the simulator checks of every order.
pub fn is_permutation(order: &[usize], n: usize) -> bool {
    if order.len() != n {
        return false;
    }
    let mut seen = vec![false; n];
    for &i in order {
        if i >= n || seen[i] {
            return false;
        }
        seen[i] = true;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn task(a: f64, w: f64) -> QueuedTask {
        QueuedTask {
            arrival_s: a,
            work_s: w,
            generated_s: 0.0,
            seq: 0,
            gd: 0,
        }
    }

    #[test]
    fn cost_by_hand() {
        // CPU free at 1.0. Order [0, 1]: task 0 arrives 0, runs 1..3 (cost 3); task 1 arrives
        // 5, waits for itself, runs 5..6 (cost 1). Total 4.
        let q = [task(0.0, 2.0), task(5.0, 1.0)];
        assert!((schedule_cost(&q, &[0, 1], 1.0) - 4.0).abs() < 1e-12);
        // Order [1, 0]: task 1 runs 5..6 (cost 1), task 0 runs 6..8 (cost 8). Total 9.
        assert!((schedule_cost(&q, &[1, 0], 1.0) - 9.0).abs() < 1e-12);
    }

    #[test]
    fn key_then_arrival_then_seq_then_index() {
        // Key 1, 0, 1, 1, 1: index 1 first; among the four with key 1, index 3 arrives first
        // (0.1); 0 and 2 arrive together (0.4) and go by seq, 2 (seq 1) before 0 (seq 6); 4
        // ties with 0 on arrival and seq, and goes last by index.
        let mut q = [
            task(0.4, 1.0),
            task(0.9, 0.0),
            task(0.4, 1.0),
            task(0.1, 1.0),
            task(0.4, 1.0),
        ];
        for (t, seq) in q.iter_mut().zip([6, 2, 1, 9, 6]) {
            t.seq = seq;
        }
        let mut order = vec![5, 5, 5];
        sort_by_key_then_arrival(&q, &mut order, |t| t.work_s);
        assert_eq!(order, [1, 3, 2, 0, 4]);
        sort_by_key_then_arrival(&[], &mut order, |t| t.work_s);
        assert!(order.is_empty());
    }

    #[test]
    fn permutation_check() {
        assert!(is_permutation(&[2, 0, 1], 3));
        assert!(!is_permutation(&[0, 0, 1], 3));
        assert!(!is_permutation(&[0, 1], 3));
        assert!(!is_permutation(&[0, 1, 3], 3));
    }
}
