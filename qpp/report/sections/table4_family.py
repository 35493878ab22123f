"""Section "Table 4 over a family of env2": the experiment ``table4_family`` repeats Table 4 on env1 with two
cells changed (``map=env1_perturbed map.perturb.seed=K``); the distribution of the ratio dyna_q / q, and on how
many maps the direction and the size reproduce.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from qpp.report import figures, stats
from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_ci, fmt_p, table
from qpp.paper import PAPER_TABLES
from qpp.report.runs import param, tag_column
from qpp.report.summary import ratio, variant_stats
from qpp.tracking import schema

__all__ = ["FLOOR_EPISODES", "family_conclusion", "table4_family_section"]

FLOOR_EPISODES = 25.0
"""Phase-2 means at or below this many episodes (both presets) are read as re-convergence at the floor: a
transferred Q table whose greedy path needs little or no change converges in a few episodes whatever the method,
so a ratio of two such means says how close to the floor each lands, not which learns faster."""

PERTURB_SEED = "map.perturb.seed"
BLOCKS_ROUTE = ("map.perturb.blocks_route", "map.blocks_route")
"""Params that tell whether a perturbation blocks env1's optimal route (the first one present is used)."""


def _blocks(runs: pd.DataFrame) -> pd.Series:
    for key in BLOCKS_ROUTE:
        values = param(runs, key)
        if values.notna().any():
            return values.astype(str).str.lower().map({"true": "blocks env1's route", "false": "keeps env1's route"})
    tagged = runs.get(tag_column(schema.BLOCKS_ROUTE))
    if tagged is not None:
        return tagged.astype(str).str.lower().map({"true": "blocks env1's route", "false": "keeps env1's route"})
    return pd.Series("unknown", index=runs.index)


def _span(values: pd.Series) -> str:
    values = values.dropna()
    return f"{fmt(float(values.min()))}-{fmt(float(values.max()))}" if len(values) else "–"


def family_conclusion(frame: pd.DataFrame, paper_ratio: float, floor: float = FLOOR_EPISODES) -> str:
    """What the family does and does not support (columns q_mean, dyna_q_mean, ratio, ci_lo, ci_hi, direction,
    size): which perturbations re-converge at the floor (both means <= `floor`), where the paper's size is met,
    and the sizes the others show."""
    at_floor = (frame["q_mean"] <= floor) & (frame["dyna_q_mean"] <= floor)
    low, high = frame[at_floor], frame[~at_floor]
    size_low, size_high = int(low["size"].sum()), int(high["size"].sum())
    text = [f"**Conclusion:** on {len(low)} of {len(frame)} perturbations both methods re-converge at the floor "
            f"(phase-2 means of at most {floor:g} episodes: q {_span(low['q_mean'])}, dyna_q "
            f"{_span(low['dyna_q_mean'])}), because the transferred greedy path needs little or no change; their "
            f"ratios ({_span(low['ratio'])}x) are ratios of a few episodes, whose 95% intervals are wide, and the "
            f"paper's {paper_ratio:.2f}x lies inside {size_low} of those {len(low)} intervals. A ratio at the floor "
            "measures how close to 1 episode each method lands, not how fast it re-learns, so these maps cannot "
            "tell the paper's size apart from ours."]
    if len(high):
        text.append(f"On the other {len(high)} (q {_span(high['q_mean'])} episodes, dyna_q "
                    f"{_span(high['dyna_q_mean'])}), dyna_q re-learns faster on {int(high['direction'].sum())} "
                    f"(ratio {_span(high['ratio'])}x), and the paper's {paper_ratio:.2f}x lies inside "
                    f"{size_high} of {len(high)} intervals.")
    n_dir = int(high["direction"].sum())
    if len(high):
        supported = (f"The data support the direction where re-learning is needed (dyna_q fewer episodes, p < 0.05, "
                     f"on {n_dir} of {len(high)} perturbations above the floor)")
    else:
        supported = "No perturbation needs re-learning above the floor, so the data support no direction"
    where = ("met only at the floor, where a ratio of re-convergences of a few episodes carries no size"
             if size_low and not size_high else "not met on any perturbation" if not size_low and not size_high
             else "met both at the floor and above it, so it does not single out one kind of change")
    text.append(f"{supported}; they do not support any reading of what the paper's env2 changed (for instance "
                f"that it left the learned route open): the paper's size is {where}.")
    return " ".join(text)


