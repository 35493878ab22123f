"""`load_map`: the `Grid` a ``map`` config describes (conf/map/*.yaml), the run key's view of a config with its maps
keyed by contents (`content_keyed`), and the fixed scenario sample of the Moving AI experiment.

Exactly one of ``layout`` (ASCII, `qpp.maps.layout`), ``file`` (Moving AI .map with start and goal or a .scen line,
`qpp.maps.movingai`), ``random`` or ``kind`` (`qpp.maps.generated`); ``perturb`` then flips cells of the map
(`qpp.maps.perturb`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, ListConfig, OmegaConf

from qpp.maps.generated import generate, random_map
from qpp.maps.grid import CELLS, Grid, MapError, actions_of, as_cell, check_problem, where
from qpp.maps.layout import parse_layout
from qpp.maps.movingai import Scenario, read_movingai_map, read_scen, resolve, warn_once
from qpp.maps.perturb import perturb as perturbed
from qpp.maps.search import astar_octile

_MAP_KEYS = ("name", "layout", "file", "start", "goal", "scen", "scen_index", "scen_sample", "moves", "random",
             "perturb", "kind", "size", "seed", "pair", "corridor", "room", "density")


def _config_values(cfg: Mapping) -> dict:
    """The map config as plain Python values (missing keys None); MapError for '???' values."""
    values = {}
    for key in _MAP_KEYS:
        missing = isinstance(cfg, DictConfig) and OmegaConf.is_missing(cfg, key)
        value = None if missing else cfg.get(key)
        if missing or (isinstance(value, str) and value == "???"):
            raise MapError(f"map config: map.{key} must be given (it is ???), e.g. map.{key}=...")
        if isinstance(value, (DictConfig, ListConfig)):
            value = OmegaConf.to_container(value, resolve=True)
        values[key] = value
    return values


def scenario_sample(n: int, seed: int = 0) -> list[int]:
    """A fixed, seeded order of the n scenario lines of a file: `map.scen_sample=k` takes the k-th.

    The Moving AI experiment sweeps k = 0..K-1 on every map, so each map gets its own K scenario lines
    drawn without replacement across its length buckets (the lines of a .scen file are sorted by bucket).
    """
    return [int(i) for i in np.random.default_rng(seed).permutation(n)]


def load_map(cfg: Mapping) -> Grid:
    """The Grid described by a `map` config (dict or DictConfig), with its ``map.diagonal_cost``; see
    `_load_map` and conf/map/*.yaml."""
    cost = cfg.get("diagonal_cost") if hasattr(cfg, "get") else None
    cost = "1" if cost is None else str(cost)
    grid = _load_map(cfg)
    return grid if cost == grid.diagonal_cost else dataclasses.replace(grid, diagonal_cost=cost)


def _load_map(cfg: Mapping) -> Grid:
    """The Grid described by a `map` config (dict or DictConfig); see conf/map/*.yaml.

    Exactly one of `layout` (ASCII), `file` (Moving AI .map), `random` ({size, density, seed}) or `kind`
    (a generated map, `qpp.maps.generated.generate`: `size`, `seed`, `pair`, `corridor`, `room`, `density`).
    With `file`, start and goal are [row, col] lists, or, when both are null, come from line
    `scen_index` (from 0, header excluded) of the `scen` file; `scen_sample` = k instead takes the k-th
    line of `scenario_sample` (a fixed, seeded sample). A scenario's map is named ``<name>-scen<index>`` (a
    config named so already, as conf/map/maze-32-32-2-scen36.yaml, keeps its name; its family drops the suffix), one
    with explicit start and goal ``<name>-s<r>.<c>-g<r>.<c>`` (two problems on one map never share a name;
    ``meta["family"]`` is the name alone), and a scenario's octile optimal length is recomputed by the
    planner: a line that disagrees is warned about and the planner's value kept (`Grid.optimal_length`).
    Files are found by `resolve`. `perturb` ({seed, cells}) then flips cells of the map
    (`qpp.maps.perturb.perturb`).
    """
    v = _config_values(cfg)
    moves = 4 if v["moves"] is None else v["moves"]
    actions_of(moves)
    name = v["name"]
    origin = f"map config '{name}'" if name else "map config"
    given = [k for k in ("layout", "file", "random", "kind") if v[k] is not None]
    if len(given) != 1:
        which = "got none; e.g. map.file=PATH.map" if not given else "got " + " and ".join(given)
        raise MapError(f"{origin}: give exactly one of map.layout, map.file, map.random, map.kind ({which})")
    grid = _load_base(v, name, origin, moves)
    perturb = v["perturb"]
    if perturb is not None:
        if not isinstance(perturb, Mapping) or set(perturb) != {"seed", "cells"}:
            raise MapError(f"{origin}: map.perturb must be {{seed, cells}} or null, got {perturb!r}")
        grid = perturbed(grid, perturb["seed"], perturb["cells"])
    return grid


def _load_base(v: dict, name: str | None, origin: str, moves: int) -> Grid:
    """`load_map` before any perturbation."""
    if v["kind"] is not None:
        opts = {k: v[k] for k in ("corridor", "room", "density") if v[k] is not None}
        for key in ("size", "seed", "pair"):
            if v[key] is None:
                raise MapError(f"{origin}: a generated map (map.kind={v['kind']}) needs map.{key}")
        return generate(v["kind"], v["size"], v["seed"], v["pair"], moves=moves, **opts)
    if v["random"] is not None:
        rnd = v["random"]
        if not isinstance(rnd, Mapping) or set(rnd) != {"size", "density", "seed"}:
            raise MapError(f"{origin}: map.random must be {{size, density, seed}}, got {rnd!r}")
        return random_map(rnd["size"], rnd["density"], rnd["seed"], moves=moves)
    if v["layout"] is not None:
        if v["start"] is not None or v["goal"] is not None or v["scen"] is not None:
            raise MapError(
                f"{origin}: a layout marks start and goal with S and G; set map.start, map.goal, map.scen to null"
            )
        return parse_layout(v["layout"], name=name or "layout", source=f"{origin} layout", moves=moves)

    path = resolve(v["file"], "map file")
    blocked = read_movingai_map(path)
    name = name or path.stem
    start, goal = v["start"], v["goal"]
    if (start is None) != (goal is None):
        raise MapError(f"{origin}: give both map.start and map.goal, or neither (to take them from map.scen)")
    if start is not None:
        start, goal = as_cell(start, "map.start", origin), as_cell(goal, "map.goal", origin)
        pair = f"s{start[0]}.{start[1]}-g{goal[0]}.{goal[1]}"  # two problems on one map never share a name
        return Grid(name=f"{name}-{pair}", blocked=blocked, start=start, goal=goal, moves=moves, source=str(path),
                    meta={"family": name})
    if v["scen"] is None:
        raise MapError(f"{origin}: no start and goal: give map.start and map.goal, or map.scen (and map.scen_index)")
    scen_path = resolve(v["scen"], "scenario file")
    scenarios = read_scen(scen_path)
    index = 0 if v["scen_index"] is None else v["scen_index"]
    if v["scen_sample"] is not None:
        k = v["scen_sample"]
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < len(scenarios):
            raise MapError(f"{scen_path}: scenario sample {k} out of range 0..{len(scenarios) - 1}")
        index = scenario_sample(len(scenarios))[k]
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(scenarios):
        raise MapError(f"{scen_path}: scenario index {index} out of range 0..{len(scenarios) - 1}")
    sc = scenarios[index]
    h, w = blocked.shape
    if (sc.width, sc.height) != (w, h):
        raise MapError(
            f"{where(scen_path, sc.line)}: scenario is for a {sc.width} x {sc.height} map ({sc.map}), "
            f"but {path.name} is {w} x {h} (width x height)"
        )
    check_problem(blocked, sc.start, sc.goal, where(scen_path, sc.line), moves=moves)
    length = scenario_length(blocked, sc, scen_path)
    family = name.removesuffix(f"-scen{index}")  # a map config named after its line keeps its name
    return Grid(
        name=f"{family}-scen{index}", blocked=blocked, start=sc.start, goal=sc.goal, moves=moves, source=str(path),
        optimal_length=length, meta={"family": family, "scen.index": index, "scen.optimal_length": sc.optimal_length},
    )


def content_keyed(config: Mapping[str, Any]) -> dict[str, Any]:
    """A plain config with its maps (``map``, ``experiment.transfer.source``) keyed by contents: each map's
    ``file`` and ``scen`` paths replaced by ``digest``, `Grid.digest` (cells, start, goal, moves, diagonal
    cost, the scenario line's length), and ``maps`` (a folder to sweep) dropped. What the run key hashes
   : an edited map file is a new run, a moved one is not. A map that does not load is kept as
    given (it never makes a run)."""

    def keyed(node: Any) -> Any:
        if not isinstance(node, Mapping) or not node:
            return node
        try:
            grid = load_map(node)
        except MapError:
            return dict(node)
        out = {k: v for k, v in node.items() if k not in ("file", "scen")}
        out["digest"] = grid.digest()
        return out

    out = {k: v for k, v in config.items() if k != "maps"}
    out["map"] = keyed(out.get("map"))
    experiment = out.get("experiment")
    transfer = experiment.get("transfer") if isinstance(experiment, Mapping) else None
    if isinstance(transfer, Mapping) and "source" in transfer:
        out["experiment"] = {**experiment, "transfer": {**transfer, "source": keyed(transfer["source"])}}
    return out


def scenario_length(blocked: np.ndarray, sc: Scenario, scen_path: str | Path) -> float:
    """The planner's octile optimal length of a scenario line (8 moves, no corner cutting, what a .scen
    length means); a line whose own length differs by more than 1e-4 is warned about."""
    route = astar_octile(Grid("scenario", blocked, sc.start, sc.goal, moves=8, source=str(scen_path)))
    assert route is not None  # check_problem: reachable, the same with 4 and 8 moves
    if abs(route.length - sc.optimal_length) > 1e-4:
        warn_once("%s: the scenario's optimal length %.8f disagrees with the planner's %.8f (start %s, goal %s, "
                  f"{CELLS}); using the planner's", where(scen_path, sc.line), sc.optimal_length,
                  route.length, sc.start, sc.goal)
    return float(route.length)
