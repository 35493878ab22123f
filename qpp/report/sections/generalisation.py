"""Section "Generalisation: held-out maps": every preset of "Beyond the paper" on maps none was tuned on.

It reads experiment ``generalisation`` (conf/experiment/generalisation.yaml): the eight presets, their settings
fixed beforehand, on generated maps of the Moving AI kinds (`qpp.maps.generate`: mazes of corridor width 1 and
2, rooms with doors, random obstacles at 10 % and 30 %; map seeds 100 and up; 5 bucketed start-goal pairs; 4 and 8
moves), or, with ``maps.dir``, on a folder of the user's own Moving AI maps (each map is then its own kind). A
problem is a kind with its move set; an instance is one map, pair (or scenario) and run seed. Per problem the
same table as "Beyond the paper"; then the held-out verdict of the Moving AI target (the _geo presets converge
wherever any preset converges, on optimal paths in >= 95 % of runs), set beside the same measure on the maps the
presets were chosen on, and a figure of median episodes per kind and preset.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from qpp.report import figures
from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt
from qpp.report.runs import OUTCOME_CONVERGED, param, tag_column
from qpp.report.sections.beyond import (GEO, coverage, label_problems, presets_of, problem_table, verdict,
                                         without_controls)
from qpp.report.summary import seeds_text
from qpp.tracking import schema

__all__ = ["generalisation_section"]

TUNED_ON = "beyond"
"""The experiment of the maps the presets were chosen on (the packaged Moving AI maps), for the comparison."""


def kind_label(runs: pd.DataFrame) -> pd.Series:
    """A generated map's kind as shown ("maze, corridor 1", "rooms 3 x 3", "random 30 %"), else its map family
    (a Moving AI file of ``maps.dir``)."""
    kind = param(runs, "map.kind")
    corridor, room = param(runs, "map.corridor").fillna("1"), param(runs, "map.room").fillna("3")
    density = pd.to_numeric(param(runs, "map.density"), errors="coerce").fillna(0.2)
    labels = np.select(
        [kind == "maze", kind == "rooms", kind == "random"],
        ["maze, corridor " + corridor.astype(str), "rooms " + room.astype(str) + " x " + room.astype(str),
         "random " + (100 * density).round().astype(int).astype(str) + " %"],
        default="")
    family = runs.get(tag_column(schema.MAP_FAMILY), pd.Series(None, index=runs.index)).fillna(runs["map"])
    return pd.Series(np.where(labels != "", labels, family.astype(str)), index=runs.index)


def _label(runs: pd.DataFrame) -> pd.DataFrame:
    """Columns _problem (kind and moves) and _instance (problem, map seed, pair or scenario, run seed)."""
    runs = runs.copy()
    moves = param(runs, "map.moves").fillna("4").astype(str)
    runs["_problem"] = kind_label(runs) + " (" + moves + " moves)"
    where = (param(runs, "map.seed").fillna("-").astype(str) + "/"
             + param(runs, "map.pair").fillna(param(runs, "map.scen_sample")).fillna("-").astype(str))
    runs["_instance"] = runs["_problem"] + "/" + runs["map"].astype(str) + "/" + where + "/s" + runs["seed"].astype(str)
    return runs


def _held_out_lines(ctx: Context, runs: pd.DataFrame) -> tuple[list[str], bool | None]:
    """The Moving AI target on the held-out maps, beside the same measure on the maps the presets were chosen on."""
    text, ok, per = coverage(runs, "Held-out maps")
    lines = [f"1. {text}"]
    tuned = ctx.experiment(TUNED_ON)
    if not tuned.empty:
        mai = label_problems(tuned)
        _, _, before = coverage(mai[mai["_kind"] == "movingai"], "Moving AI")
        cells = [f"{p}: converged on {fmt(100 * per[p][0], 0)} % of the held-out instances where any preset "
                 f"converges (on the packaged Moving AI maps they were chosen on: {fmt(100 * before[p][0], 0)} %), "
                 f"optimal paths in {fmt(100 * per[p][1], 0)} % of held-out runs ({fmt(100 * before[p][1], 0)} %)"
                 for p in GEO if p in per and p in before]
        if cells:
            lines.append("2. Held out against tuned: " + "; ".join(cells) + ".")
    return lines, ok


def _fewest(records: list[dict]) -> str:
    """Per information class, which preset has the fewest median episodes on how many problems (among presets
    converging on every run)."""
    frame = pd.DataFrame(records)
    if frame.empty:
        return ""
    full = frame[frame[OUTCOME_CONVERGED] == frame["runs"]]
    out = []
    for cls, mine in full.groupby(full["information"].astype(str), sort=True):
        wins = mine.loc[mine.groupby("problem")["median"].idxmin()]
        parts = [f"{esc(p)} on {n} of {frame['problem'].nunique()} problems"
                 for p, n in wins["preset"].value_counts().items()]
        out.append(f"{esc(cls) or '–'}: {', '.join(parts)}")
    return ("Fewest median episodes to convergence within each information class (never across), among the presets "
            "that converge on every run of a problem: "
            + ("; ".join(out) if out else "no preset converges on every run of a problem") + ".")


def generalisation_section(ctx: Context, cmp: Comparison) -> Section:
    """Every preset on held-out generated maps (or the user's Moving AI folder): tables, verdict, one figure."""
    name = cmp.experiments[0]
    title = "Generalisation: held-out maps"
    gate = ctx.gate(name, title, [name])
    if gate is not None:
        return gate
    every = _label(ctx.experiment(name))
    runs = without_controls(every)
    controls = every[~every["run_id"].isin(runs["run_id"])]  # shown beside the ranks, never ranked
    md = [f"## {title}", "",
          f"Experiment {name} ({seeds_text(runs)}; {ctx.command(name)}): the presets of "
          "\"Beyond the paper\", their settings fixed before this experiment ran, on maps that none of them was "
          "chosen on: generated mazes (corridor width 1 and 2), rooms with one-cell doors and random obstacles "
          "(10 % and 30 %), 32 x 32, map seeds 100 and up, five start-goal pairs per map drawn like Moving AI "
          "scenario buckets, 4 and 8 moves (with `maps.dir=DIR`: the user's own Moving AI files). Each problem "
          "(kind and moves) pools its maps and pairs; this is the held-out test of the variants.", ""]
    records = []
    for problem in sorted(runs["_problem"].unique()):
        lines, recs = problem_table(ctx, runs[runs["_problem"] == problem], problem, name,
                                    controls=controls[controls["_problem"] == problem])
        md += lines
        records += recs
    verdicts, ok = _held_out_lines(ctx, runs)
    md += ["### Verdict", "", *verdicts, "", _fewest(records), "",
           f"In short: the held-out target is {verdict(ok)}.", ""]
    points = pd.DataFrame({"problem": runs["_problem"], "preset": runs["preset"], "episodes": runs["episodes"],
                           "outcome": runs["outcome"]}).sort_values("problem", kind="stable")
    figs = {}
    if not points.empty:
        figs["generalisation.png"] = figures.beyond_episodes(
            points, presets_of(runs), GEO, "Held-out maps: episodes to convergence per kind and preset (log scale)")
        md += ["![Held-out maps: episodes to convergence per kind and preset](figures/generalisation.png)", ""]
    return Section(name, title, "\n".join(md), figures=figs,
                   tables={name: pd.DataFrame(records)}, status="ok" if ok is not None else "partial")
