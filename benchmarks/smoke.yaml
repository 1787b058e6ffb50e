# A tiny suite for CI and for trying the harness: two greedy methods, 2 seeds, a short episode.
name: smoke
seeds: [1, 2]
env: {gds: 5, slots: 60}
framework: {eval_episodes: 2}
methods:
  - {name: greedy-tour-sa, learner: {kind: greedy, trajectory: {kind: tour}}, scheduler: {kind: sa}}
  - {name: greedy-circle-fcfs, learner: {kind: greedy, trajectory: {kind: circle}}, scheduler: {kind: fcfs}}
