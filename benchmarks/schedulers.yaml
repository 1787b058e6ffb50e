# EMO-TDL under each of the four schedulers (the paper's EMO-TDL-SA against EMO-TDL with FCFS,
# SJF and PS, the priority scheduler), on the paper's environment, with the framework budget of
# quick.yaml, 3 seeds.
#
# Run: ./target/release/bench run benchmarks/schedulers.yaml
name: schedulers
seeds: [1, 2, 3]
env: {preset: paper}
framework:
  eval_episodes: 3
  tasks: 5
  warmup_iters: 4
  generations: 6
  iters_per_generation: 2
  buffer_bins: 10
  buffer_size: 2
  clusters: 3
grid:
  name: "EMO-TDL-{scheduler}"
  learner: [{kind: tdl}]
  scheduler: [{kind: sa}, {kind: fcfs}, {kind: sjf}, {kind: priority}]
