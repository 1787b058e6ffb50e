//! Criterion benchmarks of the `sa` scheduler (defaults: 20 swaps x 100 temperatures) on queues
//! of 10, 50 and 200 env-like tasks, with `fcfs` on the same queues for comparison.
//!
//! Run: `cargo bench -p mecbench-schedulers --bench sa -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mecbench_schedulers::{Fcfs, SimulatedAnnealing};
use mecbench_sdk::{QueuedTask, Scheduler, SimRng};
use rand::{Rng, SeedableRng};
use std::hint::black_box;

/// `n` tasks drawn like the env's: work = U[1e6, 5e6] bits x U[100, 200] cycles/bit / 3e9 Hz,
/// arrivals U[0, 1] s; the CPU is free at 0.
fn queue(n: usize, seed: u64) -> Vec<QueuedTask> {
    let mut rng = SimRng::seed_from_u64(seed);
    (0..n)
        .map(|k| {
            let arrival_s = rng.random_range(0.0..=1.0);
            let bits: f64 = rng.random_range(1e6..=5e6);
            let cycles: f64 = rng.random_range(100.0..=200.0);
            QueuedTask {
                arrival_s,
                work_s: bits * cycles / 3e9,
                generated_s: arrival_s - 0.5,
                seq: k as u64,
                gd: (k % 10) as u32,
            }
        })
        .collect()
}

fn schedulers(c: &mut Criterion) {
    let sa = SimulatedAnnealing::default();
    let fcfs = Fcfs {};
    let mut group = c.benchmark_group("scheduler");
    for n in [10usize, 50, 200] {
        let q = queue(n, n as u64);
        let mut order = Vec::with_capacity(n);
        let mut rng = SimRng::seed_from_u64(1);
        group.bench_with_input(BenchmarkId::new("sa", n), &q, |b, q| {
            b.iter(|| {
                sa.order(black_box(q), 0.0, &mut rng, &mut order);
                black_box(&order);
            })
        });
        group.bench_with_input(BenchmarkId::new("fcfs", n), &q, |b, q| {
            b.iter(|| {
                fcfs.order(black_box(q), 0.0, &mut rng, &mut order);
                black_box(&order);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, schedulers);
criterion_main!(benches);
