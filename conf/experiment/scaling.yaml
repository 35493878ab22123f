# @package _global_
# Scaling study: 5 presets on random maps of 16 to 256 cells a side, 3 seeds, budgets that grow with the map.
# python -m pipelines.train -m experiment=scaling
# Scaling study (not in the paper): seeded random square maps of growing size (20 % obstacles, start and goal
# in opposite corners, always solvable) for q, sspfq, dyna_sspfq, dynaq_classic and prioritized sweeping; the
# report plots episodes, environment steps, all Q updates and train seconds against free cells on log axes
# with slopes fitted on the converged runs, and says what stopped every other run.
# Budgets grow with the map (docs/benchmarks.md, "Maps at benchmark size"): an episode cap of 20 x free cells
# (train.episodes_per_cell, at most 1,000,000) and a step budget of 30 x free cells x the optimal path's moves
# (train.steps_per_cell_length; q spends 8-11 of it at every size measured); and a fixed bound on what a run
# spends, 4e8 Q updates (real, planning and chain together: train.max_total_updates), which is what stops the
# chain presets, whose SQ sweeps over the share-set cost far more than their steps.
# Prioritized sweeping runs here with theta = 1e-14 (its default 1e-4 everywhere else): with Eq. 11's rewards and
# gamma 0.95 the values of neighbouring states differ by about 1.5 x 0.95^d at d moves from the goal, under 1e-4
# past d = 187, so the default threshold drops every update that would carry the goal's value to the start of a
# 128 x 128 map (measured: 3 of 3 runs censored there). The other presets do not read theta.
# 5 presets x 5 sizes x 3 seeds = 75 runs (make study-full).
defaults:
  - override /map: random

experiment:
  name: scaling

algorithm:
  model:
    theta: 1.0e-14

train:
  episodes_per_cell: 20
  steps_per_cell_length: 30
  max_total_updates: 400000000

hydra:
  sweeper:
    params:
      algorithm: q,sspfq,dyna_sspfq,dynaq_classic,prioritized_sweeping
      map.random.size: 16,32,64,128,256
      seed: range(0,3)
