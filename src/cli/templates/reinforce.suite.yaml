# The learner `__NAME__` on Pendulum-v1 (one objective) and on a small UAV-MEC instance, each
# trained as one policy under a weight (the table shows its return before and after training),
# then as a front in the evolutionary framework, against the greedy tour:
# `bench run plugins/__NAME__/suite.yaml`. A short budget: a first run, not a benchmark.
name: __NAME__
seeds: [1, 2]
env: {gds: 5, slots: 60}
framework: {eval_episodes: 2, iterations: 20, tasks: 3, warmup_iters: 4, generations: 2, iters_per_generation: 2}
methods:
  - {name: __NAME__-pendulum, learner: {kind: __NAME__}, env: {kind: pendulum}, weight: [1.0]}
  - {name: __NAME__-w55, learner: {kind: __NAME__}, scheduler: {kind: fcfs}, weight: [0.5, 0.5]}
  - {name: EMO-__NAME__, learner: {kind: __NAME__}, scheduler: {kind: fcfs}}
  - {name: greedy-tour, learner: {kind: greedy, trajectory: {kind: tour}}, scheduler: {kind: fcfs}}
