# @package algorithm
# E's count n: distinct goal-reaching episodes that contributed a start-goal chain (our reading: chains).
# An alternative reading of docs/readings.md §8.
epsilon:
  count: episodes
