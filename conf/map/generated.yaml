# A generated map of a Moving AI kind (maze, rooms or random), deterministic in its keys.
# A generated map of a Moving AI kind (qpp.maps.generate), deterministic in every key below, for the
# held-out generalisation experiment:
#   python -m pipelines.train map=generated map.kind=maze map.corridor=2 map.size=32 map.seed=7 map.pair=3
# kind: maze (corridors `corridor` = 1 or 2 wide), rooms (`room` x `room` rooms with one-cell doors) or
# random (exactly round(density size^2) blocked cells; Moving AI's use 0.1..0.3). pair 0..4 is a start-goal
# pair drawn like a Moving AI scenario bucket inside the largest connected component: pair i's octile
# optimal length lies in bucket b_i = [4 b_i, 4 b_i + 4), buckets spread evenly from 1 to the map's largest
# (qpp.maps.generated.PAIR_RULE); the same pair for 4 and 8 moves. The map is named <kind><corridor|room|density%>-
# <size>-s<seed>-p<pair>, e.g. maze2-32-s7-p3; the runs' tag qpp.map_family drops the pair.
name: generated
layout: null
file: null
start: null
goal: null
scen: null
scen_index: null
moves: 4
kind: maze
size: 32
seed: 0
pair: 0
corridor: 1
room: 3
density: 0.2
