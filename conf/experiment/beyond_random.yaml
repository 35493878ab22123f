# @package _global_
# Beyond the paper, random maps: the 8 presets of experiment beyond on random maps 16, 32 and 64 cells a side.
# python -m pipelines.train -m experiment=beyond_random
# Beyond the paper, random maps: the eight presets of experiment beyond and its control memoriser_geo
# on seeded random maps (conf/map/random.yaml, 20 % obstacles) of 16 x 16, 32 x 32 and 64 x 64, map seeds 0..2,
# run seeds 0..1; the report's section "Beyond the paper" reads it with beyond and beyond_env1 (16 x 16 only anchors the log-log
# slopes). 9 x 3 x 3 x 2 = 162 runs, each capped at 5 M environment steps (a capped run is censored).
defaults:
  - override /map: random

experiment:
  name: beyond_random

train:
  max_total_steps: 5000000

hydra:
  sweeper:
    params:
      algorithm: q,sspfq,dyna_sspfq,sspfq_geo,dyna_sspfq_geo,dynaq_classic,prioritized_sweeping,watkins_q_lambda,memoriser_geo
      map.random.size: 16,32,64
      map.random.seed: range(0,3)
      seed: range(0,2)
