# @package _global_
# Scaling on generated mazes (corridors 2 wide) and rooms of 16 to 256 cells a side, 5 presets, one seed.
# python -m pipelines.train -m experiment=scaling_kinds
# The scaling study's presets, episode cap, step budget and theta (conf/experiment/scaling.yaml), with a smaller
# update budget (1e8 Q updates a run, a quarter of scaling's, so that the 50 runs take minutes), on the two
# structured Moving AI kinds, generated (conf/map/gen_maze2.yaml, gen_rooms.yaml): map seed 0, start-goal pair 2
# (a mid-length scenario bucket), one run seed. A maze's optimal path grows with its area (110, 324, 1,100 and 3,052 moves at
# 32, 64, 128 and 256), a rooms map's with its side (29 to 257). With Eq. 11's rewards and gamma 0.95, Q values
# of neighbouring states differ by about 1.5 x 0.95^d at d moves from the goal: under float64's resolution of
# values near -20 (3.6e-15) past d = 656 moves. On the mazes of side 128 and 256 no learner with that discount
# can tell its moves apart near the start: those runs end at a limit, and this is why.
# 5 presets x 2 kinds x 5 sizes = 50 runs (make study-full).
defaults:
  - override /map: gen_maze2

experiment:
  name: scaling_kinds

algorithm:
  model:
    theta: 1.0e-14

train:
  episodes_per_cell: 20
  steps_per_cell_length: 30
  max_total_updates: 100000000

hydra:
  sweeper:
    params:
      algorithm: q,sspfq,dyna_sspfq,dynaq_classic,prioritized_sweeping
      map: gen_maze2,gen_rooms
      map.size: 16,32,64,128,256
      map.pair: 2
      map.seed: 0
      seed: 0
