# Learning the route (project issue 36): does a policy over the set of GDs, with no heuristic
# order and no warm start, reach or beat the best heuristic front? Two scenarios, seeds 1 to 3,
# at benchmarks/fronts.yaml's budget (N_p = 5 tasks, M_w = 40, G = 6 generations of 10
# iterations: 500 iterations of 2,048 steps per cell) and evaluation (3 episodes; HV fractions
# of each cell's feasible box):
# - uniform: `preset: learnable`, the paper's load (every GD generates a task with p = 0.5);
# - uneven: `preset: uneven`, learnable with 3 hot GDs at p = 0.8 and the others at 0.2, the hot
#   ones redrawn at every episode from its seed (docs/env-model.md section 4, `load`).
# On each scenario, the heuristic fronts (the bar is the best of them):
# - tour: the greedy closed tour flown at 8 to 30 m/s (direct control);
# - fixed oldest / nearest / tour: `action: gd-speed` with a constant action a1 = -1 (the first
#   of the `gd_rank` order: the oldest head task, the nearest GD, the tour's next GD), a3 = -0.8
#   (one eligible GD uploads: the better alpha of docs/studies/fronts-fast-end.md), at six speeds
#   (a2 = -1, -0.8193, -0.5161, -0.0107, 0.4946, 1: v_e = 10.2, 12, 15, 20, 25, 30 m/s): learner
#   `constant`;
# and the learners:
# - EMO-PPO-SA velocity: the `learnable` action (a move (a1, a2) of up to d_max);
# - EMO-PPO-SA gd tour: `gd-speed` with `gd_rank: tour` (a1 = -1 is the tour's order; the
#   heuristic's structure handed to the policy, for reference);
# - EMO-PPO-SA set: `action: gd-score` (one score per GD, the highest-scored candidate is the
#   target) with `observation.gd_set` rows and PPO's `policy: set` (one network shared by the
#   GDs scores each from its own row; docs/design.md, "A policy over the set of GDs"). No
#   heuristic order, no warm start. Its settings, from the seed-1 ablation of
#   docs/studies/route.md: hidden [32, 32] (as good as [64, 64] at half the time), learning
#   rate 1e-3 (PPO's 3e-4 was 0.045 lower), `log_density: decided` (the surrogate's ratio
#   counts a GD's score only where it took part in picking a target, docs/env-model.md section
#   4, "Which scores decide") and `extreme_iters: 30` (the two corner tasks, w = (1, 0) and
#   (0, 1), train 30 iterations a generation instead of 10: 740 iterations a cell, not 500);
# - EMO-PPO-SA set all: the first setting, for the ablation: every component in every step's
#   log-density, 500 iterations.
# The heuristic methods come first (seconds each), so a stopped run keeps them.
# Study: docs/studies/route.md. Run: ./target/release/bench run benchmarks/route.yaml
name: route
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
  - {name: tour, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: [8, 10, 12, 15, 20, 25, 30]}}, scheduler: {kind: sa}}
  - {name: fixed oldest, env: {preset: learnable-gd, gd_rank: oldest}, learner: {kind: constant, action: [-1, [-1, -0.8193, -0.5161, -0.0107, 0.4946, 1], -0.8]}, scheduler: {kind: sa}}
  - {name: fixed nearest, env: {preset: learnable-gd, gd_rank: nearest}, learner: {kind: constant, action: [-1, [-1, -0.8193, -0.5161, -0.0107, 0.4946, 1], -0.8]}, scheduler: {kind: sa}}
  - {name: fixed tour, env: {preset: learnable-gd, gd_rank: tour}, learner: {kind: constant, action: [-1, [-1, -0.8193, -0.5161, -0.0107, 0.4946, 1], -0.8]}, scheduler: {kind: sa}}
  - {name: uneven tour, env: {preset: uneven}, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: [8, 10, 12, 15, 20, 25, 30]}}, scheduler: {kind: sa}}
  - {name: uneven fixed oldest, env: {preset: uneven, action: gd-speed, gd_rank: oldest}, learner: {kind: constant, action: [-1, [-1, -0.8193, -0.5161, -0.0107, 0.4946, 1], -0.8]}, scheduler: {kind: sa}}
  - {name: uneven fixed nearest, env: {preset: uneven, action: gd-speed, gd_rank: nearest}, learner: {kind: constant, action: [-1, [-1, -0.8193, -0.5161, -0.0107, 0.4946, 1], -0.8]}, scheduler: {kind: sa}}
  - {name: uneven fixed tour, env: {preset: uneven, action: gd-speed, gd_rank: tour}, learner: {kind: constant, action: [-1, [-1, -0.8193, -0.5161, -0.0107, 0.4946, 1], -0.8]}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA set, env: {preset: learnable, action: gd-score, observation: {gd_set: true}}, learner: {kind: ppo, policy: set, hidden: [32, 32], learning_rate: 1e-3, log_density: decided}, scheduler: {kind: sa}, framework: {extreme_iters: 30}}
  - {name: uneven EMO-PPO-SA set, env: {preset: uneven, action: gd-score, observation: {gd_set: true}}, learner: {kind: ppo, policy: set, hidden: [32, 32], learning_rate: 1e-3, log_density: decided}, scheduler: {kind: sa}, framework: {extreme_iters: 30}}
  - {name: EMO-PPO-SA set all, env: {preset: learnable, action: gd-score, observation: {gd_set: true}}, learner: {kind: ppo, policy: set, hidden: [32, 32], learning_rate: 1e-3}, scheduler: {kind: sa}}
  - {name: uneven EMO-PPO-SA set all, env: {preset: uneven, action: gd-score, observation: {gd_set: true}}, learner: {kind: ppo, policy: set, hidden: [32, 32], learning_rate: 1e-3}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA velocity, learner: {kind: ppo}, scheduler: {kind: sa}}
  - {name: uneven EMO-PPO-SA velocity, env: {preset: uneven}, learner: {kind: ppo}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA gd tour, env: {preset: learnable-gd, gd_rank: tour}, learner: {kind: ppo}, scheduler: {kind: sa}}
  - {name: uneven EMO-PPO-SA gd tour, env: {preset: uneven, action: gd-speed, gd_rank: tour}, learner: {kind: ppo}, scheduler: {kind: sa}}
