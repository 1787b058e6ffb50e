//! Criterion benchmark of the off-policy learners' training throughput: environment steps per
//! second of `sac` and `td3`, one gradient update (batch 256) per step, on the UAV-MEC env with
//! the default configuration (N = 10 GDs) and a first-come-first-served scheduler, on one core
//! (`tch::set_num_threads(1)`). 256-256 networks (the defaults), and 64-64 for comparison.
//!
//! Run: `cargo bench -p mecbench-learners --bench offpolicy`
//! (the reported throughput, in elements/s, is env steps per second).

use criterion::{criterion_group, criterion_main, Criterion, SamplingMode, Throughput};
use mecbench_learners::{Sac, Td3};
use mecbench_schedulers::Fcfs;
use mecbench_sdk::mo::{MoEnv, UavMecMoEnv};
use mecbench_sdk::{Agent, BuildContext, EnvConfig, EnvFactory, Learner, LearnerInstance, VecEnv};
use std::sync::Arc;
use std::time::Duration;

/// Env steps per measured iteration.
const STEPS: usize = 50;

fn agent(learner: &dyn Learner, obs_dim: usize) -> Box<dyn Agent> {
    let ctx = BuildContext {
        obs_dim,
        act_dim: 3,
        num_objectives: 2,
        weight: vec![0.5, 0.5],
        seed: 1,
        cuda: false,
    };
    match learner.build(&ctx).expect("build") {
        LearnerInstance::Agent(a) => a,
        LearnerInstance::Heuristic(_) => panic!("not an agent"),
    }
}

fn offpolicy(c: &mut Criterion) {
    tch::set_num_threads(1);
    let factory: EnvFactory = Arc::new(|| {
        Box::new(UavMecMoEnv::new(
            &EnvConfig::default(),
            1,
            Arc::new(Fcfs {}),
        )) as Box<dyn MoEnv>
    });
    let obs_dim = factory().obs_dim();
    let mut group = c.benchmark_group("offpolicy-uav-n10");
    group
        .sampling_mode(SamplingMode::Flat)
        .sample_size(10)
        .warm_up_time(Duration::from_secs(2))
        .measurement_time(Duration::from_secs(8))
        .throughput(Throughput::Elements(STEPS as u64));
    for hidden in [vec![256, 256], vec![64, 64]] {
        let h = format!("{}-{}", hidden[0], hidden[1]);
        // Warm-up fills the buffer past one batch (256 random steps); then every measured step
        // makes one update.
        let sac = Sac {
            hidden: hidden.clone(),
            learning_starts: 256,
            steps_per_iter: STEPS,
            ..Sac::default()
        };
        let td3 = Td3 {
            hidden: hidden.clone(),
            learning_starts: 256,
            steps_per_iter: STEPS,
            ..Td3::default()
        };
        let learners: [(&str, &dyn Learner); 2] = [("sac", &sac), ("td3", &td3)];
        for (name, learner) in learners {
            let mut a = agent(learner, obs_dim);
            let mut envs = VecEnv::new(&factory, 1, 7);
            a.train(&mut envs, 256 / STEPS + 1).expect("warm-up");
            group.bench_function(format!("{name}/{h}"), |b| {
                b.iter(|| a.train(&mut envs, 1).expect("train"))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, offpolicy);
criterion_main!(benches);
