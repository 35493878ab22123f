# @package algorithm
# Transplant: prioritized_sweeping + R, the distance reward and discount of Eq. 9-10 (docs/readings.md §4 R). Use
# with algorithm=q.
defaults:
  - /algorithm/prioritized_sweeping@_here_
  - _self_
name: prioritized_sweeping+R
distance_reward:
  enabled: true
