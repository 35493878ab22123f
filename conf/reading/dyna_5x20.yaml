# @package algorithm
# D: 5 rollouts of at most 20 steps before each real action (our reading: 2 x 10; the paper gives neither).
# An alternative reading of docs/readings.md §8.
dyna2:
  rollouts: 5
  depth: 20
