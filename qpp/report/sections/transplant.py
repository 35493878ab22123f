"""Section "Transplant": each of the paper's improvements added alone to prioritized sweeping and to Dyna-Q
(experiment ``transplant``, members ``<base>+<switch>``, conf/ablation/transplant_*.yaml). Per map, each member's
effect against its base as a ratio of means with its bootstrap 95% interval, on episodes to convergence (converged
runs) and on all Q updates (every run), and the sign across the maps: does the improvement help the strongest
classical method (docs/fair-comparisons.md)?
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from qpp.report import stats
from qpp.report.compare.declare import Comparison
from qpp.report.compare.select import comparison_runs
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_ci, table
from qpp.report.runs import OUTCOME_CONVERGED, metric, total_updates
from qpp.tracking import schema

__all__ = ["BASES", "SWITCHES", "Effect", "effect", "sign", "signs_text", "transplant_section"]

BASES = ("prioritized_sweeping", "dynaq_classic")
"""The classical methods the improvements are added to (information class none)."""

SWITCHES = ("L", "B", "C+S", "T", "P", "PT", "E", "R", "D")
"""The improvements, in the paper's order; member ``<base>+<switch>``."""


@dataclass(frozen=True)
class Effect:
    """A variant against its reference on one map: the ratio of means and its bootstrap 95% interval."""

    ratio: float
    ci: tuple[float, float]
    n: tuple[int, int]
    """(the variant's values, the reference's values) the ratio is over."""


def updates_of(runs: pd.DataFrame) -> np.ndarray:
    """All Q updates of each run that logged q_updates: q_updates + planning_updates (0 when absent)."""
    return total_updates(runs).dropna().to_numpy(float)


def episodes_of(runs: pd.DataFrame) -> np.ndarray:
    """Episodes to convergence of the converged runs."""
    done = runs.loc[runs["outcome"] == OUTCOME_CONVERGED, "episodes"]
    return pd.to_numeric(done, errors="coerce").dropna().to_numpy(float)


def effect(ctx: Context, a: np.ndarray, b: np.ndarray, *labels: str) -> Effect:
    """mean(a) / mean(b) with its percentile-bootstrap 95% interval (`ctx`'s resamples, seeded by `labels`)."""
    ratio = float(np.mean(a) / np.mean(b)) if len(a) and len(b) and np.mean(b) else math.nan
    return Effect(ratio, stats.bootstrap_ratio_ci(a, b, ctx.n_boot, ctx.rng(*labels)), (len(a), len(b)))


def sign(e: Effect) -> str:
    """'−' when the whole interval is below 1 (fewer: the change helps), '+' above 1 (it costs), '0' when it holds
    1, '?' when there is no interval."""
    lo, hi = e.ci
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "?"
    return "−" if hi < 1 else "+" if lo > 1 else "0"


def signs_text(signs: list[str]) -> str:
    """The signs across maps and what they say: 'helps on all 3', 'costs on 2 of 3', 'mixed', 'no clear effect'."""
    n = len(signs)
    helps, costs = signs.count("−"), signs.count("+")
    word = ("helps on all" if helps == n else "costs on all" if costs == n else "mixed" if helps and costs else
            f"helps on {helps} of" if helps else f"costs on {costs} of" if costs else "no clear effect on")
    return f"{'/'.join(signs)}: {word}{'' if word == 'mixed' else f' {n}'}"


def _cell(e: Effect) -> str:
    return f"{fmt(e.ratio, 2)}x {fmt_ci(e.ci, 2)}" if math.isfinite(e.ratio) else "–"


def transplant_section(ctx: Context, cmp: Comparison) -> Section:
    """Per base and improvement, the ratio to the base per map on episodes and on Q updates, and the signs."""
    name = cmp.experiments[0]
    title = "Transplant: the paper's improvements added to the strongest classical methods"
    gate = ctx.gate(name, title, list(cmp.experiments))
    if gate is not None:
        return gate
    runs = comparison_runs(ctx.used, cmp, ctx.conf_dir)
    maps = sorted(runs["task"].unique())
    md = [f"## {title}", "",
          f"Experiment {esc(name)} ({', '.join(esc(m) for m in maps)}): each improvement added alone to "
          f"{' and to '.join(BASES)} (told nothing: information class none). Each cell is the member's mean over its "
          "base's on that map, with a bootstrap 95% interval (the two resampled independently): episodes to "
          "convergence over converged runs, Q updates (real and planning) over every run; below 1 the improvement "
          "saves. Sign per map: − the interval lies below 1 (helps), + above 1 (costs), 0 it holds 1.", ""]
    records, headline = [], []
    for base in BASES:
        mine = runs[runs["preset"].astype(str).str.startswith(base)]
        if mine.empty:
            md += [f"No runs of {esc(base)} or its members.", ""]
            continue
        header = ["member", *[f"{esc(m)}: {what}" for m in maps for what in ("episodes", "Q updates")],
                  "sign: episodes", "sign: Q updates"]
        rows, missing, helps = [], [], []
        for switch in SWITCHES:
            member = f"{base}+{switch}"
            part = mine[mine["preset"] == member]
            if part.empty:
                missing.append(member)
                continue
            cells, signs_e, signs_u = [], [], []
            for m in maps:
                ref, own = mine[(mine["preset"] == base) & (mine["task"] == m)], part[part["task"] == m]
                e = effect(ctx, episodes_of(own), episodes_of(ref), name, member, m, "episodes")
                u = effect(ctx, updates_of(own), updates_of(ref), name, member, m, "updates")
                cells += [_cell(e), _cell(u)]
                signs_e.append(sign(e))
                signs_u.append(sign(u))
                records.append({"base": base, "switch": switch, "member": member, "map": m,
                                "member_converged": int((own["outcome"] == OUTCOME_CONVERGED).sum()),
                                "member_runs": len(own),
                                "base_converged": int((ref["outcome"] == OUTCOME_CONVERGED).sum()),
                                "base_runs": len(ref),
                                "episodes_ratio": e.ratio, "episodes_ci_lo": e.ci[0], "episodes_ci_hi": e.ci[1],
                                "updates_ratio": u.ratio, "updates_ci_lo": u.ci[0], "updates_ci_hi": u.ci[1],
                                "episodes_sign": signs_e[-1], "updates_sign": signs_u[-1]})
            rows.append([esc(switch), *cells, signs_text(signs_e), signs_text(signs_u)])
            if signs_e and all(s == "−" for s in signs_e):
                helps.append(switch)
        md += [f"**{esc(base)}** (base: {len(mine[mine['preset'] == base])} runs):", "",
               table(header, rows, ["l", *["r"] * (2 * len(maps)), "l", "l"]), ""]
        if missing:
            md += ["Not run: " + ", ".join(esc(m) for m in missing) + ".", ""]
        found = ", ".join(esc(s) for s in helps) if helps else "none"
        md += [f"Improvements that save episodes for {esc(base)} on every map: {found}.", ""]
        headline.append(f"{esc(base)}: {found}")
    return Section(name, title, "\n".join(md), tables={name: pd.DataFrame(records)},
                   headline="Transplant (improvements that save episodes on every map): " + "; ".join(headline) + "."
                   if headline else "")
