"""Grid maps (docs/readings.md §1 and 7): one `Grid` type, its move rule, its readers, generators and reference paths.

Ways to get a map, all returning a validated `Grid`:

* `parse_layout` (`layout.py`): an ASCII drawing (``.`` free, ``#`` blocked, ``S`` start, ``G`` goal), as used by
  our own maps env1 and env2 in ``conf/map/``;
* `read_movingai_map` + `read_scen` (`movingai.py`): the Moving AI benchmark formats (Sturtevant 2012), with
  packaged copies in ``qpp/data/maps/``;
* `random_map` and `generate` (`generated.py`): seeded random obstacles for the scaling study, and generated
  mazes, rooms and random maps with bucketed start-goal pairs; `perturb` (`perturb.py`): seeded changes of cells
  of another map.

`load_map` (`load.py`) picks one of them from a ``map`` config. `grid.py` holds the `Grid`, the one move rule
(`successor_table`) and the one breadth-first search; `search.py` the optimal reference paths (BFS, octile A*).
Every user mistake raises `MapError`, one line ``SOURCE[:LINE[:COL]]: what is wrong``.

The map tool of the app (``python -m pipelines.maps check|solve|controls``, `pipelines/maps.py`) uses this package.
"""

from qpp.maps.generated import generate, random_map
from qpp.maps.grid import ACTIONS4, ACTIONS8, Grid, MapError, actions_of, breadth_first, successor_table
from qpp.maps.layout import parse_layout
from qpp.maps.load import content_keyed, load_map, scenario_sample
from qpp.maps.movingai import PACKAGED_MAPS, Scenario, read_movingai_map, read_scen
from qpp.maps.perturb import perturb
from qpp.maps.search import SQRT2, Route, astar_octile, bfs, fewest_moves, path_length, shortest_path

__all__ = [
    "ACTIONS4",
    "ACTIONS8",
    "PACKAGED_MAPS",
    "SQRT2",
    "Grid",
    "MapError",
    "Route",
    "Scenario",
    "actions_of",
    "astar_octile",
    "bfs",
    "breadth_first",
    "content_keyed",
    "fewest_moves",
    "generate",
    "load_map",
    "parse_layout",
    "path_length",
    "perturb",
    "random_map",
    "read_movingai_map",
    "read_scen",
    "scenario_sample",
    "shortest_path",
    "successor_table",
]
