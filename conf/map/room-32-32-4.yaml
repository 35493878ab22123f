# Moving AI benchmark map room-32-32-4 (packaged in qpp/data/maps/; see ATTRIBUTION.md there).
# Start and goal come from line scen_index (from 0) of the scenario file (default: a mid-length
# problem, 6-22 octile steps, so a preset trains in seconds); map.moves=8 matches the
# scenario's octile optimal length, with 4 moves that length is only a lower bound.
name: room-32-32-4
layout: null
file: room-32-32-4.map
start: null
goal: null
scen: room-32-32-4-even-1.scen
scen_index: 3
moves: 4
