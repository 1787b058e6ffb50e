//! The scheduler plugin kind: orders the tasks waiting in the UAV's queue (env-model.md, step 5).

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
/// so one value serves every cell and thread.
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
    /// the CPU, free from `cpu_free_s`, runs the queue. `rng` is the cell's scheduler stream.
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

/// True when `order` is a permutation of `0..n`.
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
    fn permutation_check() {
        assert!(is_permutation(&[2, 0, 1], 3));
        assert!(!is_permutation(&[0, 0, 1], 3));
        assert!(!is_permutation(&[0, 1], 3));
        assert!(!is_permutation(&[0, 1, 3], 3));
    }
}
