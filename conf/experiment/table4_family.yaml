# @package _global_
# Table 4 over a family of env2: transfer from env1 to env1 perturbed in two cells (20 map seeds), q vs dyna_q.
# python -m pipelines.train -m experiment=table4_family
# Table 4 over a family of env2: the transfer of table4 (train on env1 until
# convergence, keep the Q table, train on the target map with the schedules restarted) with the target
# map env1 perturbed in two cells by seeds 0..19 (conf/map/env1_perturbed.yaml: each draw keeps the goal
# reachable and changes the optimal path). q vs dyna_q, seeds 0..19: 20 x 2 x 20 = 800 runs. The runs'
# tag qpp.map.perturb.blocks_route says whether the change blocks every optimal route of env1.
defaults:
  - /map@experiment.transfer.source: env1
  - override /map: env1_perturbed

experiment:
  name: table4_family

hydra:
  sweeper:
    params:
      algorithm: q,dyna_q
      map.perturb.seed: range(0,20)
      seed: range(0,20)
