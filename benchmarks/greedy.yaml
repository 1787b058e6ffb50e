# The paper's greedy baselines: four trajectories with nearest-GD-first service, each under the
# four schedulers, on the paper's environment (N = 10 GDs, T = 300 one-second slots), 5 seeds.
# Every method of a seed sees the same GD map and the same task arrivals.
name: greedy
seeds: [1, 2, 3, 4, 5]
env: {preset: paper}
framework: {eval_episodes: 10}
grid:
  name: "{learner}-{scheduler}"
  learner:
    - {kind: greedy, trajectory: {kind: random-walk, speed_mps: 10}}
    - {kind: greedy, trajectory: {kind: circle, radius_m: 300, speed_mps: 10}}
    - {kind: greedy, trajectory: {kind: spiral, pitch_m: 100, max_radius_m: 400, speed_mps: 10}}
    - {kind: greedy, trajectory: {kind: tour, speed_mps: 10}}
  scheduler: [{kind: fcfs}, {kind: sjf}, {kind: priority}, {kind: sa}]
