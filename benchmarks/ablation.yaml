# The preset ablation of project issue 12: the four EMODRL methods on the paper's environment
# and on `preset: learnable`, side by side on the same seeds, GD maps and evaluation episodes,
# against the tour flown at 8 to 30 m/s (a heuristic front) and the greedy circle and spiral.
# The methods named `... learnable` carry their own environment (`env: {preset: learnable}`);
# the others run the suite's `preset: paper`. The greedy methods steer directly, so one copy of
# each serves both presets. Budget: quick.yaml's (N_p = 5 weights, 4 warm-up iterations, 6
# generations of 2 iterations: 80 iterations per cell; 64-64 networks for SAC and TD3), which
# keeps the whole suite under an hour on this 2-core machine (the off-policy cells cost about
# 100 to 250 s each). Every setting that differs from docs/algorithms.md is written here.
#
# Run: ./target/release/bench run benchmarks/ablation.yaml
name: ablation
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
methods:
  - {name: EMO-PPO-SA, learner: {kind: ppo}, scheduler: {kind: sa}}
  - {name: EMO-TDL-SA, learner: {kind: tdl}, scheduler: {kind: sa}}
  - {name: ESAC, learner: {kind: sac, hidden: [64, 64]}, scheduler: {kind: sa}}
  - {name: ETD3, learner: {kind: td3, hidden: [64, 64]}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA learnable, learner: {kind: ppo}, scheduler: {kind: sa}, env: {preset: learnable}}
  - {name: EMO-TDL-SA learnable, learner: {kind: tdl}, scheduler: {kind: sa}, env: {preset: learnable}}
  - {name: ESAC learnable, learner: {kind: sac, hidden: [64, 64]}, scheduler: {kind: sa}, env: {preset: learnable}}
  - {name: ETD3 learnable, learner: {kind: td3, hidden: [64, 64]}, scheduler: {kind: sa}, env: {preset: learnable}}
  - {name: greedy-circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 300}}, scheduler: {kind: sa}}
  - {name: greedy-spiral, learner: {kind: greedy, trajectory: {kind: spiral, pitch_m: 100, max_radius_m: 400}}, scheduler: {kind: sa}}
  - {name: greedy-tour, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: [8, 10, 12, 15, 20, 25, 30]}}, scheduler: {kind: sa}}
