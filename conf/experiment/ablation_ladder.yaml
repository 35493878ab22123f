# @package _global_
# python -m pipelines.train -m experiment=ablation_ladder
# The ablation ladder (SPEC 5): Q-learning with the paper's switches added one at a time, in the order
# L, B (side branch), C, S, T, P, PT, E, R, D (conf/ablation/ladder_*.yaml), on env1: 11 rungs.
# Seeds 0..9 by default, not 0..49: the ladder is a screen of 11 variants, and 11 x 10 = 110 runs take
# about 2 minutes here (~1 s a run, mostly logging) instead of 9; 10 against 10 runs already detect a
# shift of about 1.3 seed SDs (two-sided Mann-Whitney, 5 %, 80 % power), and the steps worth reporting are
# larger. For the paper tables' precision add seed='range(0,50)' (Hydra replaces the default).
defaults:
  - override /algorithm: q
  - override /map: env1

experiment:
  name: ablation_ladder

hydra:
  sweep:
    dir: outputs/sweeps/${experiment.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweeper:
    params:
      algorithm: q
      ablation: ladder_00_q,ladder_01_L,ladder_02_LB,ladder_03_LC,ladder_04_LCS,ladder_05_T,ladder_06_P,ladder_07_PT,ladder_08_E,ladder_09_R,ladder_10_D
      map: env1
      seed: range(0,10)
