# @package _global_
# Paper Table 4: transfer from env1 to env2, q vs dyna_q, 50 seeds.
# python -m pipelines.train -m experiment=table4
# Paper Table 4 and Figure 5 (docs/readings.md §6), the transfer experiment: each run first trains on the source map
# (env1) until convergence, keeps the Q table, then trains on env2 with the episode counter, epsilon and
# learning-rate schedules restarted; episodes_to_convergence is the env2 phase. q vs dyna_q, seeds 0..49.
# Another source map: map@experiment.transfer.source=NAME (same size and moves as the target map).
defaults:
  - /map@experiment.transfer.source: env1
  - override /map: env2

experiment:
  name: table4

hydra:
  sweeper:
    params:
      algorithm: q,dyna_q
      map: env2
      seed: range(0,50)
