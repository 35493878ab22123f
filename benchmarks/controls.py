"""The controls of the oracle comparisons, measured on every problem of experiments beyond_env1, beyond,
beyond_random and generalisation (docs/fair-comparisons.md): what acting on the immediate reward alone gives, and
the planner's work.

    python benchmarks/controls.py [--kinds env1 movingai random generated]

For each problem: the planner (the scored search's optimum, node expansions, fastest of 5 wall times), the
oracle's distance field (states settled), and acting greedily on the immediate reward (no learning, lowest action
index on ties) of memoriser_geo (the geodesic reward, what the _geo presets are given) and of sspfq (the paper's
Euclidean Eq. 9-10): optimal from the start, and the share of states from which it reaches the goal on a shortest
path. Then totals per kind. Timings are wall times of this machine now: measure on an idle one.
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MOVINGAI = ("empty-8-8", "maze-32-32-2", "room-32-32-4")
GENERATED = ("gen_maze1", "gen_maze2", "gen_rooms", "gen_random10", "gen_random30")
PRESETS = ("memoriser_geo", "sspfq")


def problems(kinds: list[str]) -> list[tuple[str, list[str]]]:
    """(kind, map overrides) of every problem of the four experiments (their declared maps, moves and lines)."""
    out: list[tuple[str, list[str]]] = []
    if "env1" in kinds:
        out.append(("env1", ["map=env1"]))
    if "movingai" in kinds:
        out += [("movingai", [f"map={m}", "map.scen_index=null", f"map.scen_sample={k}", f"map.moves={n}"])
                for m, n, k in itertools.product(MOVINGAI, (4, 8), range(5))]
    if "random" in kinds:
        out += [("random", ["map=random", f"map.random.size={s}", f"map.random.seed={k}"])
                for s, k in itertools.product((16, 32, 64), range(3))]
    if "generated" in kinds:
        out += [("generated", [f"map={m}", f"map.seed={s}", f"map.pair={p}", f"map.moves={n}"])
                for m, s, p, n in itertools.product(GENERATED, (100, 101), range(5), (4, 8))]
    return out


def main() -> None:
    from hydra import compose, initialize_config_dir

    from qpp.config import register_configs
    from qpp.controls import field_control, greedy_on_reward, planner_control
    from qpp.env import build_env
    from qpp.maps import load_map

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kinds", nargs="+", default=["env1", "movingai", "random", "generated"])
    args = parser.parse_args()
    register_configs()
    totals: dict[str, dict[str, list]] = {}
    print("kind | problem | optimum | expansions | planner ms | field states | "
          + " | ".join(f"{p}: from start, share of states" for p in PRESETS))
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        for kind, overrides in problems(args.kinds):
            cfgs = {p: compose("config", overrides=[*overrides, f"algorithm={p}"]) for p in PRESETS}
            grid = load_map(cfgs[PRESETS[0]].map)
            plan, field = planner_control(grid), field_control(grid)
            greedy = {p: greedy_on_reward(build_env(grid, cfgs[p].algorithm)) for p in PRESETS}
            t = totals.setdefault(kind, {p: [] for p in PRESETS})
            for p in PRESETS:
                t[p].append(greedy[p])
            cells = " | ".join(f"{'yes' if g.from_start else 'no'}, {100 * g.share:.1f} %" for g in greedy.values())
            print(f"{kind} | {grid.name} ({grid.moves} moves) | {plan.length:.4g} | {plan.expansions} | "
                  f"{plan.seconds * 1e3:.3g} | {field.expansions} | {cells}", flush=True)
    print("\nper kind: problems where the greedy walk is optimal from the start; share of states (min-max)")
    for kind, t in totals.items():
        parts = []
        for p, gs in t.items():
            shares = [100 * g.share for g in gs]
            parts.append(f"{p} {sum(g.from_start for g in gs)}/{len(gs)}, {min(shares):.1f}-{max(shares):.1f} % "
                         f"(all states on {sum(g.share == 1.0 for g in gs)})")
        print(f"{kind}: " + "; ".join(parts))


if __name__ == "__main__":
    main()
