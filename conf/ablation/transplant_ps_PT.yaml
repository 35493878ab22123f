# @package algorithm
# Transplant: prioritized_sweeping + PT, the sub-target potential field with the sub-targets it is built on (T +
# PT: without T there is no sub-target; docs/readings.md §4 PT). Use with algorithm=q.
defaults:
  - /algorithm/prioritized_sweeping@_here_
  - _self_
name: prioritized_sweeping+PT
subtargets:
  enabled: true
  potential: true
