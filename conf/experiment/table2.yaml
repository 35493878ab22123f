# @package _global_
# Paper Table 2: q vs sspfq on env1, 50 seeds.
# python -m pipelines.train -m experiment=table2
# Paper Table 2 and Figure 3 (docs/readings.md §6): env1, baseline Q-learning vs SSPFQ, seeds 0..49 (100 runs).
# The sweep below is Hydra's: a command-line value replaces it, e.g. seed=0,1 or map=env1,env2.
defaults:
  - override /map: env1

experiment:
  name: table2

hydra:
  sweeper:
    params:
      algorithm: q,sspfq
      map: env1
      seed: range(0,50)
