# @package algorithm
# Transplant: dynaq_classic + T, sub-targets from the share-set (docs/readings.md §4 T). Use with algorithm=q.
defaults:
  - /algorithm/dynaq_classic@_here_
  - _self_
name: dynaq_classic+T
subtargets:
  enabled: true