def table4_family_section(ctx: Context, cmp: Comparison) -> Section:
    """Table 4's ratio dyna_q / q over 20 seeded two-cell changes of env1: median, IQR, how many reproduce."""
    name = cmp.experiments[0]
    title = "Table 4 over a family of env2"
    gate = ctx.gate(name, title, [name])
    if gate is not None:
        return gate
    spec = PAPER_TABLES["table4"]
    runs = ctx.experiment(name).copy()
    runs["_k"] = pd.to_numeric(param(runs, PERTURB_SEED), errors="coerce")
    runs["_blocks"] = _blocks(runs)
    records = []
    for k, part in runs.dropna(subset=["_k"]).groupby("_k"):
        per = {p: variant_stats(ctx, part[part["preset"] == p], p, f"{name}/{k}") for p in spec.presets}
        imp, base = per[spec.improved], per[spec.baseline]
        r = ratio(imp, base)
        ci = stats.bootstrap_ratio_ci(imp.values, base.values, ctx.n_boot, ctx.rng(name, k))
        _, p = stats.mann_whitney(imp.values, base.values)
        records.append({"perturbation": int(k), "blocks": part["_blocks"].iloc[0], "q_mean": base.summary.mean,
                        "dyna_q_mean": imp.summary.mean, "q_converged": f"{base.summary.converged}/{base.n}",
                        "dyna_q_converged": f"{imp.summary.converged}/{imp.n}", "ratio": r, "ci_lo": ci[0],
                        "ci_hi": ci[1], "p": p,
                        "direction": bool(math.isfinite(r) and r < 1 and p < 0.05),
                        "size": bool(ci[0] <= spec.paper_ratio <= ci[1])})
    frame = pd.DataFrame(records)
    md = [f"## {title}", ""]
    if frame.empty:
        md += [f"Experiment {name} has no runs with `{PERTURB_SEED}`.", ""]
        return Section(name, title, "\n".join(md), status="partial")
    rows = [[str(r.perturbation), esc(r.blocks), r.q_converged, fmt(r.q_mean), r.dyna_q_converged, fmt(r.dyna_q_mean),
             f"{fmt(r.ratio)}x", fmt_ci((r.ci_lo, r.ci_hi)), fmt_p(r.p), "yes" if r.direction else "no",
             "yes" if r.size else "no"] for r in frame.itertuples()]
    summary_rows = []
    for label, part in [("all", frame), *list(frame.groupby("blocks"))]:
        ratios = part["ratio"].dropna()
        q1, med, q3 = (np.percentile(ratios, [25, 50, 75]) if len(ratios) else (math.nan,) * 3)
        summary_rows.append([esc(label), str(len(part)), f"{fmt(med)}x", f"[{fmt(q1)}, {fmt(q3)}]",
                             f"{int(part['direction'].sum())}/{len(part)}", f"{int(part['size'].sum())}/{len(part)}"])
    md += [f"Experiment {name}: Table 4 (train on env1 to convergence, keep Q, train on the changed map; "
           f"{esc(spec.improved)} vs {esc(spec.baseline)}, episodes of phase 2) on {frame['perturbation'].nunique()} "
           "maps made from env1 by changing two cells at random (seeded; the start must still reach the goal and "
           "the optimal path must change: `map=env1_perturbed map.perturb.seed=K map.perturb.cells=2`). Our "
           "single env2 cannot carry a verdict; this family shows how much Table 4 depends on the guess.", "",
           table(["changes", "perturbations", "median ratio", "IQR", "direction reproduces (ratio < 1, p < 0.05)",
                  f"paper's {spec.paper_ratio:.2f}x inside the 95% CI"], summary_rows, ["l", "r", "r", "r", "r", "r"]),
           "",
           table(["K", "change", "q converged", "q mean", "dyna_q converged", "dyna_q mean", "ratio", "95% CI", "p",
                  "direction", "size"], rows, ["r", "l", "r", "r", "r", "r", "r", "r", "r", "l", "l"]), ""]
    figs = {"table4_family.png": figures.ratio_family(frame, spec.paper_ratio,
                                                      f"Table 4 over {len(frame)} perturbations of env1: "
                                                      f"{spec.improved} / {spec.baseline}")}
    md += ["![Table 4 over a family of env2](figures/table4_family.png)", "",
           "Each point is one perturbation's ratio of means with its bootstrap 95% interval; the dashed line is the "
           f"paper's {spec.paper_ratio:.2f}x; colour: whether the change blocks env1's optimal route.", ""]
    md += [family_conclusion(frame, spec.paper_ratio), ""]
    ratios = frame["ratio"].dropna()
    headline = (f"Table 4 over {len(frame)} env2 made from env1 by changing two cells ({esc(spec.improved)} vs "
                f"{esc(spec.baseline)}): median ratio {fmt(float(ratios.median()) if len(ratios) else math.nan)}x "
                f"(paper {spec.paper_ratio:.2f}x); direction reproduces on {int(frame['direction'].sum())}/{len(frame)}, "
                f"the paper's size inside the 95% CI on {int(frame['size'].sum())}/{len(frame)}.")
    return Section(name, title, "\n".join(md), figures=figs, tables={"table4_family": frame},
                   headline=headline)

