# The acceptance run of project issue 12: single-weight PPO at w = (1, 0) on `preset: learnable`
# (env-model.md section 4), defaults, 1,465 iterations of 2,048 steps (3,000,320 env steps),
# FCFS, seeds 1 to 5, against the greedy circle (r = 300 m) and the 10 m/s tour on the same
# seeds and evaluation episodes (the greedy methods steer directly, so the preset's departures
# do not change them: their numbers equal the paper environment's). Target: PPO's f1 below the
# circle's on every seed and below the tour's on at least 3. The training figure has the
# learning curves (weighted return of the training episodes per iteration).
#
# Run: nice -n 19 ./target/release/bench run benchmarks/ppo-learnable.yaml --jobs 2
# (5 PPO cells of 3M steps, about 6 minutes each on a free core; here, at nice 19 on 2 cores
# shared with four compiling engineers, 68 minutes, 470 to 2,040 s a cell.)
# Measured on `learnable` with the endurance floor (min_speed: endurance, now in the preset):
# PPO f1 123.7k / 131.0k / 99.1k / 74.3k / 138.6k (seeds 1-5), circle 193.1k / 213.8k / 178.3k /
# 201.9k / 169.2k, tour 152.6k / 140.6k / 134.7k / 142.1k / 151.6k: beats both on all 5 seeds
# (550 to 834 s a cell under load). Before the floor joined the preset: PPO 127.8k / 161.5k /
# 125.9k / 109.7k / 109.1k (beat the tour on 4 of 5).
name: ppo-learnable
seeds: [1, 2, 3, 4, 5]
env: {preset: learnable}
framework: {eval_episodes: 5}
methods:
  - {name: PPO-learnable, learner: {kind: ppo}, scheduler: {kind: fcfs}, weight: [1.0, 0.0], iterations: 1465}
  - {name: greedy-circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 300}}, scheduler: {kind: fcfs}}
  - {name: greedy-tour10, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: 10}}, scheduler: {kind: fcfs}}
