# @package algorithm
# Transplant: dynaq_classic + PT, the sub-target potential field with the sub-targets it is built on (T + PT:
# without T there is no sub-target; docs/readings.md §4 PT). Use with algorithm=q.
defaults:
  - /algorithm/dynaq_classic@_here_
  - _self_
name: dynaq_classic+PT
subtargets:
  enabled: true
  potential: true
