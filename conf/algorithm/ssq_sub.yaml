# ssq + T: sub-targets from the share-set (paper 3.4).
defaults:
  - ssq
  - _self_
name: ssq_sub
subtargets:
  enabled: true
