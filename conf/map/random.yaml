# Seeded random map of size x size cells, always solvable (the scaling study's maps).
# Seeded random map for the scaling study: size x size, start (0,0), goal (size-1,size-1), always
# solvable; e.g. map=random map.random.size=32 map.random.density=0.25 map.random.seed=3
name: null
layout: null
file: null
start: null
goal: null
scen: null
scen_index: null
moves: 4
random:
  size: 16
  density: 0.2
  seed: 0
