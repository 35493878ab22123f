"""``python -m pipelines.maps``: check Moving AI maps and scenarios, solve a variant's MDP on a map, measure its controls.

    python -m pipelines.maps check FILE.map|NAME [--scen FILE.scen] [--moves 4|8]    # NAME: a packaged map
    python -m pipelines.maps solve MAP [--algorithm PRESET] [--set key=value ...]
    python -m pipelines.maps controls MAP [--algorithm PRESET] [--set key=value ...]

``check`` prints a map's size; with ``--scen`` it verifies every scenario's optimal length with the planner (BFS
for 4 moves, octile A* for 8): exit 0 ok, 1 on a mismatch, 2 on bad input. ``solve`` builds the environment
tables of a map under a preset's reward and discount (`qpp.env.build_env`: Eq. 11, or switch R's Eq. 9-10, or
shaping), solves that deterministic MDP exactly and follows the optimal policy from the start (`qpp.mdp.solve`);
it prints whether that policy reaches the goal and its length beside the planner's optimum: exit 0 when it
reaches the goal, 1 when it does not (no learner can then converge to a path: the design breaks), 2 on bad input.
``controls`` prints the controls of a comparison on a map (`qpp.controls`, docs/fair-comparisons.md): the planner's
optimum, node expansions and seconds, the oracle's distance field (states settled, seconds), and where acting on the
preset's immediate reward alone (default ``memoriser_geo``: the oracle's reward) reaches the goal on a shortest
path; exit 0, 2 on bad input.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from qpp.maps.grid import CELLS, Grid, MapError, where
from qpp.maps.movingai import read_movingai_map, read_scen, resolve
from qpp.maps.search import shortest_path

CONF_MODULE = "pipelines.conf"
"""Where `solve` finds the maps and presets it composes, as pipelines.train does: the qpp app's configs, installed
as a package (Hydra's ``pkg://pipelines.conf``: the checkout's conf/ in an editable install); ``--conf DIR``
names another folder of configs."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line on stderr, exit 2
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def run_check(args: argparse.Namespace) -> int:
    """The `check` subcommand: print the map's size and the scenarios' verdict; exit 0 (all match), 1 (a mismatch)."""
    args.map = resolve(args.map, "map file")
    if args.scen is not None:
        args.scen = resolve(args.scen, "scenario file")
    blocked = read_movingai_map(args.map)
    h, w = blocked.shape
    n_free = int((~blocked).sum())
    print(f"{args.map}: {h} x {w} (height x width), {h * w} cells, {n_free} free, {h * w - n_free} blocked")
    if args.scen is None:
        return 0
    moves = args.moves or 8
    scenarios = read_scen(args.scen)
    for sc in scenarios:
        if (sc.width, sc.height) != (w, h):
            raise MapError(f"{where(args.scen, sc.line)}: scenario is for a {sc.width} x {sc.height} map, "
                           f"but {args.map} is {w} x {h}")
    base: Grid | None = None
    mismatches: list[str] = []
    for sc in scenarios:
        try:
            if base is None:
                base = Grid("check", blocked, sc.start, sc.goal, moves=moves, source=str(args.map))
                grid = base
            else:
                grid = base.with_start_goal(sc.start, sc.goal)
        except MapError as e:
            mismatches.append(f"  {where(args.scen, sc.line)}: {str(e).split(': ', 1)[-1]}")
            continue
        route = shortest_path(grid)
        got = math.inf if route is None else route.length
        if not abs(got - sc.optimal_length) < 1e-4:
            mismatches.append(
                f"  {where(args.scen, sc.line)}: start {sc.start} goal {sc.goal} ({CELLS}): "
                f"scenario {sc.optimal_length:.8f}, planner {got:.8f}"
            )
    planner = "octile A*" if moves == 8 else "BFS"
    print(
        f"{args.scen}: {len(scenarios)} scenarios, {len(scenarios) - len(mismatches)} match the {planner} "
        f"optimal length ({moves} moves), {len(mismatches)} mismatch"
    )
    for line in mismatches[:5]:
        print(line)
    if len(mismatches) > 5:
        print(f"  ... and {len(mismatches) - 5} more")
    return 1 if mismatches else 0


def add_solve(sub, name: str = "solve", default: str = "q", what: str = "") -> None:
    """Add `solve` (or another subcommand `name` on a map and a preset, default preset `default`)."""
    solve = sub.add_parser(name, help=what or "does the optimal policy of a preset's reward/discount reach the goal? "
                                         "(value iteration; exit 0 yes, 1 no)")
    solve.add_argument("map", help="a map config name (conf/map/: env1, maze-32-32-2, random, ...) or a .map file")
    solve.add_argument("--algorithm", default=default, help=f"preset (conf/algorithm/), default {default}")
    solve.add_argument("--conf", default=None, metavar="DIR",
                       help=f"a folder of qpp configs (default: the installed app's, {CONF_MODULE})")
    solve.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                       help="a config override as for pipelines.train (map.moves=8, "
                            "algorithm.distance_reward.metric=geodesic, ...); repeatable")


