# @package _global_
# python -m pipelines.train -m experiment=transplant
# Transplant (docs/fair-comparisons.md): each of the paper's improvements added alone to each of the two strongest
# classical methods that are told nothing (information class none), prioritized sweeping and Dyna-Q
# (conf/ablation/transplant_*.yaml: the base, then L, B, C+S, T, P, PT (with T), E, R, D). B does not compose with
# prioritized sweeping (its per-step sweep follows the one-step update that prioritized sweeping replaces by its
# queue: the config check refuses it), so that member is left out: 9 + 10 = 19 members.
# On env1, room-32-32-4 (line 3, as the ablations) and maze-32-32-2 line 36: scenarios on which the optimal policy
# of Eq. 9-10 reaches the goal (`python -m qpp.maps solve MAP --set algorithm.distance_reward.enabled=true`: 38 of
# 38 moves, 26 of 24, 19 of 19), so that R can help at all. Seeds 0..49 on each: 19 x 3 x 50 = 2850 runs, scored
# on episodes and on total updates (real, planning and chain).
defaults:
  - override /algorithm: q
  - override /map: env1

experiment:
  name: transplant

hydra:
  sweeper:
    params:
      algorithm: q
      ablation: transplant_ps,transplant_ps_L,transplant_ps_CS,transplant_ps_T,transplant_ps_P,transplant_ps_PT,transplant_ps_E,transplant_ps_R,transplant_ps_D,transplant_dq,transplant_dq_L,transplant_dq_B,transplant_dq_CS,transplant_dq_T,transplant_dq_P,transplant_dq_PT,transplant_dq_E,transplant_dq_R,transplant_dq_D
      map: env1,room-32-32-4,maze-32-32-2-scen36
      seed: range(0,50)
