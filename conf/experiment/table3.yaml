# @package _global_
# Paper Table 3: sspfq vs dyna_sspfq (switch D) on env1, 50 seeds.
# python -m pipelines.train -m experiment=table3
# Paper Table 3 and Figure 4 (docs/readings.md §6): env1, SSPFQ vs SSPFQ with the modified Dyna-2 (switch D),
# seeds 0..49 (100 runs).
# The sweep below is Hydra's: a command-line value replaces it, e.g. seed=0,1 or map=env1,env2.
defaults:
  - override /map: env1

experiment:
  name: table3

hydra:
  sweeper:
    params:
      algorithm: sspfq,dyna_sspfq
      map: env1
      seed: range(0,50)