def compose_problem(map_arg: str, algorithm: str, overrides: list[str], conf: str | None = None):
    """The composed config of a map and preset with overrides (Hydra's compose API; schemas registered), from the
    configs of `CONF_MODULE` or of the folder `conf`."""
    from hydra import compose, initialize_config_dir, initialize_config_module

    from qpp.config import register_configs

    register_configs()
    if map_arg.endswith(".map"):
        head = ["map=movingai", f"map.file={map_arg}"]
    else:
        head = [f"map={map_arg}"]
    if conf is not None:
        if not (Path(conf) / "config.yaml").is_file():
            raise MapError(f"--conf {conf}: not a folder of qpp configs (no config.yaml)")
        init = initialize_config_dir(config_dir=str(Path(conf).resolve()), version_base="1.3")
    else:
        init = initialize_config_module(config_module=CONF_MODULE, version_base="1.3")
    with init:
        return compose("config", overrides=[*head, f"algorithm={algorithm}", *overrides])


def _answer(args: argparse.Namespace, work):
    """``work(cfg)`` on the composed problem of `args`; a bad map, preset or override is one error line and None."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from qpp.config import ConfigError

    try:
        return work(compose_problem(args.map, args.algorithm, args.overrides, args.conf))
    except (ConfigError, MapError, HydraException, OmegaConfBaseException, ValueError) as e:
        print("error: " + " ".join(str(e).split()), file=sys.stderr)
    except ImportError:
        print(f"error: the qpp app's configs ({CONF_MODULE}) are not installed here; pass --conf DIR", file=sys.stderr)
    return None


def run_solve(args: argparse.Namespace) -> int:
    """The `solve` subcommand: print the verdict; exit 0 (reaches the goal), 1 (does not), 2 (bad input)."""
    from qpp import mdp

    out = _answer(args, mdp.solve)
    if out is None:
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


def controls(cfg) -> str:
    """The controls line of the composed problem `cfg` (`qpp.controls`; see the module's docstring)."""
    from qpp.config import check_ranges
    from qpp.controls import field_control, greedy_on_reward, planner_control
    from qpp.env import build_env
    from qpp.maps.load import load_map

    check_ranges(cfg.algorithm)
    grid = load_map(cfg.map)
    plan, field = planner_control(grid), field_control(grid)
    greedy = greedy_on_reward(build_env(grid, cfg.algorithm))
    start = (f"optimal from the start ({greedy.start_length:.4g})" if greedy.from_start else
             "not optimal from the start" + ("" if math.isnan(greedy.start_length) else
                                             f" ({greedy.start_length:.4g})"))
    return (f"{grid.name} ({grid.moves} moves): the planner: optimum {plan.length:.4g}, 0 episodes, "
            f"{plan.expansions} expansions, {plan.seconds * 1e3:.3g} ms; the oracle's distance field: "
            f"{field.expansions} states, {field.seconds * 1e3:.3g} ms; greedy on {cfg.algorithm.name}'s immediate reward: "
            f"{start}, optimal from {greedy.optimal_states} of {greedy.states} states ({100 * greedy.share:.1f}%)")


def run_controls(args: argparse.Namespace) -> int:
    """The `controls` subcommand: print the controls line; exit 0, 2 on bad input."""
    line = _answer(args, controls)
    if line is None:
        return 2
    print(line)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m pipelines.maps check ...`, `solve ...` or `controls ...` (see the module's docstring); the exit code."""
    parser = _Parser(prog="python -m pipelines.maps", description="Check Moving AI maps and scenarios.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    check = sub.add_parser("check", help="print a map's size; with --scen, verify the scenario lengths")
    check.add_argument("map", help="Moving AI .map file, or a packaged map's name (maze-32-32-2); ./NAME.map for "
                       "a file in the working folder of a packaged map's name")
    check.add_argument("--scen", help="Moving AI .scen file for this map (bare names: also qpp/data/maps/)")
    check.add_argument("--moves", type=int, choices=(4, 8), help="4 (BFS) or 8 (octile A*; default with --scen)")
    add_solve(sub)
    add_solve(sub, "controls", "memoriser_geo", "the planner's work, the oracle's distance field, and acting on the "
                                                "preset's immediate reward alone")
    args = parser.parse_args(argv)
    if args.command == "solve":
        return run_solve(args)
    if args.command == "controls":
        return run_controls(args)
    try:
        return run_check(args)
    except MapError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
