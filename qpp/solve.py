"""`python -m qpp.maps solve MAP [--algorithm PRESET] [--set key=value ...]`: does a variant's optimum reach the goal?

Builds the environment tables of a map under a preset's reward and discount (`qpp.env.build_env`: Eq. 11, or
switch R's Eq. 9-10, or shaping), solves that deterministic MDP exactly (`qpp.planning.value_iteration`) and
follows the optimal policy from the start (`policy_path`: lowest action index on ties, stopped at a revisit).
It prints whether that policy reaches the goal and its length beside the planner's optimum. Exit 0 when it
reaches the goal, 1 when it does not (no learner can then converge to a path: the design breaks), 2 on bad input.
The policy is that of the MDP, not of a learner: it shows what the reward and discount ask for.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
"""The project's conf/ folder (the maps and presets that `solve` composes, as pipelines.train does)."""


def add_subcommand(sub) -> None:
    """Add `solve` to the subcommands of `python -m qpp.maps`."""
    solve = sub.add_parser("solve", help="does the optimal policy of a preset's reward/discount reach the goal? "
                                         "(value iteration; exit 0 yes, 1 no)")
    solve.add_argument("map", help="a map config name (conf/map/: env1, maze-32-32-2, random, ...) or a .map file")
    solve.add_argument("--algorithm", default="q", help="preset (conf/algorithm/), default q")
    solve.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                       help="a config override as for pipelines.train (map.moves=8, "
                            "algorithm.distance_reward.metric=geodesic, ...); repeatable")


def compose_problem(map_arg: str, algorithm: str, overrides: list[str]):
    """The composed config of a map and preset with overrides (Hydra's compose API; schemas registered)."""
    from hydra import compose, initialize_config_dir

    from qpp.config import register_configs

    register_configs()
    if map_arg.endswith(".map"):
        head = ["map=movingai", f"map.file={map_arg}"]
    else:
        head = [f"map={map_arg}"]
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("config", overrides=[*head, f"algorithm={algorithm}", *overrides])


def solve(cfg) -> dict:
    """Solve the MDP of `cfg` (map and algorithm): the optimal policy's path and the planner's optimum."""
    from qpp.config import check_ranges
    from qpp.env import build_env
    from qpp.maps import load_map
    from qpp.planning import octile_scored, path_length, policy_path, scored_plan, value_iteration

    check_ranges(cfg.algorithm)
    grid = load_map(cfg.map)
    tables = build_env(grid, cfg.algorithm)
    vi = value_iteration(tables)
    states, reached = policy_path(tables, vi.policy)
    cells = [grid.cell(s) for s in states]
    plan = scored_plan(grid)  # the optimum runs are scored against (SPEC 8: moves, or octile with sqrt2)
    if octile_scored(grid):
        optimal = float(grid.optimal_length) if grid.optimal_length else float(plan.length)
        length = path_length(cells) if reached else math.nan
    else:
        optimal, length = float(plan.steps), (float(len(cells) - 1) if reached else math.nan)
    return {
        "map": grid.name, "preset": str(cfg.algorithm.name), "moves": grid.moves, "reached": reached,
        "steps": len(cells) - 1, "length": length, "optimal_length": optimal, "optimal_steps": plan.steps,
        "iterations": vi.iterations, "start_value": float(vi.values[tables.start]), "path": cells,
    }


def run(args: argparse.Namespace) -> int:
    """The `solve` subcommand: print the verdict; exit 0 (reaches the goal), 1 (does not), 2 (bad input)."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from qpp.config import ConfigError
    from qpp.maps import MapError

    try:
        out = solve(compose_problem(args.map, args.algorithm, args.overrides))
    except (ConfigError, MapError, HydraException, OmegaConfBaseException, ValueError) as e:
        print("error: " + " ".join(str(e).split()), file=sys.stderr)
        return 2
    head = f"{out['map']} ({out['moves']} moves), preset {out['preset']}: value iteration ({out['iterations']} sweeps)"
    if out["reached"]:
        ratio = out["length"] / out["optimal_length"]
        print(f"{head}: the optimal policy reaches the goal in {out['steps']} moves, length {out['length']:.4g} "
              f"vs the planner's optimum {out['optimal_length']:.4g} ({ratio:.3f}x)")
        return 0
    last = out["path"][-1]
    print(f"{head}: the optimal policy does NOT reach the goal: from the start it takes {out['steps']} moves to "
          f"{list(last)} and then returns to a cell it visited (or stays); the planner's optimum is "
          f"{out['optimal_length']:.4g}")
    return 1
