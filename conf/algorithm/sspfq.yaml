# ssq + T + P + PT + E + R: share-set potential-field Q-learning (paper sections 3-5). Tables 2 and 3.
defaults:
  - ssq_sub
  - _self_
name: sspfq
subtargets:
  potential: true
apf:
  enabled: true
epsilon:
  schedule: pathnum
distance_reward:
  enabled: true
