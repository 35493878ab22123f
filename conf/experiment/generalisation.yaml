# @package _global_
# Held-out test: the 8 presets of experiment beyond on generated maze, rooms and random maps none was tuned on.
# python -m pipelines.train -m experiment=generalisation
# python -m pipelines.train -m experiment=generalisation maps.dir=/data/my-maps    # your own Moving AI files
# The held-out test of the presets: every preset of experiment beyond (and its control memoriser_geo,
# never ranked), its settings fixed before
# this experiment ran, on generated maps of the Moving AI kinds that no preset was tuned on: mazes of corridor
# width 1 and 2, rooms with one-cell doors, random obstacles at 10 % and 30 % (conf/map/gen_*.yaml), 32 x 32,
# map seeds 100 and 101 (held out: the map tests and every other experiment use seeds below 100), 5 start-goal
# pairs each drawn like a Moving AI scenario bucket (map.pair), 4 and 8 moves, one run seed.
# 9 presets x 5 kinds x 2 map seeds x 5 pairs x 2 move sets = 900 runs, each capped at 2 M environment steps
# (a capped run is censored). With maps.dir=DIR the maps are instead every DIR/*.map with its .scen (the sweep's
# map overrides but map.moves and map.scen_sample are replaced; add map.scen_sample=range(0,5) for five scenario
# lines a map; see conf/map/movingai_dir.yaml).
defaults:
  - override /map: gen_maze1

experiment:
  name: generalisation

train:
  max_total_steps: 2000000

hydra:
  sweeper:
    params:
      algorithm: q,sspfq,dyna_sspfq,sspfq_geo,dyna_sspfq_geo,dynaq_classic,prioritized_sweeping,watkins_q_lambda,memoriser_geo
      map: gen_maze1,gen_maze2,gen_rooms,gen_random10,gen_random30
      map.seed: 100,101
      map.pair: range(0,5)
      map.moves: 4,8
