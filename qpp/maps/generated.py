"""Generated maps: seeded random maps (the scaling study, `random_map`) and maps of the Moving AI kinds with
scenario-like start-goal pairs (held-out maps, `generate`).

Everything here is deterministic: the same arguments give the same cells, bit for bit, on every machine
(`numpy.random.default_rng` seeded with the arguments, cells visited in a fixed order).

* `random_map`: ``round(density * size^2)`` obstacles, start at the top left, goal at the bottom right.
* `generate`: a ``maze`` (corridors of width 1 or 2), ``rooms`` (square rooms with one-cell doors) or
  ``random`` (an exact fraction of blocked cells) map, and its start-goal pair ``pair`` drawn like a Moving
  AI scenario bucket (`PAIR_RULE`) inside the map's largest connected component.

Cells are (row, col) counted from 0, as everywhere in qpp.
"""

from __future__ import annotations

import heapq
import math

import numpy as np

from qpp.maps.grid import ACTIONS4, ACTIONS8, Grid, MapError, breadth_first, reachable, successor_table

KINDS = ("maze", "rooms", "random")
"""Generated map kinds (`map.kind`)."""

N_PAIRS = 5
"""Start-goal pairs per generated map (`map.pair` = 0..N_PAIRS-1)."""

BUCKET_WIDTH = 4
"""Moving AI's scenario buckets: bucket b holds the pairs whose octile optimal length is in [4b, 4b + 4)."""

PAIR_RULE = (
    "pair i of N_PAIRS has its octile optimal length in bucket b_i = [4 b_i, 4 b_i + 4), the buckets spread "
    "evenly from bucket 1 to the largest bucket of the map's largest component (estimated by a double sweep); "
    "its start is the first cell, in a seeded order, with a goal in that bucket (the last pair starts at the "
    "double sweep's end, which has one), and the goal is drawn among them; when no tried start has one (a "
    "tiny map), the pair nearest the bucket's low end is used and meta records its real bucket"
)
"""How `generate` draws its start-goal pairs, in words."""


def random_map(size: int, density: float, seed: int, moves: int = 4) -> Grid:
    """A solvable size x size map with round(density * size^2) obstacles, start (0,0), goal at the corner.

    Obstacles are drawn by np.random.default_rng(seed) among the cells other than start and goal;
    layouts whose goal is unreachable are redrawn (same generator), at most 200 times.
    """
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 2:
        raise MapError(f"map.random.size: must be an integer >= 2, got {size!r}")
    if not 0.0 <= float(density) < 1.0:
        raise MapError(f"map.random.density: must be in [0, 1), got {density!r}")
    size = int(size)
    n = size * size
    k = min(int(round(float(density) * n)), n - 2)
    start, goal = (0, 0), (size - 1, size - 1)
    candidates = np.arange(1, n - 1)  # all cells but start (index 0) and goal (index n - 1)
    rng = np.random.default_rng(seed)
    name = f"random-{size}-{density}-{seed}"
    for _ in range(200):
        blocked = np.zeros(n, dtype=bool)
        blocked[rng.choice(candidates, size=k, replace=False)] = True
        blocked = blocked.reshape(size, size)
        if reachable(blocked, start, goal):
            return Grid(name=name, blocked=blocked, start=start, goal=goal, moves=moves, source=name)
    raise MapError(f"{name}: no solvable map in 200 draws; density {density} is too high")


# --------------------------------------------------------------------------------------------------
# Generated maps


def _carve_tree(rng: np.random.Generator, m: int) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """The edges of a random spanning tree of the m x m lattice (randomised depth-first search)."""
    seen = np.zeros((m, m), dtype=bool)
    first = (int(rng.integers(m)), int(rng.integers(m)))
    seen[first] = True
    stack, edges = [first], []
    while stack:
        i, j = stack[-1]
        options = [(i + di, j + dj) for di, dj in ACTIONS4 if 0 <= i + di < m and 0 <= j + dj < m
                   and not seen[i + di, j + dj]]
        if not options:
            stack.pop()
            continue
        nxt = options[int(rng.integers(len(options)))]
        seen[nxt] = True
        edges.append(((i, j), nxt))
        stack.append(nxt)
    return edges


def _lattice(size: int, inner: int, what: str) -> tuple[np.ndarray, int]:
    """A blocked size x size grid with an m x m lattice of free inner x inner squares (walls 1 thick)."""
    m = (size - 1) // (inner + 1)
    if m < 2:
        raise MapError(f"map.size: {size} is too small for {what} (needs at least {2 * inner + 3})")
    blocked = np.ones((size, size), dtype=bool)
    for i in range(m):
        for j in range(m):
            r, c = 1 + i * (inner + 1), 1 + j * (inner + 1)
            blocked[r:r + inner, c:c + inner] = False
    return blocked, m


