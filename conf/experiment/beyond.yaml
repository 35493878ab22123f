# @package _global_
# Beyond the paper, Moving AI part: 8 presets on the 3 packaged Moving AI maps, 4 and 8 moves, 5 scenarios, 3 seeds.
# python -m pipelines.train -m experiment=beyond
# (then experiment=beyond_env1 and experiment=beyond_random)
# Beyond the paper, Moving AI part: the map-aware, oracle-informed presets sspfq_geo and dyna_sspfq_geo
# beside the paper's presets and the classical baselines on the three packaged Moving AI maps, 4 and 8 moves, over
# the first 5 lines of the fixed scenario sample (map.scen_sample, as experiment movingai), 3 seeds each; with them
# the control memoriser_geo (the oracle's reward, gamma 0, alpha 1: docs/fair-comparisons.md), never ranked.
# 9 presets x 3 maps x 2 move sets x 5 scenarios x 3 seeds = 810 runs, each capped at 2 M environment steps
# (train.max_total_steps; a capped run is censored). Experiments beyond_env1 and beyond_random add env1 and the
# random maps; the report's section "Beyond the paper" reads all three.
defaults:
  - override /map: maze-32-32-2

experiment:
  name: beyond

map:
  scen_index: null

train:
  max_total_steps: 2000000

hydra:
  sweeper:
    params:
      algorithm: q,sspfq,dyna_sspfq,sspfq_geo,dyna_sspfq_geo,dynaq_classic,prioritized_sweeping,watkins_q_lambda,memoriser_geo
      map: empty-8-8,maze-32-32-2,room-32-32-4
      map.moves: 4,8
      map.scen_sample: range(0,5)
      seed: range(0,3)
