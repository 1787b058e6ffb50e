# Why the learners stall on the paper's UAV-MEC environment (docs/studies/learners-stall.md, "Why the learners
# stall on UAV-MEC (measured)"): single-weight PPO at w = (1, 0) (delay only), defaults
# (2,048 steps per iteration, 489 iterations, 1,004,472 env steps with the evaluations), FCFS,
# on the paper's environment with each departure of env-model.md section 4 alone, and with
# `preset: learnable`, against the greedy circle (r = 300 m) and the 10 m/s tour on the same
# seeds. The paper's own cells are benchmarks/diagnosis-paper.yaml. The table's f1, f2, tasks
# completed and penalised slots are the deterministic policy's over 5 evaluation episodes (the
# same episodes for every method of a seed).
#
# Run: nice -n 19 ./target/release/bench run benchmarks/diagnosis.yaml --jobs 2
# (10 PPO cells of 1M steps, about 2 minutes each on a free core; here, at nice 19 on 2 cores
# shared with four compiling engineers, 63 minutes, 460 to 655 s a cell.)
name: diagnosis
seeds: [1, 2]
env: {preset: paper}
framework: {eval_episodes: 5}
methods:
  - {name: PPO-velocity, env: {action: velocity}, learner: {kind: ppo}, scheduler: {kind: fcfs}, weight: [1.0, 0.0], iterations: 489}
  - {name: PPO-obs, env: {observation: {gd_positions: true, nearest_gd: true, bits: log, bits_scale_bits: 5.0e6}}, learner: {kind: ppo}, scheduler: {kind: fcfs}, weight: [1.0, 0.0], iterations: 489}
  - {name: PPO-clip, env: {boundary: clip}, learner: {kind: ppo}, scheduler: {kind: fcfs}, weight: [1.0, 0.0], iterations: 489}
  - {name: PPO-learnable, env: {preset: learnable}, learner: {kind: ppo}, scheduler: {kind: fcfs}, weight: [1.0, 0.0], iterations: 489}
  - {name: PPO-single, env: {alpha: single-nearest}, learner: {kind: ppo}, scheduler: {kind: fcfs}, weight: [1.0, 0.0], iterations: 489}
  - {name: greedy-circle, learner: {kind: greedy, trajectory: {kind: circle, radius_m: 300}}, scheduler: {kind: fcfs}}
  - {name: greedy-tour10, learner: {kind: greedy, trajectory: {kind: tour, speed_mps: 10}}, scheduler: {kind: fcfs}}
