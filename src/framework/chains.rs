//! Chains of work on the thread pool: each chain is a sequence of units that must run in order
//! (a task's training iterations), different chains are independent. The pool's threads take the
//! next unit of the chain with the most units left (ties: the lowest chain), so that no thread
//! waits while another has two units queued: five chains of two units on two threads take five
//! unit-times, where a barrier after every round of units would take six.
//!
//! What a unit computes depends only on its chain's state, never on the thread or the moment
//! that runs it, so the results do not depend on the schedule.

use std::sync::Mutex;

/// The board the threads pick units from.
struct Board {
    /// Units done of each chain.
    done: Vec<usize>,
    /// Whether a thread holds the chain now.
    busy: Vec<bool>,
    /// Whether the chain stopped at an error.
    failed: Vec<bool>,
}

impl Board {
    /// The free chain with the most units left, marked busy, and its next unit.
    fn pick(&mut self, len: usize) -> Option<(usize, usize)> {
        let c = (0..self.done.len())
            .filter(|&c| !self.busy[c] && !self.failed[c] && self.done[c] < len)
            .min_by_key(|&c| self.done[c])?;
        self.busy[c] = true;
        Some((c, self.done[c] + 1))
    }
}

/// Runs units `1..=len` of every chain in `states`, unit `u` of chain `c` as
/// `unit(&mut states[c], u)`, in order within a chain and on up to the pool's thread count of
/// threads at once. A chain stops at its first error; the others run to their end, and the
/// error of the lowest failed chain is returned (the same whatever the schedule).
pub(crate) fn run<S, E, F>(states: &mut [S], len: usize, unit: F) -> Result<(), E>
where
    S: Send,
    E: Send,
    F: Fn(&mut S, usize) -> Result<(), E> + Sync,
{
    let n = states.len();
    if n == 0 || len == 0 {
        return Ok(());
    }
    let board = Mutex::new(Board {
        done: vec![0; n],
        busy: vec![false; n],
        failed: vec![false; n],
    });
    let slots: Vec<Mutex<(&mut S, Option<E>)>> =
        states.iter_mut().map(|s| Mutex::new((s, None))).collect();
    let threads = rayon::current_num_threads().clamp(1, n);
    // A poisoned lock means a unit panicked; the panic reaches the caller through the scope.
    let board_lock = || board.lock().unwrap_or_else(|p| p.into_inner());
    rayon::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|_| loop {
                let Some((c, u)) = board_lock().pick(len) else {
                    // Every chain left is held by a thread, which goes on with it.
                    return;
                };
                let ok = {
                    let mut slot = slots[c].lock().unwrap_or_else(|p| p.into_inner());
                    match unit(&mut *slot.0, u) {
                        Ok(()) => true,
                        Err(e) => {
                            slot.1 = Some(e);
                            false
                        }
                    }
                };
                let mut b = board_lock();
                b.busy[c] = false;
                b.done[c] = u;
                b.failed[c] = !ok;
            });
        }
    });
    for slot in slots {
        let (_, err) = slot.into_inner().unwrap_or_else(|p| p.into_inner());
        if let Some(e) = err {
            return Err(e);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every unit runs once, in order within its chain; the lowest failed chain's error comes
    /// back and the other chains run to their end.
    #[test]
    fn units_run_in_order_and_errors_come_from_the_lowest_chain() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .expect("a pool");
        let mut logs: Vec<Vec<usize>> = vec![Vec::new(); 5];
        pool.install(|| {
            run(&mut logs, 4, |log, u| -> Result<(), String> {
                log.push(u);
                Ok(())
            })
        })
        .expect("no errors");
        assert!(logs.iter().all(|l| l == &[1, 2, 3, 4]), "{logs:?}");

        let mut states: Vec<(usize, Vec<usize>)> = (0..5).map(|c| (c, Vec::new())).collect();
        let r = pool.install(|| {
            run(&mut states, 3, |(c, log), u| {
                log.push(u);
                if (*c == 3 && u == 2) || (*c == 1 && u == 3) {
                    Err(format!("chain {c} unit {u}"))
                } else {
                    Ok(())
                }
            })
        });
        assert_eq!(r, Err("chain 1 unit 3".to_string()));
        let logs: Vec<&Vec<usize>> = states.iter().map(|s| &s.1).collect();
        assert_eq!(
            logs,
            [
                &vec![1, 2, 3],
                &vec![1, 2, 3],
                &vec![1, 2, 3],
                &vec![1, 2],
                &vec![1, 2, 3]
            ]
        );
    }

    /// The pick: free chains only, the one with the fewest units done (most left) first.
    #[test]
    fn the_chain_with_most_units_left_goes_first() {
        let mut b = Board {
            done: vec![0, 1, 0, 2],
            busy: vec![false, false, true, false],
            failed: vec![false; 4],
        };
        // Chain 2 is held, chain 3 is done: chain 0 (none done) before chain 1 (one done).
        assert_eq!(b.pick(2), Some((0, 1)));
        assert_eq!(b.pick(2), Some((1, 2)));
        assert_eq!(b.pick(2), None);
    }

    /// Five chains of two equal units on two threads, in unit-time steps (both threads finish
    /// a unit, then both pick): ten units in five steps, none idle. Lowest chain first
    /// regardless of units left would run a chain's second unit before the fifth chain's first
    /// and leave that chain's second unit alone in a sixth step.
    #[test]
    fn five_chains_of_two_units_take_five_steps_on_two_threads() {
        let mut b = Board {
            done: vec![0; 5],
            busy: vec![false; 5],
            failed: vec![false; 5],
        };
        let mut steps = 0;
        loop {
            let held: Vec<(usize, usize)> = (0..2).filter_map(|_| b.pick(2)).collect();
            if held.is_empty() {
                break;
            }
            steps += 1;
            for (c, u) in held {
                b.busy[c] = false;
                b.done[c] = u;
            }
        }
        assert_eq!(steps, 5);
        assert_eq!(b.done, vec![2; 5]);
    }
}
