# The two levers of route.yaml's set policy, one at a time (docs/studies/route.md, "What moved
# it"): route.yaml's EMO-PPO-SA set is `log_density: decided` with `extreme_iters: 30`, its
# "set all" neither; here each lever alone, on both scenarios, seeds 1 to 3, at route.yaml's
# budget and evaluation.
# - set decided: `log_density: decided` (the surrogate's ratio counts a GD's score only where
#   it took part in a pick), 500 iterations a cell;
# - set all x30: every component in every step's log-density, `extreme_iters: 30` (the corner
#   tasks 30 iterations a generation: 740 a cell).
# Run: ./target/release/bench run benchmarks/route-levers.yaml
name: route-levers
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
  - {name: set decided, env: {preset: learnable, action: gd-score, observation: {gd_set: true}}, learner: {kind: ppo, policy: set, hidden: [32, 32], learning_rate: 1e-3, log_density: decided}, scheduler: {kind: sa}}
  - {name: uneven set decided, env: {preset: uneven, action: gd-score, observation: {gd_set: true}}, learner: {kind: ppo, policy: set, hidden: [32, 32], learning_rate: 1e-3, log_density: decided}, scheduler: {kind: sa}}
  - {name: set all x30, env: {preset: learnable, action: gd-score, observation: {gd_set: true}}, learner: {kind: ppo, policy: set, hidden: [32, 32], learning_rate: 1e-3}, scheduler: {kind: sa}, framework: {extreme_iters: 30}}
  - {name: uneven set all x30, env: {preset: uneven, action: gd-score, observation: {gd_set: true}}, learner: {kind: ppo, policy: set, hidden: [32, 32], learning_rate: 1e-3}, scheduler: {kind: sa}, framework: {extreme_iters: 30}}
