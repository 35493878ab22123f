# @package algorithm
# SPEC 8, E's count n: distinct goal-reaching episodes that contributed a start-goal chain (SPEC: chains).
epsilon:
  count: episodes
