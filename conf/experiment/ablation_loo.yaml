# @package _global_
# python -m pipelines.train -m experiment=ablation_loo
# Leave-one-out ablation (SPEC 5): the full algorithm dyna_sspfq, then dyna_sspfq with each switch
# removed in turn (conf/ablation/loo_*.yaml: C, D, E, L, P, PT, R, S, T), on env1: 10 variants.
# Seeds 0..9 by default, not 0..49: leave-one-out is a screen of 10 variants, and 10 x 10 = 100 runs take
# about 2 minutes here (~1 s a run) instead of 8; 10 against 10 runs already detect a loss of about
# 1.3 seed SDs (two-sided Mann-Whitney, 5 %, 80 % power). For the paper tables' precision add
# seed='range(0,50)' (Hydra replaces the default).
defaults:
  - override /algorithm: dyna_sspfq
  - override /map: env1

experiment:
  name: ablation_loo

hydra:
  sweep:
    dir: outputs/sweeps/${experiment.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      algorithm: dyna_sspfq
      ablation: loo_full,loo_no_C,loo_no_D,loo_no_E,loo_no_L,loo_no_P,loo_no_PT,loo_no_R,loo_no_S,loo_no_T
      map: env1
      seed: range(0,10)
