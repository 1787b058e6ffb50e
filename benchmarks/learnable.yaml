# The acceptance suite of project issue 12: EMO-PPO-SA and EMO-TDL-SA on `preset: learnable`
# (docs/env-model.md section 4: velocity action, clipping boundary, the endurance-speed floor,
# GD positions, nearest GD with work, log-scaled bits) against the greedy circle, the spiral
# and the tour flown at 8 to 30 m/s (a heuristic front), on the same seeds, GD maps and
# evaluation episodes. Hypervolumes are fractions of each seed's feasible box.
#
# Settings that differ from docs/algorithms.md (all of them, nothing else is tuned):
# - budget: N_p = 5 tasks, M_w = 40 warm-up iterations, G = 6 generations of 10 iterations:
#   100 iterations of 2,048 steps per task (204,800 steps), 500 per cell (1.02M steps), far
#   below the paper's G = 500, M_w = 60, N_p = 10; performance buffer of 10 bins x 2 (the
#   harness's default is 20 x 2); 3 evaluation episodes per policy;
# - `EMO-TDL-SA scaled` is TDL with `mean_target: scaled`, the one departure from the paper's
#   eq. 28 (docs/studies/tdl-on-uav-mec.md); `EMO-TDL-SA` is the paper's TDL.
# 10 min 22 s alone on this 2-core machine (32 minutes while two other suites ran).
#
# Run: ./target/release/bench run benchmarks/learnable.yaml
name: learnable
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
  - {name: EMO-PPO-SA, learner: {kind: ppo}, scheduler: {kind: sa}}
  - {name: EMO-TDL-SA, learner: {kind: tdl}, scheduler: {kind: sa}}
  - {name: EMO-TDL-SA scaled, learner: {kind: tdl, mean_target: scaled}, scheduler: {kind: sa}}
  - {name: greedy-circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 300}}, scheduler: {kind: sa}}
  - {name: greedy-spiral, learner: {kind: greedy, trajectory: {kind: spiral, pitch_m: 100, max_radius_m: 400}}, scheduler: {kind: sa}}
  - {name: greedy-tour, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: [8, 10, 12, 15, 20, 25, 30]}}, scheduler: {kind: sa}}
