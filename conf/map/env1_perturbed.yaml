# env1 with a few cells flipped by a seed (map.perturb.seed, map.perturb.cells): a family of env2 for Table 4.
# env1 with `perturb.cells` cells flipped (blocked <-> free; never start or goal), drawn from
# `perturb.seed` and redrawn until the start still reaches the goal and the optimal path changes
# (qpp.maps.perturb.PERTURB_RULE): a seeded family of env2 for Table 4 (experiment table4_family).
#   python -m pipelines.train map=env1_perturbed map.perturb.seed=3 map.perturb.cells=2
# The map is named env1-c<cells>-s<seed>; its runs log params map.perturb.changed ("r,c:-" blocked,
# "r,c:+" opened; (row, col) counted from 0), map.perturb.blocks_route (every optimal route of env1
# crosses a newly blocked cell) and map.perturb.base_length / map.perturb.length, and the tag
# qpp.map.perturb.blocks_route.
defaults:
  - env1
  - _self_

name: env1_perturbed
perturb:
  seed: 0
  cells: 2
