# @package algorithm
# SPEC 8, R: gamma(s) = C_gamma - k_gamma d(s, goal) as printed, not clipped to [0, 1] (SPEC: clipped).
distance_reward:
  gamma_clip: false
