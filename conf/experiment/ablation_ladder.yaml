# @package _global_
# Ablation ladder: q with the paper's switches added one at a time (11 rungs) on env1 and room-32-32-4, 50 seeds.
# python -m pipelines.train -m experiment=ablation_ladder
# The ablation ladder (docs/readings.md §5): Q-learning with the paper's switches added one at a time, in the order
# L, B (side branch), C, S, T, P, PT, E, R, D (conf/ablation/ladder_*.yaml): 11 rungs.
# On env1 and on room-32-32-4 (its default scenario, line 3, 4 moves: one where q converges), seeds
# 0..49 on each (11 x 2 x 50 = 1100 runs): 10 seeds gave intervals of +-40 episodes, too wide for
# effects of the size measured. The report's effects table shows each switch's effect on both maps and
# under two criteria, and marks the effects whose sign flips. One map only: map=env1.
defaults:
  - override /algorithm: q
  - override /map: env1

experiment:
  name: ablation_ladder

hydra:
  sweeper:
    params:
      algorithm: q
      ablation: ladder_00_q,ladder_01_L,ladder_02_LB,ladder_03_LC,ladder_04_LCS,ladder_05_T,ladder_06_P,ladder_07_PT,ladder_08_E,ladder_09_R,ladder_10_D
      map: env1,room-32-32-4
      seed: range(0,50)
