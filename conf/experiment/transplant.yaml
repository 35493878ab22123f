# @package _global_
# Transplant: each of the paper's improvements added alone to prioritized_sweeping and to dynaq_classic, 50 seeds.
# python -m pipelines.train -m experiment=transplant
# Transplant (docs/fair-comparisons.md): each of the paper's improvements added alone to each of the two strongest
# classical methods that are told nothing (information class none), prioritized sweeping and Dyna-Q
# (conf/ablation/transplant_*.yaml: the base, then L, B, C+S, T, P, PT (with T), E, R, D): 2 x 10 = 20 members. With
# prioritized sweeping B's sweep follows the queue's updates, which stand for the one-step update it replaces.
# On env1, room-32-32-4 (line 3, as the ablations) and maze-32-32-2 line 36: scenarios on which the optimal policy
# of Eq. 9-10 reaches the goal (`python -m pipelines.maps solve MAP --set algorithm.distance_reward.enabled=true`: in 38,
# 26 and 19 moves; the planner's optima 38, 24 and 19), so that R can help at all. Seeds 0..49 on each: 20 x 3 x 50
# = 3000 runs, scored on episodes and on total updates (real, planning and chain).
defaults:
  - override /algorithm: q
  - override /map: env1

experiment:
  name: transplant

hydra:
  sweeper:
    params:
      algorithm: q
      ablation: transplant_ps,transplant_ps_L,transplant_ps_B,transplant_ps_CS,transplant_ps_T,transplant_ps_P,transplant_ps_PT,transplant_ps_E,transplant_ps_R,transplant_ps_D,transplant_dq,transplant_dq_L,transplant_dq_B,transplant_dq_CS,transplant_dq_T,transplant_dq_P,transplant_dq_PT,transplant_dq_E,transplant_dq_R,transplant_dq_D
      map: env1,room-32-32-4,maze-32-32-2-scen36
      seed: range(0,50)