def _open_wall(blocked: np.ndarray, a: tuple[int, int], b: tuple[int, int], inner: int, span: slice) -> None:
    """Free the wall cells between lattice squares a and b (neighbours), along `span` of the shared side."""
    (i, j), (k, l) = sorted((a, b))
    step = inner + 1
    if i == k:  # side by side: the wall column right of a
        col = (j + 1) * step
        blocked[1 + i * step + span.start:1 + i * step + span.stop, col] = False
    else:  # one above the other: the wall row below a
        row = (i + 1) * step
        blocked[row, 1 + j * step + span.start:1 + j * step + span.stop] = False


def _maze(size: int, corridor: int, rng: np.random.Generator) -> np.ndarray:
    """A perfect maze: corridors `corridor` cells wide, walls 1 thick, every corridor cell reachable."""
    blocked, m = _lattice(size, corridor, f"a maze of corridor width {corridor}")
    for a, b in _carve_tree(rng, m):
        _open_wall(blocked, a, b, corridor, slice(0, corridor))
    return blocked


def _rooms(size: int, room: int, rng: np.random.Generator) -> np.ndarray:
    """Square rooms (`room` x `room` free cells, walls 1 thick) joined by one-cell doors: a door in every wall
    of a random spanning tree of the rooms (so every room is reachable) and in each other wall with p 1/2."""
    blocked, m = _lattice(size, room, f"rooms of side {room}")
    tree = {tuple(sorted(e)) for e in _carve_tree(rng, m)}
    for i in range(m):
        for j in range(m):
            for b in ((i, j + 1), (i + 1, j)):
                if b[0] >= m or b[1] >= m:
                    continue
                door = int(rng.integers(room))
                extra = rng.random() < 0.5
                if ((i, j), b) in tree or extra:
                    _open_wall(blocked, (i, j), b, room, slice(door, door + 1))
    return blocked


def _random(size: int, density: float, rng: np.random.Generator) -> np.ndarray:
    """Exactly round(density * size^2) blocked cells, drawn uniformly without replacement."""
    n = size * size
    blocked = np.zeros(n, dtype=bool)
    blocked[rng.choice(n, size=int(round(density * n)), replace=False)] = True
    return blocked.reshape(size, size)


