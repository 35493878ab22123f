# Any Moving AI .map file: python -m pipelines.train map=movingai map.file=PATH.map
#   map.start=[r,c] map.goal=[r,c]   or   map.scen=PATH.scen map.scen_index=K
# Paths are relative to the current directory; bare names are also looked up in qpp/data/maps/.
name: null
layout: null
file: ???
start: null
goal: null
scen: null
scen_index: null
moves: 4
