# @package _global_
# Tuned baselines: each preset of Tables 1-3 and the two classical planners beside its tuned twin, 50 seeds.
# python -m pipelines.train -m experiment=tuned
# Tuned baselines (docs/fair-comparisons.md): each preset of Tables 1-3 and the two classical planners beside its
# tuned twin tuned_<preset> (conf/algorithm/tuned_*.yaml, written by `python -m pipelines.tune`: Optuna, 60 trials
# x 5 runs on env1 with seeds 1000..1004; make study-full runs it first). 50 fresh seeds (0..49, never tuned on)
# on env1 and on room-32-32-4 (line 3, as the ablations: a map no preset was tuned on). 12 presets x 2 maps x 50
# seeds = 1200 runs. Before the tuning has written its presets this sweep stops before any job, naming them.
defaults:
  - override /map: env1

experiment:
  name: tuned

hydra:
  sweeper:
    params:
      algorithm: q,tuned_q,q_pathnum,tuned_q_pathnum,sspfq,tuned_sspfq,dyna_sspfq,tuned_dyna_sspfq,dynaq_classic,tuned_dynaq_classic,prioritized_sweeping,tuned_prioritized_sweeping
      map: env1,room-32-32-4
      seed: range(0,50)
