# The acceptance suite of project issue 17 (learned fronts that reach the fast end): on
# `preset: learnable` (docs/env-model.md section 4), seeds 1 to 3, at benchmarks/learnable.yaml's
# budget (N_p = 5 tasks, M_w = 40, G = 6 generations of 10 iterations: 100 iterations of 2,048
# steps per task, 500 per cell), the learned fronts against the greedy circle, the spiral and
# the tour flown at 8 to 30 m/s. Hypervolumes are fractions of each seed's feasible box.
#
# The greedy methods come first (they take seconds, so a stopped run keeps them). Methods
# (every one's settings that differ from the suite's are on its line):
# - EMO-PPO-SA, EMO-TDL-SA: the paper's framework (selection `emodrl`);
# - EMO-PPO-SA prediction: PGMORL's prediction-guided task selection (docs/algorithms.md);
# - EMO-PPO-SA gd tour: the action lever, on `preset: learnable-gd` (learnable with `action:
#   gd-speed`: a1 picks the next GD when the last one is reached, a2 the speed) with `gd_rank:
#   tour` (a1 ranks the candidate GDs in the closed tour's order after the last target, so
#   a1 = -1 flies the tour's visiting order; docs/env-model.md section 4). A method's own `env:`
#   replaces the suite's; the map, the evaluation episodes and the feasible box of a seed are
#   the same under both presets;
# - EMO-PPO-SA gd tour extreme: the same with `extreme_iters: 30` (the two corner tasks w = (1, 0)
#   and (0, 1) train 30 iterations per generation instead of 10: 740 iterations per cell).
# The other levers measured at this budget (`extreme_iters` on the velocity action, the `oldest`
# rank, TDL and the prediction selection under gd-speed) are benchmarks/fronts-levers.yaml.
# The study these come from, with its numbers, is docs/studies/fronts-fast-end.md, "Learned fronts that reach
# the fast end"; benchmarks/fronts-budgets.yaml holds its smaller budgets.
# Time: measured alone on 2 cores in docs/studies/fronts-fast-end.md (the suite with every lever took 37.5 min,
# which is why the levers moved to fronts-levers.yaml).
#
# Run: ./target/release/bench run benchmarks/fronts.yaml
name: fronts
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
  - {name: greedy-circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 300}}, scheduler: {kind: sa}}
  - {name: greedy-spiral, learner: {kind: greedy, trajectory: {kind: spiral, pitch_m: 100, max_radius_m: 400}}, scheduler: {kind: sa}}
  - {name: greedy-tour, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: [8, 10, 12, 15, 20, 25, 30]}}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA, learner: {kind: ppo}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA prediction, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {selection: prediction}}
  - {name: EMO-TDL-SA, learner: {kind: tdl}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA gd tour, env: {preset: learnable-gd, gd_rank: tour}, learner: {kind: ppo}, scheduler: {kind: sa}}
  - {name: EMO-PPO-SA gd tour extreme, env: {preset: learnable-gd, gd_rank: tour}, learner: {kind: ppo}, scheduler: {kind: sa}, framework: {extreme_iters: 30}}
