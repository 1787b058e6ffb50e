# The smaller budgets of the study in docs/studies/fronts-fast-end.md, "Learned fronts that reach the fast
# end": EMO-PPO-SA (selection `emodrl` and `prediction`) and EMO-TDL-SA on
# `preset: learnable`, seeds 1 to 3, at 35, 50, 100 and 200 iterations (of 2,048 steps) per
# cell (N_p = 5 tasks; M_w = 1, 4, 8, 16 warm-up iterations and G = 6 generations of 1, 1, 2, 4
# iterations: benchmarks/fronts.yaml's 40 + 6 x 10 scaled down), plus two levers at 100:
# `extreme_iters: 6` (the corner tasks train 6 iterations per generation instead of 2, 148
# iterations per cell) and the reward's delay scale D_ref = 125 task-s instead of 500 (the
# objectives the fronts are measured in are unchanged). The evaluation (3 episodes, the
# feasible box) is fronts.yaml's, so the HV fractions compare with its 500-iteration cells and
# its tour front. Methods are ordered so that a run stopped early keeps the smaller budgets
# and the levers.
#
# Run: nice -n 10 ./target/release/bench run benchmarks/fronts-budgets.yaml
name: fronts-budgets
seeds: [1, 2, 3]
env: {preset: learnable}
framework:
  eval_episodes: 3
  tasks: 5
  warmup_iters: 4
  generations: 6
  iters_per_generation: 1
  buffer_bins: 10
  buffer_size: 2
  clusters: 3
methods:
  - {name: EMO-PPO-SA b35, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {warmup_iters: 1}}
  - {name: EMO-PPO-SA prediction b35, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {warmup_iters: 1, selection: prediction}}
  - {name: EMO-TDL-SA b35, learner: {kind: tdl}, scheduler: {kind: sa}, framework: {warmup_iters: 1}}
  - {name: EMO-PPO-SA b50, learner: {kind: ppo}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA prediction b50, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {selection: prediction}}
  - {name: EMO-TDL-SA b50, learner: {kind: tdl}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA b100, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {warmup_iters: 8, iters_per_generation: 2}}
  - {name: EMO-PPO-SA prediction b100, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {warmup_iters: 8, iters_per_generation: 2, selection: prediction}}
  - {name: EMO-TDL-SA b100, learner: {kind: tdl}, scheduler: {kind: sa}, framework: {warmup_iters: 8, iters_per_generation: 2}}
  - {name: EMO-PPO-SA extreme b100, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {warmup_iters: 8, iters_per_generation: 2, extreme_iters: 6}}
  - {name: EMO-PPO-SA delay x4 b100, learner: {kind: ppo}, scheduler: {kind: sa}, env: {preset: learnable, delay_scale: 125}, framework: {warmup_iters: 8, iters_per_generation: 2}}
  - {name: EMO-PPO-SA b200, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {warmup_iters: 16, iters_per_generation: 4}}
  - {name: EMO-PPO-SA prediction b200, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {warmup_iters: 16, iters_per_generation: 4, selection: prediction}}
  - {name: EMO-TDL-SA b200, learner: {kind: tdl}, scheduler: {kind: sa}, framework: {warmup_iters: 16, iters_per_generation: 4}}
