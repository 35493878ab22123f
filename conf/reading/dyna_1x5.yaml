# @package algorithm
# SPEC 8, D: 1 rollout of at most 5 steps before each real action (SPEC: 2 x 10; the paper gives neither).
dyna2:
  rollouts: 1
  depth: 5
