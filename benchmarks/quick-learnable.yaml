# quick.yaml on `preset: learnable` (docs/env-model.md section 4: the velocity action, the
# clipping boundary, the GD positions, the nearest GD with work and log-scaled bits): the same
# seven methods, seeds, evaluation episodes and budget (16 iterations per task, 80 per cell),
# plus the 10 m/s-to-30 m/s tour front. The greedy methods steer directly, so the preset does
# not change them: their points equal quick.yaml's. About nine minutes on this 2-core machine.
# Every setting that differs from docs/algorithms.md is written here (none beyond quick.yaml's).
#
# Run: ./target/release/bench run benchmarks/quick-learnable.yaml
name: quick-learnable
seeds: [1, 2, 3]
env: {preset: learnable}
framework:
  eval_episodes: 3
  tasks: 5
  warmup_iters: 4
  generations: 6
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
