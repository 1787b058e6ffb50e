# The levers of issue 17 measured at fronts.yaml's budget besides those fronts.yaml keeps (500
# iterations per cell on `preset: learnable`, seeds 1 to 3; the same cells, hashes and numbers as
# when they ran inside fronts.yaml): the greedy tour for reference, then
# - EMO-PPO-SA extreme: `extreme_iters: 30` on the velocity action (740 iterations per cell);
# - EMO-PPO-SA gd, EMO-TDL-SA gd, EMO-PPO-SA gd prediction: `preset: learnable-gd` with the
#   preset's `gd_rank: oldest` (a1 ranks the candidate GDs by their oldest head task);
# - EMO-PPO-SA gd tour warm: fronts.yaml's `gd tour` with a warm start from the heuristic: the
#   policy's initial mean action is the tour-order heuristic's constant action (a1 = -1, the
#   next GD of the tour; a2 = 0, 20.1 m/s; a3 = -0.8, one GD uploads), `init_action_mean`.
# docs/studies/fronts-fast-end.md, "Learned fronts that reach the fast end", has their numbers. About 29 minutes
# on 2 cores: the sum of its cells' wall times as measured (2 cells side by side), halved; it
# was not run as one suite.
#
# Run: ./target/release/bench run benchmarks/fronts-levers.yaml
name: fronts-levers
seeds: [1, 2, 3]
env: {preset: learnable}
framework:
  eval_episodes: 3
  tasks: 5
  warmup_iters: 40
  generations: 6
  iters_per_generation: 10
  buffer_bins: 10
  buffer_size: 2
  clusters: 3
methods:
  - {name: greedy-tour, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: [8, 10, 12, 15, 20, 25, 30]}}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA extreme, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {extreme_iters: 30}}
  - {name: EMO-PPO-SA gd, env: {preset: learnable-gd}, learner: {kind: ppo}, scheduler: {kind: sa}}
  - {name: EMO-TDL-SA gd, env: {preset: learnable-gd}, learner: {kind: tdl}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA gd prediction, env: {preset: learnable-gd}, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {selection: prediction}}
  - {name: EMO-PPO-SA gd tour warm, env: {preset: learnable-gd, gd_rank: tour}, learner: {kind: ppo, init_action_mean: [-1, 0, -0.8]}, scheduler: {kind: sa}}
