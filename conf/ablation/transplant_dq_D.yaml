# @package algorithm
# Transplant: dynaq_classic + D, the modified Dyna-2 with the known model (docs/readings.md §4 D). Use with
# algorithm=q.
defaults:
  - /algorithm/dynaq_classic@_here_
  - _self_
name: dynaq_classic+D
dyna2:
  enabled: true
