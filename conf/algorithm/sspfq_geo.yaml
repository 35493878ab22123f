# sspfq, map-aware and oracle-informed (beyond the paper): distances by the planner's shortest path, epsilon 1/episode.
# sspfq, map-aware and ORACLE-INFORMED (information class oracle, docs/fair-comparisons.md; beyond the paper,
# docs/readings.md §8): R (Eq. 9-10) and P/PT (Eq. 4, 6-7) measure d by the planner's shortest-path distance on the
# known map (a distance field computed before episode 1) instead of the straight line, so its reward is minus k_d
# times the exact cost-to-go: told the answer, it is compared with the controls (the planner, memoriser_geo), not
# ranked with methods told less. Epsilon follows the baseline's 1/episode schedule instead of E's path-number rule
# (which holds epsilon at 1 until 50 start-goal chains exist).
# Deltas on sspfq:
#   distance_reward.metric: geodesic   apf.metric: geodesic   epsilon.schedule: inverse
# Chosen by `python benchmarks/geo_presets.py` on env1 and the packaged Moving AI maps only (empty-8-8,
# maze-32-32-2, room-32-32-4; 4 and 8 moves; scenario samples 0-1 or 0-2), before any other map was run:
#   --seeds 1 --scenarios 3 --env1-seeds 5: geodesic R+P with E kept needed 92 episodes on env1 (5/5 converged)
#   and 70-183 on the Moving AI maps (one maze/8 run censored); with epsilon 1/episode 38 on env1 and 23-39 there,
#   every run converged. apf.per=successor and epsilon.initial=0.5 changed little (37-39 on env1): not taken.
defaults:
  - sspfq
  - _self_
name: sspfq_geo
distance_reward:
  metric: geodesic
apf:
  metric: geodesic
epsilon:
  schedule: inverse
