# Validation of the four deep-RL learners before they are trusted on UAV-MEC.
#
# 1. Pendulum-v1 (one objective, weight [1.0]), defaults of docs/algorithms.md, budgets of the
#    learners issue: SAC and TD3 20,000 environment steps (20 iterations of 1,000 steps), PPO and
#    TDL 299,008 steps (146 iterations of 2,048). The table's "weighted return" is the mean return
#    of the deterministic policy over 10 evaluation episodes (random policy: about -1,200).
# 2. A small UAV-MEC instance (5 GDs, 500 m x 500 m, 100 slots) under weights (1, 0),
#    (0.5, 0.5) and (0, 1): the weighted return after training against the same network before
#    (SAC and TD3 with 64-64 networks there, four times faster than their 256-256 default).
#
# Run: ./target/release/bench run benchmarks/learners.yaml   (about 25 minutes on 2 cores)
name: learners
seeds: [1, 2, 3]
env: {gds: 5, area_m: [500, 500], slots: 100}
framework: {eval_episodes: 10, iterations: 20}
methods:
  - {name: SAC-pendulum, learner: {kind: sac}, env: {kind: pendulum}, weight: [1.0], iterations: 20}
  - {name: TD3-pendulum, learner: {kind: td3}, env: {kind: pendulum}, weight: [1.0], iterations: 20}
  - {name: PPO-pendulum, learner: {kind: ppo}, env: {kind: pendulum}, weight: [1.0], iterations: 146}
  - {name: TDL-pendulum, learner: {kind: tdl}, env: {kind: pendulum}, weight: [1.0], iterations: 146}

  - {name: SAC-uav-w10, learner: {kind: sac, hidden: [64, 64]}, scheduler: {kind: sa}, weight: [1.0, 0.0], iterations: 10}
  - {name: SAC-uav-w55, learner: {kind: sac, hidden: [64, 64]}, scheduler: {kind: sa}, weight: [0.5, 0.5], iterations: 10}
  - {name: SAC-uav-w01, learner: {kind: sac, hidden: [64, 64]}, scheduler: {kind: sa}, weight: [0.0, 1.0], iterations: 10}
  - {name: TD3-uav-w10, learner: {kind: td3, hidden: [64, 64]}, scheduler: {kind: sa}, weight: [1.0, 0.0], iterations: 10}
  - {name: TD3-uav-w55, learner: {kind: td3, hidden: [64, 64]}, scheduler: {kind: sa}, weight: [0.5, 0.5], iterations: 10}
  - {name: TD3-uav-w01, learner: {kind: td3, hidden: [64, 64]}, scheduler: {kind: sa}, weight: [0.0, 1.0], iterations: 10}
  - {name: PPO-uav-w10, learner: {kind: ppo}, scheduler: {kind: sa}, weight: [1.0, 0.0], iterations: 25}
  - {name: PPO-uav-w55, learner: {kind: ppo}, scheduler: {kind: sa}, weight: [0.5, 0.5], iterations: 25}
  - {name: PPO-uav-w01, learner: {kind: ppo}, scheduler: {kind: sa}, weight: [0.0, 1.0], iterations: 25}
  - {name: TDL-uav-w10, learner: {kind: tdl}, scheduler: {kind: sa}, weight: [1.0, 0.0], iterations: 100}
  - {name: TDL-uav-w55, learner: {kind: tdl}, scheduler: {kind: sa}, weight: [0.5, 0.5], iterations: 100}
  - {name: TDL-uav-w01, learner: {kind: tdl}, scheduler: {kind: sa}, weight: [0.0, 1.0], iterations: 100}
