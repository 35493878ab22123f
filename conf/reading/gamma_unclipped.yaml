# @package algorithm
# R: gamma(s) = C_gamma - k_gamma d(s, goal) as printed, not clipped to [0, 1] (our reading: clipped).
# An alternative reading of docs/readings.md §8.
distance_reward:
  gamma_clip: false
