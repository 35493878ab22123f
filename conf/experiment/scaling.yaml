# @package _global_
# Scaling study: 5 presets on random maps of 16 to 128 cells a side, 3 seeds (log-log slopes).
# python -m pipelines.train -m experiment=scaling
# Scaling study (not in the paper): seeded random square maps of growing size (20 % obstacles, start and
# goal in opposite corners, always solvable) for q, sspfq, dyna_sspfq, dynaq_classic and prioritized
# sweeping; the report plots episodes, environment steps, Q updates and train seconds against free cells
# on log axes with fitted slopes. The paper warns that the chain sets may cost too much on complex maps:
# each run is capped at 20 M environment steps (train.max_total_steps), so that every preset stays within
# a few minutes per run at 128 x 128; a capped run is censored. 5 presets x 4 sizes x 3 seeds = 60 runs.
defaults:
  - override /map: random

experiment:
  name: scaling

train:
  max_total_steps: 20000000

hydra:
  sweeper:
    params:
      algorithm: q,sspfq,dyna_sspfq,dynaq_classic,prioritized_sweeping
      map.random.size: 16,32,64,128
      seed: range(0,3)
