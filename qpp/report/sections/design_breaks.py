"""Section "Where the paper's design breaks": for every map of the Moving AI and scaling experiments, does the
optimum of the MDP that Eq. 9-10 define reach the goal (the map and the algorithm rebuilt from the run's
params, solved by value iteration; when its lowest-index policy misses, does any optimal policy reach it), beside
how many sspfq runs converged there.
"""

from __future__ import annotations

import pandas as pd

from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, table
from qpp.report.runs import IDENTITY_PARAMS, OUTCOME_CONVERGED, map_params, unflatten

__all__ = ["CELLS", "NO_OPTIMUM", "REACHES", "TIE_MISS", "design_breaks_section", "eq910_optimum", "verdict_text"]

BREAK_PRESET = "sspfq"


REACHES, TIE_MISS, NO_OPTIMUM = "reaches", "tie-break miss", "no optimal policy reaches"
"""A map's outcome: the lowest-index optimal policy reaches the goal; it misses but another optimal policy (another
choice among exactly tied actions) reaches it; no optimal policy reaches it."""


def eq910_optimum(row: pd.Series) -> tuple[str | None, str]:
    """Does an optimal policy of the run's reward and discount reach the goal? (outcome, '') with outcome one of
    REACHES, TIE_MISS, NO_OPTIMUM; (None, why) when unknown.

    The map and the algorithm are rebuilt from the run's params (`qpp.maps.load_map`, `qpp.env.build_env`),
    solved by value iteration (`qpp.mdp.value_iteration`); its lowest-index greedy policy is followed from the
    start, and when it misses, every optimal policy is asked (`qpp.mdp.any_optimal_reaches`).
    """
    from qpp.config import algorithm_config
    from qpp.env import build_env
    from qpp.maps import load_map
    from qpp.mdp import any_optimal_reaches, policy_path, value_iteration

    map_cfg = map_params(row)
    if map_cfg is None:
        return None, "layout not in the params"
    try:
        grid = load_map(map_cfg)
        algo = algorithm_config(unflatten(row, "algorithm."))
        tables = build_env(grid, algo)
        vi = value_iteration(tables)
        _, reached = policy_path(tables, vi.policy)
    except Exception as e:  # noqa: BLE001 - an old run's params may no longer build: say so, never crash
        return None, f"{type(e).__name__}: {str(e).splitlines()[0][:80]}"
    if reached:
        return REACHES, ""
    return (TIE_MISS if any_optimal_reaches(tables, vi) else NO_OPTIMUM), ""


CELLS = {REACHES: "yes", TIE_MISS: "tie-break miss: another optimal policy reaches it", NO_OPTIMUM: "**no**"}
"""The table's cell for each outcome."""


def verdict_text(frame: pd.DataFrame, preset: str) -> str:
    """The section's verdict from its frame (columns outcome, runs, converged): the maps where no optimal policy
    reaches the goal, those where only the lowest-index tie-break misses it, and sspfq's convergence on each."""
    known = frame[frame["outcome"].notna()]

    def part(outcome: str) -> tuple[int, int, int]:
        rows = known[known["outcome"] == outcome]
        return len(rows), int(rows[OUTCOME_CONVERGED].sum()), int(rows["runs"].sum())

    (n_none, c_none, r_none), (n_tie, c_tie, r_tie), (n_ok, c_ok, r_ok) = (part(NO_OPTIMUM), part(TIE_MISS),
                                                                          part(REACHES))
    text = (f"**Verdict:** on {n_none} of {len(known)} maps no optimal policy of Eq. 9-10 reaches the goal; there "
            f"{preset} converged in {c_none} of {r_none} runs. ")
    if n_tie:
        text += (f"On {n_tie} more the lowest-index optimal policy misses it only by its choice among exactly tied "
                 "actions (where gamma is 0, beyond C_gamma / k_gamma = 29.4 cells, a move's value is its immediate "
                 "reward, and equal distances tie): another optimal policy reaches the goal, so these are tie-break "
                 f"misses, not misses of the reward and discount; {preset} converged in {c_tie} of {r_tie} runs there. ")
    else:
        text += "No map is a tie-break miss (the lowest-index optimum misses the goal only where every optimum does). "
    return text + (f"On the {n_ok} maps where the lowest-index optimum reaches the goal, {c_ok} of {r_ok} converged. "
                   "Where no optimum reaches the goal no exploration schedule can fix the learner: the reward and "
                   "discount ask for a policy that stays away from the goal (d ignores walls, and gamma is 0 beyond "
                   "29.4 cells).")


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
        outcome, why = eq910_optimum(part.iloc[0])
        conv = int((part["outcome"] == OUTCOME_CONVERGED).sum())
        labels = dict(zip(ident, key if isinstance(key, tuple) else (key,)))
        where = ", ".join(f"{k.split('.', 1)[1].removeprefix('map.')}={v}" for k, v in labels.items()
                          if k.startswith("params.") and v is not None and str(v) not in ("null", "nan", "None"))
        records.append({"experiment": labels["experiment"], "map": labels["map"], "where": where,
                        "outcome": outcome,
                        "optimum_reaches_goal": None if outcome is None else outcome == REACHES,
                        "any_optimum_reaches_goal": None if outcome is None else outcome != NO_OPTIMUM,
                        "why_unknown": why, "runs": len(part), OUTCOME_CONVERGED: conv})
    frame = pd.DataFrame(records)
    md = [f"## {title}", ""]
    if frame.empty:
        md += [f"No {preset} runs in {', '.join(experiments)}.", ""]
        return Section("design_breaks", title, "\n".join(md), status="partial")
    rows = [[esc(r.experiment), esc(r.map), esc(r.where),
             CELLS[r.outcome] if r.outcome is not None else f"unknown ({esc(r.why_unknown)})",
             f"{r.converged}/{r.runs}"] for r in frame.itertuples()]
    known = frame[frame["outcome"].notna()]
    md += [f"For every map (and scenario) of the experiments {', '.join(experiments)} on which {preset} "
           "ran, the MDP that Eq. 9-10 define (the run's own reward and discount, rebuilt from its params) is solved "
           "exactly by value iteration (`qpp.mdp.value_iteration`), and its optimal policy is followed from the "
           "start (lowest action index on ties, stopped at a revisit): does the *optimum* reach the goal? When it does "
           "not, every optimal policy is asked (`qpp.mdp.any_optimal_reaches`: is the goal reachable along actions "
           "within 1e-9 of the best), so a miss of the tie-break alone is told apart. Beside it, "
           f"how many {preset} runs converged there. `python -m pipelines.maps solve MAP --algorithm sspfq` answers "
           "the same for one map.", "",
           table(["experiment", "map", "scenario / size", "Eq. 9-10 optimum reaches the goal",
                  f"{preset} converged"], rows, ["l", "l", "l", "l", "r"]), ""]
    if len(known):
        md += [verdict_text(frame, preset), ""]
    return Section("design_breaks", title, "\n".join(md), tables={"design_breaks": frame})
