"""The cost axes of a comparison per map family: each variant's mean episodes to convergence beside its mean
environment steps, all Q updates and train seconds (`cost_points`), the variants no other beats on both
episodes and updates within its information class (`pareto_front`), and the sentence that names the best method on each axis within each
information class (`best_text`): the Pareto figure's data and its caption (docs/comparisons.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from qpp.report.md import esc, fmt
from qpp.report.runs import OUTCOME_CONVERGED, metric, total_updates
from qpp.tracking import schema

__all__ = ["AXES", "best_text", "cost_points", "pareto_front"]

AXES = (("episodes", "episodes"), (schema.ENV_STEPS, "environment steps"), ("updates", "Q updates"),
        (schema.TRAIN_SECONDS, "train seconds"))
"""(column of `cost_points`, its name in the text): the axes a method can be best on (lower is better)."""


def _mean(values: pd.Series) -> float:
    values = pd.to_numeric(values, errors="coerce").dropna()
    return float(values.mean()) if len(values) else math.nan


def cost_points(runs: pd.DataFrame, information: Mapping[str, str],
                controls: Mapping[str, pd.DataFrame] | None = None) -> pd.DataFrame:
    """One row per label of `runs` (columns label, outcome, episodes and the metrics) and per control: mean
    episodes over its converged runs, mean env steps, all Q updates (q_updates + planning_updates) and train
    seconds over every run that logged them, its information class (`information`: label -> class) and whether
    it is a control."""
    rows = []
    parts = [(str(label), part, False) for label, part in runs.groupby("label", sort=True)]
    parts += [(str(name), part, True) for name, part in (controls or {}).items() if len(part)]
    for label, part, control in parts:
        done = part[part["outcome"] == OUTCOME_CONVERGED]
        rows.append({"label": label, "information": information.get(label, ""), "control": control,
                     "runs": len(part), OUTCOME_CONVERGED: len(done), "episodes": _mean(done["episodes"]),
                     schema.ENV_STEPS: _mean(metric(part, schema.ENV_STEPS)),
                     "updates": _mean(total_updates(part)),
                     schema.TRAIN_SECONDS: _mean(metric(part, schema.TRAIN_SECONDS))})
    return pd.DataFrame(rows, columns=["label", "information", "control", "runs", OUTCOME_CONVERGED,
                                       *[a for a, _ in AXES]])


def pareto_front(points: pd.DataFrame) -> dict[str, list[str]]:
    """Per information class, the labels of its methods (controls left out) that no other method of the class
    beats on both episodes and updates (at most as many of each and fewer of one), by increasing updates: fronts
    within a class, never across."""
    methods = points[~points["control"].astype(bool)].dropna(subset=["episodes", "updates"])
    out = {}
    for cls, mine in methods.groupby(methods["information"].astype(str), sort=True):
        e, u = mine["episodes"].to_numpy(float), mine["updates"].to_numpy(float)
        keep = [i for i in range(len(mine)) if not np.any((e <= e[i]) & (u <= u[i]) & ((e < e[i]) | (u < u[i])))]
        out[str(cls)] = [str(x) for x in mine.iloc[keep].sort_values(["updates", "episodes", "label"])["label"]]
    return out


def best_text(points: pd.DataFrame) -> str:
    """Which method is best (lowest mean) on each axis, within each information class (never across); controls
    are not methods and are left out."""
    methods = points[~points["control"].astype(bool)]
    classes = sorted(set(methods["information"].astype(str)))
    parts = []
    for column, name in AXES:
        per = []
        for cls in classes:
            mine = methods[(methods["information"].astype(str) == cls)].dropna(subset=[column])
            if mine.empty:
                continue
            best = mine.sort_values([column, "label"]).iloc[0]
            digits = 3 if column == schema.TRAIN_SECONDS else 1 if column == "episodes" else 0
            who = f"{esc(best['label'])} ({fmt(float(best[column]), digits)})"
            per.append(f"{esc(cls)}: {who}" if len(classes) > 1 or cls else who)
        if per:
            parts.append(f"fewest {name}: " + ", ".join(per))
    return "; ".join(parts)
