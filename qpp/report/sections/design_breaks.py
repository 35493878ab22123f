"""Section "Where the paper's design breaks": for every map of the Moving AI and scaling experiments, does the
optimum of the MDP that Eq. 9-10 define reach the goal (the map and the algorithm rebuilt from the run's
params, solved by value iteration), beside how many sspfq runs converged there.
"""

from __future__ import annotations

import pandas as pd

from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, table
from qpp.report.runs import IDENTITY_PARAMS, map_params, unflatten

__all__ = ["design_breaks_section", "eq910_optimum"]

BREAK_EXPERIMENTS = ("movingai", "scaling")
BREAK_PRESET = "sspfq"


def eq910_optimum(row: pd.Series) -> tuple[bool | None, str]:
    """Does the optimal policy of the run's reward and discount reach the goal? (None, why) when unknown.

    The map and the algorithm are rebuilt from the run's params (`qpp.maps.load_map`, `qpp.env.build_env`),
    solved by value iteration (`qpp.mdp.value_iteration`) and followed from the start.
    """
    from qpp.config import algorithm_config
    from qpp.env import build_env
    from qpp.maps import load_map
    from qpp.mdp import policy_path, value_iteration

    map_cfg = map_params(row)
    if map_cfg is None:
        return None, "layout not in the params"
    try:
        grid = load_map(map_cfg)
        algo = algorithm_config(unflatten(row, "algorithm."))
        tables = build_env(grid, algo)
        _, reached = policy_path(tables, value_iteration(tables).policy)
    except Exception as e:  # noqa: BLE001 - an old run's params may no longer build: say so, never crash
        return None, f"{type(e).__name__}: {str(e).splitlines()[0][:80]}"
    return bool(reached), ""


def design_breaks_section(ctx: Context, cmp: Comparison) -> Section:
    """Per map of the Moving AI and scaling experiments: does Eq. 9-10's optimum reach the goal; did sspfq converge?"""
    experiments = cmp.experiments
    preset = cmp.preset[0] if cmp.preset else BREAK_PRESET
    title = "Where the paper's design breaks"
    gate = ctx.gate("design_breaks", title, list(experiments))
    if gate is not None:
        return gate
    runs = ctx.used[ctx.used["experiment"].isin(experiments) & (ctx.used["preset"] == preset)].copy()
    ident = ["experiment", "map"] + [f"params.{p}" for p in IDENTITY_PARAMS if f"params.{p}" in runs.columns]
    records = []
    for key, part in runs.groupby(ident, dropna=False, sort=True):
        reached, why = eq910_optimum(part.iloc[0])
        conv = int((part["outcome"] == "converged").sum())
        labels = dict(zip(ident, key if isinstance(key, tuple) else (key,)))
        where = ", ".join(f"{k.split('.', 1)[1].removeprefix('map.')}={v}" for k, v in labels.items()
                          if k.startswith("params.") and v is not None and str(v) not in ("null", "nan", "None"))
        records.append({"experiment": labels["experiment"], "map": labels["map"], "where": where,
                        "optimum_reaches_goal": reached, "why_unknown": why, "runs": len(part), "converged": conv})
    frame = pd.DataFrame(records)
    md = [f"## {title}", ""]
    if frame.empty:
        md += [f"No {preset} runs in {', '.join(experiments)}.", ""]
        return Section("design_breaks", title, "\n".join(md), status="partial")
    rows = [[esc(r.experiment), esc(r.map), esc(r.where),
             ("yes" if r.optimum_reaches_goal else "**no**") if r.optimum_reaches_goal is not None
             else f"unknown ({esc(r.why_unknown)})", f"{r.converged}/{r.runs}"] for r in frame.itertuples()]
    known = frame[frame["optimum_reaches_goal"].notna()]
    broken = known[known["optimum_reaches_goal"] == False]  # noqa: E712 - a column of objects
    fine = known[known["optimum_reaches_goal"] == True]  # noqa: E712
    md += [f"For every map (and scenario) of the experiments {', '.join(experiments)} on which {preset} "
           "ran, the MDP that Eq. 9-10 define (the run's own reward and discount, rebuilt from its params) is solved "
           "exactly by value iteration (`qpp.mdp.value_iteration`), and its optimal policy is followed from the "
           "start (lowest action index on ties, stopped at a revisit): does the *optimum* reach the goal? Beside it, "
           f"how many {preset} runs converged there. `python -m qpp.maps solve MAP --algorithm sspfq` answers "
           "the same for one map.", "",
           table(["experiment", "map", "scenario / size", "Eq. 9-10 optimum reaches the goal",
                  f"{preset} converged"], rows, ["l", "l", "l", "l", "r"]), ""]
    if len(known):
        conv_broken = int(broken["converged"].sum()), int(broken["runs"].sum())
        conv_fine = int(fine["converged"].sum()), int(fine["runs"].sum())
        md += [f"**Verdict:** on {len(broken)} of {len(known)} maps the optimal policy of Eq. 9-10 does not reach the "
               f"goal; there {preset} converged in {conv_broken[0]} of {conv_broken[1]} runs, against "
               f"{conv_fine[0]} of {conv_fine[1]} on the maps where the optimum does reach it. Where the optimum "
               "misses the goal no exploration schedule can fix the learner: the reward and discount ask for a "
               "policy that stays away from the goal (d ignores walls, and gamma is 0 beyond C_gamma / k_gamma = "
               "29.4 cells).", ""]
    return Section("design_breaks", title, "\n".join(md), tables={"design_breaks": frame})
