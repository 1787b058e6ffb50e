//! An example plugin crate: the `random` scheduler, which runs the UAV's queue in a uniformly
//! random order.
//!
//! This is the crate the README's "Adding a plugin crate" walks through; copy it to start your
//! own. A plugin crate needs four things:
//!
//! 1. a configuration struct that serde can read from a suite (its fields are the plugin's
//!    parameters; this one has none),
//! 2. an implementation of one plugin trait (here [`Scheduler`]) marked with
//!    `#[typetag::serde(name = "...")]`, so that `kind: <name>` in a suite finds it,
//! 3. a [`mecbench_sdk::register_plugin!`] line, so that `bench list` describes it,
//! 4. a `use <crate> as _;` line in the harness's `src/plugins.rs`, so that it is linked.
//!
//! A suite then names it like any built-in scheduler:
//!
//! ```yaml
//! scheduler: {kind: random}
//! ```

#![warn(missing_docs)]

use mecbench_sdk::rand::Rng;
use mecbench_sdk::{QueuedTask, Scheduler, SimRng};
use serde::{Deserialize, Serialize};

/// Runs the queue in a uniformly random order: a baseline that any sensible scheduler should
/// beat.
///
/// It has no parameters. A plugin with parameters adds fields here (with `pub`, a doc comment
/// giving the unit, and a `#[serde(deserialize_with = "mecbench_sdk::validate::...")]` check)
/// and sets their defaults in the `Default` impl.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
// `deny_unknown_fields` turns a misspelt parameter into an error instead of a silent default;
// `default` lets a suite leave out any parameter.
#[serde(deny_unknown_fields, default)]
pub struct RandomOrder {}

// The tag after `kind:` in a suite. It must be unique among the schedulers.
#[typetag::serde(name = "random")]
impl Scheduler for RandomOrder {
    /// A uniformly random permutation of the queue, by Fisher-Yates. All randomness comes from
    /// `rng` (the episode's scheduler stream), so a seed gives the same orders on every run.
    /// The contract (called at most once per slot, what the queue holds, how the CPU runs the
    /// order) is in the docs of [`mecbench_sdk::scheduler`].
    fn order(
        &self,
        queue: &[QueuedTask],
        _cpu_free_s: f64,
        rng: &mut SimRng,
        order: &mut Vec<usize>,
    ) {
        // `order` is reused between calls: clear it, then write the identity permutation.
        order.clear();
        order.extend(0..queue.len());
        // Fisher-Yates: walk from the back; swap each position with a uniformly chosen one at
        // or before it. Each of the n! orders comes out with probability 1 / n!.
        for i in (1..order.len()).rev() {
            let j = rng.random_range(0..=i);
            order.swap(i, j);
        }
    }
}

// The description `bench list` prints. `config` must be the type above: its `Default` gives
// the listed defaults. Each parameter is listed as `"field" => "meaning (unit)"`.
mecbench_sdk::register_plugin! {
    kind: Scheduler,
    name: "random",
    config: RandomOrder,
    summary: "a uniformly random order (Fisher-Yates): a baseline to beat",
    params: [],
}

#[cfg(test)]
mod tests {
    use super::*;
    use mecbench_sdk::rand::SeedableRng;

    /// A queue of `n` tasks; the scheduler ignores their contents.
    fn queue(n: usize) -> Vec<QueuedTask> {
        (0..n)
            .map(|k| QueuedTask {
                arrival_s: k as f64 * 0.1,
                work_s: 0.05,
                generated_s: 0.0,
                seq: k as u64,
                gd: 0,
            })
            .collect()
    }

    fn order_with_seed(n: usize, seed: u64) -> Vec<usize> {
        let mut rng = SimRng::seed_from_u64(seed);
        let mut order = vec![99; 3]; // stale content must be cleared
        RandomOrder {}.order(&queue(n), 0.0, &mut rng, &mut order);
        order
    }

    #[test]
    fn returns_a_permutation() {
        for n in [0, 1, 2, 5, 40] {
            let order = order_with_seed(n, 7);
            assert!(
                mecbench_sdk::scheduler::is_permutation(&order, n),
                "{order:?}"
            );
        }
    }

    #[test]
    fn differs_between_seeds_and_repeats_for_one_seed() {
        assert_ne!(order_with_seed(20, 1), order_with_seed(20, 2));
        assert_eq!(order_with_seed(20, 1), order_with_seed(20, 1));
    }

    #[test]
    fn every_order_is_about_equally_likely() {
        // 6000 shuffles of 3 tasks: each of the 3! = 6 orders about 1000 times.
        let mut rng = SimRng::seed_from_u64(11);
        let mut counts = std::collections::BTreeMap::new();
        let mut order = Vec::new();
        for _ in 0..6000 {
            RandomOrder {}.order(&queue(3), 0.0, &mut rng, &mut order);
            *counts.entry(order.clone()).or_insert(0) += 1;
        }
        assert_eq!(counts.len(), 6);
        assert!(
            counts.values().all(|&c| (850..=1150).contains(&c)),
            "{counts:?}"
        );
    }
}
