//! The UAV's queue schedulers of `docs/env-model.md` (section 2, step 5): each orders the tasks
//! waiting in the UAV's queue for its single non-preemptive CPU.
//!
//! | tag        | type                     | order                                              |
//! |------------|--------------------------|----------------------------------------------------|
//! | `fcfs`     | [`Fcfs`]                 | first come, first served: by arrival at the UAV     |
//! | `sjf`      | [`Sjf`]                  | shortest job first: by computing time `work_s`      |
//! | `priority` | [`Priority`]             | the paper's PS: oldest generation time first        |
//! | `sa`       | [`SimulatedAnnealing`]   | the paper's Algorithm 1, simulated annealing        |
//!
//! FCFS, SJF and PS break ties by arrival time at the UAV, then by upload order (`seq`), then by
//! queue index (the sdk's [`mecbench_sdk::scheduler::sort_by_key_then_arrival`], public for
//! any scheduler crate), so their orders are fully determined by the queue. SA draws all its randomness
//! from the `rng` argument, so a fixed seed gives a fixed order.
//!
//! The cost every scheduler is judged by is [`mecbench_sdk::schedule_cost`]: the sum over tasks of
//! completion minus arrival at the UAV, with release times (the problem 1|r_j|sum C_j, NP-hard).
//! SJF is optimal only when every task has already arrived; see the tests of [`sjf`].

#![warn(missing_docs)]

/// Defines the `Scheduler` impl (tag `$name`) and the registry entry of a scheduler that sorts
/// the queue by `$key` ascending with the ties of the sdk's
/// [`sort_by_key_then_arrival`](mecbench_sdk::scheduler::sort_by_key_then_arrival); it uses no
/// randomness and ignores `cpu_free_s`.
macro_rules! key_scheduler {
    ($ty:ident, $name:tt, $summary:tt, $key:expr) => {
        #[typetag::serde(name = $name)]
        impl mecbench_sdk::Scheduler for $ty {
            fn order(&self, q: &[QueuedTask], _: f64, _: &mut SimRng, out: &mut Vec<usize>) {
                mecbench_sdk::scheduler::sort_by_key_then_arrival(q, out, $key);
            }
        }

        mecbench_sdk::register_plugin! {
            kind: Scheduler, name: $name, config: $ty, summary: $summary, params: [],
        }
    };
}

pub mod fcfs;
pub mod priority;
pub mod sa;
pub mod sjf;

pub use fcfs::Fcfs;
pub use priority::Priority;
pub use sa::{SaInit, SimulatedAnnealing};
pub use sjf::Sjf;

use mecbench_sdk::scheduler::sort_by_key_then_arrival;
use mecbench_sdk::QueuedTask;

/// The order `fcfs` gives: by arrival time at the UAV, then `seq`, then index.
pub(crate) fn fcfs_order(queue: &[QueuedTask], order: &mut Vec<usize>) {
    sort_by_key_then_arrival(queue, order, |t| t.arrival_s);
}

/// Helpers shared by the tests of every scheduler.
#[cfg(test)]
pub(crate) mod testutil {
    use mecbench_sdk::scheduler::is_permutation;
    use mecbench_sdk::SimRng as ChaCha8Rng;
    use mecbench_sdk::{schedule_cost, QueuedTask, Scheduler};
    use rand::{Rng, SeedableRng};

    /// The order `scheduler` gives `queue` (from a buffer holding junk, rng seeded 0), checked
    /// to be a permutation.
    pub fn run(scheduler: &dyn Scheduler, queue: &[QueuedTask]) -> Vec<usize> {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut order = vec![99];
        scheduler.order(queue, 0.0, &mut rng, &mut order);
        assert!(is_permutation(&order, queue.len()));
        order
    }

    /// Checks that `scheduler` orders the empty queue and the queue of `one` alone.
    pub fn empty_and_single(scheduler: &dyn Scheduler, one: QueuedTask) {
        assert_eq!(run(scheduler, &[]), Vec::<usize>::new());
        assert_eq!(run(scheduler, &[one]), vec![0]);
    }

    /// A task with the given arrival and work; generated at 0, `seq` = `seq`.
    pub fn task(arrival_s: f64, work_s: f64, seq: u64) -> QueuedTask {
        QueuedTask {
            arrival_s,
            work_s,
            generated_s: 0.0,
            seq,
            gd: 0,
        }
    }

    /// A queue of `n` tasks drawn like the env's (preset `paper`): work = bits U[1e6, 5e6] x
    /// cycles/bit U[100, 200] / 3e9 Hz, so 0.033..0.333 s, mean 0.15 s; arrivals U[lo, hi] s.
    pub fn random_queue(rng: &mut ChaCha8Rng, n: usize, lo: f64, hi: f64) -> Vec<QueuedTask> {
        (0..n)
            .map(|k| {
                let arrival = rng.random_range(lo..=hi);
                let bits: f64 = rng.random_range(1e6..=5e6);
                let cycles: f64 = rng.random_range(100.0..=200.0);
                let mut t = task(arrival, bits * cycles / 3e9, k as u64);
                t.generated_s = arrival - rng.random_range(0.0..=2.0);
                t
            })
            .collect()
    }

    /// Calls `f` on every permutation of `0..n` once (Heap's algorithm, n! calls).
    pub fn for_each_permutation(n: usize, mut f: impl FnMut(&[usize])) {
        let mut perm: Vec<usize> = (0..n).collect();
        f(&perm);
        let mut c = vec![0usize; n];
        let mut i = 0;
        while i < n {
            if c[i] < i {
                if i % 2 == 0 {
                    perm.swap(0, i);
                } else {
                    perm.swap(c[i], i);
                }
                f(&perm);
                c[i] += 1;
                i = 0;
            } else {
                c[i] = 0;
                i += 1;
            }
        }
    }

    /// The least cost over all permutations, with the first optimal order found.
    pub fn brute_force(queue: &[QueuedTask], cpu_free_s: f64) -> (f64, Vec<usize>) {
        let mut best = f64::INFINITY;
        let mut best_perm = Vec::new();
        for_each_permutation(queue.len(), |perm| {
            let cost = schedule_cost(queue, perm, cpu_free_s);
            if cost < best {
                best = cost;
                best_perm = perm.to_vec();
            }
        });
        (best, best_perm)
    }

    #[test]
    fn heap_visits_every_permutation_once() {
        let mut seen = std::collections::HashSet::new();
        let mut calls = 0;
        for_each_permutation(5, |p| {
            assert!(mecbench_sdk::scheduler::is_permutation(p, 5));
            seen.insert(p.to_vec());
            calls += 1;
        });
        assert_eq!(calls, 120);
        assert_eq!(seen.len(), 120);
    }

    #[test]
    fn brute_force_on_zero_work() {
        // Zero work: an order costs sum_j (max of the arrivals so far - a_j), 0 only in arrival
        // order (arrivals 8, 1, 4, 2 at indices 0..4), so the optimum is [1, 3, 2, 0] at 0.
        let q: Vec<_> = [8.0, 1.0, 4.0, 2.0]
            .iter()
            .map(|&a| task(a, 0.0, 0))
            .collect();
        let (best, perm) = brute_force(&q, 0.0);
        assert_eq!(best, 0.0);
        assert_eq!(perm, vec![1, 3, 2, 0]);
    }
}
