# quick.yaml at four times the evolution budget: the same eight methods (the greedy tour's
# front of speeds 8 to 30 m/s among them; hypervolumes against each cell's feasible box, as
# there), environment, seeds and
# learner settings, with G = 24 generations instead of 6 (52 iterations per task instead of 16,
# 260 per cell). It asks how the comparison and the fronts change with budget; it is not tuned
# for any method. About 30 minutes on this 2-core machine.
#
# Run: ./target/release/bench run benchmarks/medium.yaml
name: medium
seeds: [1, 2, 3]
env: {preset: paper}
framework:
  eval_episodes: 3
  tasks: 5
  warmup_iters: 4
  generations: 24
  iters_per_generation: 2
  buffer_bins: 10
  buffer_size: 2
  clusters: 3
methods:
  - {name: EMO-TDL-SA, learner: {kind: tdl}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA, learner: {kind: ppo}, scheduler: {kind: sa}}
  - {name: ESAC, learner: {kind: sac, hidden: [64, 64]}, scheduler: {kind: sa}}
  - {name: ETD3, learner: {kind: td3, hidden: [64, 64]}, scheduler: {kind: sa}}
  - {name: greedy-random-walk, learner: {kind: greedy, trajectory: {kind: random-walk}}, scheduler: {kind: sa}}
  - {name: greedy-circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 300}}, scheduler: {kind: sa}}
  - {name: greedy-spiral, learner: {kind: greedy, trajectory: {kind: spiral, pitch_m: 100, max_radius_m: 400}}, scheduler: {kind: sa}}
  - {name: greedy-tour, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: [8, 10, 12, 15, 20, 25, 30]}}, scheduler: {kind: sa}}
