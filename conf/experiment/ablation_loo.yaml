# @package _global_
# Leave-one-out ablation: dyna_sspfq with each switch removed in turn (10 variants) on env1 and room-32-32-4, 50 seeds.
# python -m pipelines.train -m experiment=ablation_loo
# Leave-one-out ablation (docs/readings.md §5): the full algorithm dyna_sspfq, then dyna_sspfq with each switch
# removed in turn (conf/ablation/loo_*.yaml: C, D, E, L, P, PT, R, S, T): 10 variants.
# On env1 and on room-32-32-4 (its default scenario, line 3, 4 moves: one where q converges), seeds
# 0..49 on each (10 x 2 x 50 = 1000 runs): 10 seeds gave intervals of +-40 episodes, too wide for
# effects of the size measured. The report's effects table shows each switch's effect on both maps and
# under two criteria, and marks the effects whose sign flips. One map only: map=env1.
defaults:
  - override /algorithm: dyna_sspfq
  - override /map: env1

experiment:
  name: ablation_loo

hydra:
  sweeper:
    params:
      algorithm: dyna_sspfq
      ablation: loo_full,loo_no_C,loo_no_D,loo_no_E,loo_no_L,loo_no_P,loo_no_PT,loo_no_R,loo_no_S,loo_no_T
      map: env1,room-32-32-4
      seed: range(0,50)
