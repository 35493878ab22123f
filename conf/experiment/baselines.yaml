# @package _global_
# Classical baselines (Dyna-Q, prioritized sweeping, Watkins's Q(lambda)) beside q and dyna_sspfq on env1, 50 seeds.
# python -m pipelines.train -m experiment=baselines
# Classical baselines beside the paper's variants (docs/readings.md §5): q and dyna_sspfq against Dyna-Q (Sutton &
# Barto 8.2), prioritized sweeping (8.4) and Watkins's Q(lambda) (12.10), in the same loop with the same
# convergence criterion, on env1, seeds 0..49 (250 runs).
# The sweep below is Hydra's: a command-line value replaces it, e.g. seed=0,1 or map=env1,env2.
defaults:
  - override /map: env1

experiment:
  name: baselines

hydra:
  sweeper:
    params:
      algorithm: q,dyna_sspfq,dynaq_classic,prioritized_sweeping,watkins_q_lambda
      map: env1
      seed: range(0,50)
