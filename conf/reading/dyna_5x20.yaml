# @package algorithm
# SPEC 8, D: 5 rollouts of at most 20 steps before each real action (SPEC: 2 x 10; the paper gives neither).
dyna2:
  rollouts: 5
  depth: 20
