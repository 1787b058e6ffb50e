# A tiny suite for CI and for trying the harness: one greedy tour under SA and under FCFS,
# 2 seeds, a short episode (under a second on 2 cores). The map is small and loaded so that the
# scheduler matters: a 60 m x 60 m area under a 100 m coverage radius (every GD is always in
# range; the diagonal is 85 m) and a CPU of 1 GHz, a third of the paper's, so the 10 GDs' tasks
# (5 a slot, 0.45 s of work each on average) queue up at the UAV. There SA (about SJF) beats
# FCFS on f1 by about 15%, and SA cut to one swap at one temperature (a random order) is as
# slow as FCFS: the baseline gate (baselines/smoke.json, tests/gate.rs) catches it on f1.
name: smoke
seeds: [1, 2]
env: {gds: 10, slots: 60, area_m: [60, 60], cpu_hz: 1.0e9}
framework: {eval_episodes: 2}
methods:
  - {name: greedy-tour-sa, learner: {kind: greedy, trajectory: {kind: tour}}, scheduler: {kind: sa}}
  - {name: greedy-tour-fcfs, learner: {kind: greedy, trajectory: {kind: tour}}, scheduler: {kind: fcfs}}
