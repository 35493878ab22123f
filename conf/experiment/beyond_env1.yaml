# @package _global_
# Beyond the paper, env1 part: the 8 presets of experiment beyond on env1, 50 seeds.
# python -m pipelines.train -m experiment=beyond_env1
# Beyond the paper, env1 part: the eight presets of experiment beyond and its control memoriser_geo
# on env1, seeds 0..49 (450 runs);
# the report's section "Beyond the paper" reads it with beyond and beyond_random. Target: dyna_sspfq_geo needs
# >= 10x fewer episodes than q, with >= 95% of its runs on an optimal path.
defaults:
  - override /map: env1

experiment:
  name: beyond_env1

hydra:
  sweeper:
    params:
      algorithm: q,sspfq,dyna_sspfq,sspfq_geo,dyna_sspfq_geo,dynaq_classic,prioritized_sweeping,watkins_q_lambda,memoriser_geo
      seed: range(0,50)
