# dyna_sspfq, map-aware and oracle-informed (beyond the paper): sspfq_geo + D.
# dyna_sspfq, map-aware and ORACLE-INFORMED (information class oracle, docs/fair-comparisons.md; beyond the paper,
# docs/readings.md §8): sspfq_geo + D (the paper's modified Dyna-2, 2 rollouts x depth 10). Its reward is minus k_d
# times the planner's exact cost-to-go: compared with the controls (the planner, memoriser_geo), not ranked with
# methods told less. Deltas on dyna_sspfq:
#   distance_reward.metric: geodesic   apf.metric: geodesic   epsilon.schedule: inverse
# Chosen by `python benchmarks/geo_presets.py --seeds 1 --scenarios 3 --env1-seeds 5` (env1 and the packaged Moving
# AI maps only): geodesic R+P with E kept: 78 episodes on env1, 18-120 on the Moving AI maps (one maze/8 run
# censored); with epsilon 1/episode: 32 on env1 and 13-27 there, every run converged. apf.per=successor and
# epsilon.initial=0.5 were no better (33-37 on env1, up to 121 on maze/4): not taken.
defaults:
  - sspfq_geo
  - _self_
name: dyna_sspfq_geo
dyna2:
  enabled: true
