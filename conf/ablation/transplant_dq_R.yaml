# @package algorithm
# Transplant: dynaq_classic + R, the distance reward and discount of Eq. 9-10 (docs/readings.md §4 R). Use with
# algorithm=q.
defaults:
  - /algorithm/dynaq_classic@_here_
  - _self_
name: dynaq_classic+R
distance_reward:
  enabled: true
