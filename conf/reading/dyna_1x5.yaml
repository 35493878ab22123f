# @package algorithm
# D: 1 rollout of at most 5 steps before each real action (our reading: 2 x 10; the paper gives neither).
# An alternative reading of docs/readings.md §8.
dyna2:
  rollouts: 1
  depth: 5