def generated_blocked(kind: str, size: int, seed: int, *, corridor: int = 1, room: int = 3,
                      density: float = 0.2) -> np.ndarray:
    """The (size, size) blocked-cell array of a generated map (see `generate`); checks its arguments."""
    if kind not in KINDS:
        raise MapError(f"map.kind: must be one of {', '.join(KINDS)}, got {kind!r}")
    for key, value, low in (("map.size", size, 4), ("map.seed", seed, 0), ("map.corridor", corridor, 1),
                            ("map.room", room, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise MapError(f"{key}: must be an integer >= {low}, got {value!r}")
    if kind == "maze" and corridor not in (1, 2):
        raise MapError(f"map.corridor: must be 1 or 2, got {corridor!r}")
    if kind == "random" and not (isinstance(density, (int, float)) and 0.0 <= density <= 0.5):
        raise MapError(f"map.density: must be in [0, 0.5] (Moving AI's random maps: 0.1..0.3), got {density!r}")
    rng = np.random.default_rng([int(seed), KINDS.index(kind), int(size)])
    if kind == "maze":
        return _maze(int(size), int(corridor), rng)
    if kind == "rooms":
        return _rooms(int(size), int(room), rng)
    return _random(int(size), float(density), rng)


def largest_component(blocked: np.ndarray) -> np.ndarray:
    """Bool mask of the largest 4-connected set of free cells (ties: the one holding the first such cell in
    row-major order). Without corner cutting 8 moves connect exactly the same cells."""
    label = np.full(blocked.size, -1, dtype=np.int64)
    sizes: list[int] = []
    successors = successor_table(blocked, ACTIONS4).tolist()
    for s in np.flatnonzero(~blocked.ravel()).tolist():
        if label[s] < 0:
            component = list(breadth_first(successors, s))
            label[component] = len(sizes)
            sizes.append(len(component))
    if not sizes:
        return np.zeros(blocked.shape, dtype=bool)
    return (label == int(np.argmax(sizes))).reshape(blocked.shape)


def octile_distances(blocked: np.ndarray, source: tuple[int, int]) -> np.ndarray:
    """Octile shortest-path length from `source` to every cell (Dijkstra, 8 moves, no corner cutting; the
    metric of Moving AI's scenario lengths); inf where unreachable or blocked."""
    h, w = blocked.shape
    table = successor_table(blocked, ACTIONS8).tolist()
    costs = [math.sqrt(2.0) if dr and dc else 1.0 for dr, dc in ACTIONS8]
    dist = np.full(h * w, math.inf)
    first = source[0] * w + source[1]
    dist[first] = 0.0
    done = np.zeros(h * w, dtype=bool)
    heap = [(0.0, first)]  # ties by state r * w + c: the order of (r, c)
    while heap:
        d, s = heapq.heappop(heap)
        if done[s]:
            continue
        done[s] = True
        for nxt, cost in zip(table[s], costs):
            if nxt == s or done[nxt]:  # the move rule keeps the agent in place: no move
                continue
            nd = d + cost
            if nd < dist[nxt] - 1e-12:
                dist[nxt] = nd
                heapq.heappush(heap, (nd, nxt))
    return dist.reshape(h, w)


def pair_buckets(max_bucket: int, n: int = N_PAIRS) -> list[int]:
    """The n target buckets, spread evenly over 1..max_bucket (repeats on small maps)."""
    top = max(1, int(max_bucket))
    return [int(round(1 + i * (top - 1) / (n - 1))) for i in range(n)] if n > 1 else [top]


def _cells(mask: np.ndarray) -> list[tuple[int, int]]:
    return [(int(r), int(c)) for r, c in zip(*np.nonzero(mask))]


def _draw_pair(blocked: np.ndarray, component: np.ndarray, seed: int, pair: int
               ) -> tuple[tuple[int, int], tuple[int, int], float, int]:
    """(start, goal, octile length, bucket) of pair `pair` by PAIR_RULE."""
    cells = _cells(component)
    # double sweep: the farthest cell from the first cell, then the farthest from that one
    far = np.where(component, octile_distances(blocked, cells[0]), -1.0)
    u = tuple(int(x) for x in np.unravel_index(int(np.argmax(far)), far.shape))
    from_u = octile_distances(blocked, u)
    diameter = float(np.max(np.where(component, from_u, -1.0)))
    bucket = pair_buckets(int(diameter // BUCKET_WIDTH))[pair]
    rng = np.random.default_rng([int(seed), 7919, int(pair)])
    order = [cells[i] for i in rng.permutation(len(cells)).tolist()]
    order.insert(0 if pair == N_PAIRS - 1 else min(20, len(order)), u)  # u has a goal in the top bucket
    lo, hi = BUCKET_WIDTH * bucket, BUCKET_WIDTH * (bucket + 1)
    best: tuple[float, tuple[int, int], tuple[int, int]] | None = None  # closest miss, if no cell hits
    for start in order[:200]:
        dist = from_u if start == u else octile_distances(blocked, start)
        hit = component & (dist >= lo - 1e-9) & (dist < hi - 1e-9)
        if hit.any():
            goals = _cells(hit)
            goal = goals[int(rng.integers(len(goals)))]
            return start, goal, float(dist[goal]), bucket
        reach = np.where(component & (dist > 0), dist, math.inf)
        near = np.unravel_index(int(np.argmin(np.abs(reach - lo))), reach.shape)
        miss = abs(float(reach[near]) - lo)
        if math.isfinite(miss) and (best is None or miss < best[0]):
            best = (miss, start, (int(near[0]), int(near[1])))
    assert best is not None
    _, start, goal = best
    length = float(octile_distances(blocked, start)[goal])
    return start, goal, length, int(length // BUCKET_WIDTH)


def generate(kind: str, size: int, seed: int, pair: int = 0, *, corridor: int = 1, room: int = 3,
             density: float = 0.2, moves: int = 4) -> Grid:
    """A generated map of `kind` with its start-goal pair `pair` (0..N_PAIRS-1), deterministic in all arguments.

    ``maze``: a perfect maze (corridors `corridor` = 1 or 2 cells wide, walls 1 thick, every corridor cell
    reachable); ``rooms``: `room` x `room` rooms, one-cell doors (a spanning tree of doors plus each other
    wall with p 1/2); ``random``: exactly round(`density` size^2) blocked cells. Unused rows and columns at
    the bottom and right of a maze or rooms map are blocked. The pair lies in the largest connected
    component (PAIR_RULE); the pair is the same for 4 and 8 moves. ``meta`` holds the pair's octile length
    and bucket and the map family (the name without the pair).
    """
    blocked = generated_blocked(kind, size, seed, corridor=corridor, room=room, density=density)
    if isinstance(pair, bool) or not isinstance(pair, (int, np.integer)) or not 0 <= pair < N_PAIRS:
        raise MapError(f"map.pair: must be an integer in 0..{N_PAIRS - 1}, got {pair!r}")
    component = largest_component(blocked)
    detail = {"maze": f"{kind}{corridor}", "rooms": f"{kind}{room}", "random": f"{kind}{round(100 * density)}"}[kind]
    family = f"{detail}-{size}-s{seed}"
    if component.sum() < 2:
        raise MapError(f"{family}: fewer than 2 connected free cells; lower map.density")
    start, goal, length, bucket = _draw_pair(blocked, component, int(seed), int(pair))
    meta = {"family": family, "pair.octile_length": length, "pair.bucket": bucket,
            "free_in_component": int(component.sum())}
    return Grid(name=f"{family}-p{pair}", blocked=blocked, start=start, goal=goal, moves=moves,
                source=f"generated map {family}", meta=meta)
