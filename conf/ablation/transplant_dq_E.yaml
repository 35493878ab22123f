# @package algorithm
# Transplant: dynaq_classic + E, the path-number exploration rate (docs/readings.md §4 E). Use with algorithm=q.
defaults:
  - /algorithm/dynaq_classic@_here_
  - _self_
name: dynaq_classic+E
epsilon:
  schedule: pathnum
