//! Setup shared by the learners' criterion benchmarks: the agent, the UAV-MEC env factory and
//! the measurement group.

use criterion::measurement::WallTime;
use criterion::{BenchmarkGroup, Criterion, SamplingMode, Throughput};
use mecbench_schedulers::Fcfs;
use mecbench_sdk::mo::{MoEnv, UavMecMoEnv};
use mecbench_sdk::{Agent, BuildContext, EnvConfig, EnvFactory, Learner, LearnerInstance};
use std::sync::Arc;
use std::time::Duration;

/// Builds `learner` as an agent on the UAV-MEC env (3 actions, 2 objectives, equal weights).
pub fn agent(learner: &dyn Learner, obs_dim: usize) -> Box<dyn Agent> {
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
        _ => panic!("not an agent"),
    }
}

/// One core, the factory of the default UAV-MEC env with a first-come-first-served scheduler,
/// its observation size, and the benchmark group `name` (flat sampling, 10 samples, 2 s
/// warm-up, `measure_secs` of measurement, `steps` env steps per iteration).
pub fn setup<'a>(
    c: &'a mut Criterion,
    name: &str,
    measure_secs: u64,
    steps: usize,
) -> (EnvFactory, usize, BenchmarkGroup<'a, WallTime>) {
    tch::set_num_threads(1);
    let factory: EnvFactory = Arc::new(|| {
        Box::new(UavMecMoEnv::new(
            &EnvConfig::default(),
            1,
            Arc::new(Fcfs {}),
        )) as Box<dyn MoEnv>
    });
    let obs_dim = factory().obs_dim();
    let mut group = c.benchmark_group(name);
    group
        .sampling_mode(SamplingMode::Flat)
        .sample_size(10)
        .warm_up_time(Duration::from_secs(2))
        .measurement_time(Duration::from_secs(measure_secs))
        .throughput(Throughput::Elements(steps as u64));
    (factory, obs_dim, group)
}
