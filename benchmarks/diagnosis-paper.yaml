# The paper-environment cells of benchmarks/diagnosis.yaml: single-weight PPO at w = (1, 0),
# defaults, 489 iterations of 2,048 steps (about 1M env steps), FCFS, `preset: paper`, seeds 1
# and 2, against the greedy circle (r = 300 m) and the 10 m/s tour. The deterministic policy's
# f1, f2, tasks completed and penalised slots over 5 evaluation episodes. docs/studies/learners-stall.md, "Why
# the learners stall on UAV-MEC (measured)".
#
# Run: nice -n 19 ./target/release/bench run benchmarks/diagnosis-paper.yaml --jobs 2
# (2 PPO cells of 1M steps, about 2 minutes each on a free core; here, at nice 19 on 2 cores
# shared with four compiling engineers, 8.5 minutes.)
name: paper-base
seeds: [1, 2]
env: {preset: paper}
framework: {eval_episodes: 5}
methods:
  - {name: PPO-paper, learner: {kind: ppo}, scheduler: {kind: fcfs}, weight: [1.0, 0.0], iterations: 489}
  - {name: greedy-circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 300}}, scheduler: {kind: fcfs}}
  - {name: greedy-tour10, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: 10}}, scheduler: {kind: fcfs}}
