//! Criterion micro-benchmarks of the simulator: one slot step for N = 10, 50, 200 GDs under
//! FCFS and SA (aim: FCFS with N = 10 under 1 microsecond per slot).
//!
//! `cargo bench --bench slot`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mecbench::sdk::{EnvConfig, Scheduler, SimRng, UavMecEnv};
use rand::{Rng, SeedableRng};
use std::hint::black_box;
use std::sync::Arc;

fn scheduler(kind: &str) -> Arc<dyn Scheduler> {
    mecbench::plugins::linked();
    let b: Box<dyn Scheduler> =
        serde_yaml::from_str(&format!("kind: {kind}")).expect("registered scheduler");
    Arc::from(b)
}

fn slot_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("slot_step");
    for kind in ["fcfs", "sa"] {
        for n in [10usize, 50, 200] {
            let cfg = EnvConfig {
                gds: n,
                ..EnvConfig::default()
            };
            let mut env = UavMecEnv::new(&cfg, 1, scheduler(kind));
            // A fixed cycle of random actions, so that the UAV roams, serves and queues.
            let mut rng = SimRng::seed_from_u64(7);
            let actions: Vec<[f64; 3]> = (0..256)
                .map(|_| {
                    [
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    ]
                })
                .collect();
            env.reset(1);
            let mut i = 0usize;
            let mut episode = 1u64;
            group.bench_function(BenchmarkId::new(kind, n), |b| {
                b.iter(|| {
                    if env.is_done() {
                        episode += 1;
                        env.reset(episode);
                    }
                    i = (i + 1) & 255;
                    black_box(env.step(actions[i]).expect("step"))
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, slot_step);
criterion_main!(benches);
