# @package _global_
# Paper Table 1: q vs q_pathnum (switch E) on env1, 50 seeds.
# python -m pipelines.train -m experiment=table1
# Paper Table 1 and Figure 2 (docs/readings.md §6): env1, baseline Q-learning vs Q-learning with the path-number
# exploration rate (switch E), seeds 0..49 (100 runs).
# The sweep below is Hydra's: a command-line value replaces it, e.g. seed=0,1 or map=env1,env2.
defaults:
  - override /map: env1

experiment:
  name: table1

hydra:
  sweeper:
    params:
      algorithm: q,q_pathnum
      map: env1
      seed: range(0,50)
