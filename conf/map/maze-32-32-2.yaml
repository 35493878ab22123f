# Moving AI benchmark map maze-32-32-2 (packaged in qpp/data/maps/; see ATTRIBUTION.md there).
# Start and goal come from line scen_index (from 0) of the scenario file (default: a mid-length
# problem, 6-22 octile steps, so a preset trains in seconds); map.moves=8 matches the
# scenario's octile optimal length, with 4 moves that length is only a lower bound.
name: maze-32-32-2
layout: null
file: maze-32-32-2.map
start: null
goal: null
scen: maze-32-32-2-even-1.scen
scen_index: 5
moves: 4
