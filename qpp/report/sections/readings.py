"""Section "Readings": the experiment ``readings`` runs the presets of Tables 1-3 under each alternative reading
of docs/readings.md §8, one at a time (`conf/reading/`); a run's reading is read off its params (`READING_SWITCHES`). Each
table's ratio of means under every reading, and which reading brings it closest to the paper's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from qpp.report import stats
from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, fmt_ci, table
from qpp.paper import PAPER_TABLES, TableSpec
from qpp.report.runs import param
from qpp.report.summary import CRITERIA, VariantStats, ratio, table_runs, variant_stats, with_criterion

__all__ = ["READING_SWITCHES", "ReadingSwitch", "readings_section", "run_reading"]

READINGS = "readings"


@dataclass(frozen=True)
class ReadingSwitch:
    """One alternative reading of docs/readings.md §8: the params that mark its runs, and what must be on for it to act."""

    key: str
    label: str
    params: tuple[tuple[str, str], ...]
    """(param, value) pairs of the alternative; the default reading is every other value."""
    acts_when: tuple[str, str]
    """(param, value): the reading can change a preset's runs only when this holds."""


READING_SWITCHES: tuple[ReadingSwitch, ...] = (
    ReadingSwitch("mid_inverse", "E between n_min and n_max: epsilon follows initial / episode (`epsilon.mid=inverse`)",
                  (("algorithm.epsilon.mid", "inverse"),), ("algorithm.epsilon.schedule", "pathnum")),
    ReadingSwitch("count_episodes", "E's n counts goal-reaching episodes with a start-goal chain "
                  "(`epsilon.count=episodes`)",
                  (("algorithm.epsilon.count", "episodes"),), ("algorithm.epsilon.schedule", "pathnum")),
    ReadingSwitch("apf_successor", "P per successor, not per state (`apf.per=successor`)",
                  (("algorithm.apf.per", "successor"),), ("algorithm.apf.enabled", "true")),
    ReadingSwitch("gamma_unclipped", "R's gamma not clipped to [0, 1] (`distance_reward.gamma_clip=false`)",
                  (("algorithm.distance_reward.gamma_clip", "false"),), ("algorithm.distance_reward.enabled", "true")),
    ReadingSwitch("dyna_1x5", "D with 1 rollout of depth 5 (`dyna2.rollouts=1 dyna2.depth=5`)",
                  (("algorithm.dyna2.rollouts", "1"), ("algorithm.dyna2.depth", "5")),
                  ("algorithm.dyna2.enabled", "true")),
    ReadingSwitch("dyna_5x20", "D with 5 rollouts of depth 20 (`dyna2.rollouts=5 dyna2.depth=20`)",
                  (("algorithm.dyna2.rollouts", "5"), ("algorithm.dyna2.depth", "20")),
                  ("algorithm.dyna2.enabled", "true")),
)
"""The config readings of docs/readings.md §8 that `conf/reading/` sets (the criterion reading needs no runs of its own)."""

READING_TABLES = ("table1", "table2", "table3")


def _is(runs: pd.DataFrame, key: str, value: str) -> pd.Series:
    return param(runs, key).astype(str).str.lower() == value.lower()


def run_reading(runs: pd.DataFrame) -> pd.Series:
    """The reading key of each run ('default' when it matches none, 'ambiguous' when several)."""
    hits = pd.DataFrame({r.key: np.logical_and.reduce([_is(runs, k, v) for k, v in r.params])
                         for r in READING_SWITCHES}, index=runs.index)
    count = hits.sum(axis=1)
    first = hits.idxmax(axis=1) if len(hits.columns) else pd.Series("default", index=runs.index)
    return pd.Series(np.where(count == 0, "default", np.where(count == 1, first, "ambiguous")), index=runs.index)


def _acts(runs: pd.DataFrame, reading: ReadingSwitch) -> bool:
    return bool(len(runs)) and bool(_is(runs, *reading.acts_when).all())


def readings_section(ctx: Context, cmp: Comparison) -> Section:
    """Per reading of docs/readings.md §8, the ratio of each of Tables 1-3 under it, and which reading is closest to the paper."""
    name = cmp.experiments[0]
    papers = tuple(cmp.option("papers", READING_TABLES))
    title = "Readings: every ambiguous formula as a sensitivity"
    gate = ctx.gate(name, title, [name])
    if gate is not None:
        return gate
    alt = ctx.experiment(name).copy()
    alt["_reading"] = run_reading(alt)
    notes = []
    odd = alt[~alt["_reading"].isin([r.key for r in READING_SWITCHES])]
    if len(odd):
        notes.append(f"{len(odd)} runs of experiment {name} match no single reading and are left out.")
    specs = [PAPER_TABLES[k] for k in papers]
    defaults = {s.key: table_runs(ctx, s) for s in specs}
    header = ["reading", *[f"T{s.number} {esc(s.improved)} / {esc(s.baseline)} (paper {s.paper_ratio:.2f}x)"
                           for s in specs]]
    rows, records = [], []
    closeness: dict[str, list[tuple[float, str, float]]] = {s.key: [] for s in specs}

    def ratio_cell(spec: TableSpec, imp: VariantStats, base: VariantStats, label: str, acted: bool) -> str:
        r = ratio(imp, base)
        if not math.isfinite(r):
            return "–"
        ci = stats.bootstrap_ratio_ci(imp.values, base.values, ctx.n_boot, ctx.rng(name, spec.key, label))
        closeness[spec.key].append((abs(math.log(r / spec.paper_ratio)), label, r))
        records.append({"reading": label, "table": spec.number, "ratio": r, "ci_lo": ci[0], "ci_hi": ci[1],
                        "paper_ratio": spec.paper_ratio, "improved_mean": imp.summary.mean,
                        "baseline_mean": base.summary.mean, "acts": acted})
        inside = ci[0] <= spec.paper_ratio <= ci[1]
        return f"{fmt(r)}x {fmt_ci(ci)}" + (" ✓" if inside else "") + ("" if acted else " (n/a)")

    # the default reading under each criterion (the criterion is a reading too, docs/readings.md §8)
    for c in CRITERIA:
        cells = []
        for spec in specs:
            runs = with_criterion(defaults[spec.key], c)
            per = {p: variant_stats(ctx, runs[runs["preset"] == p], p, f"{name}/{c}") for p in spec.presets}
            label = "default" if c == "length" else f"criterion {c}"
            cells.append(ratio_cell(spec, per[spec.improved], per[spec.baseline], label, True))
        rows.append([("qpp's readings (criterion length)" if c == "length" else f"criterion `{c}`"), *cells])
    for reading in READING_SWITCHES:
        cells = []
        mine = alt[alt["_reading"] == reading.key]
        if mine.empty:
            rows.append([reading.label, *["not run"] * len(specs)])
            continue
        for spec in specs:
            per, acted = {}, False
            for p in spec.presets:
                own = mine[(mine["preset"] == p) & (mine["map"] == spec.map)]
                if _acts(own, reading):
                    acted = True
                    src = own
                else:  # the reading cannot change this preset: its default runs stand
                    src = defaults[spec.key][defaults[spec.key]["preset"] == p]
                per[p] = variant_stats(ctx, with_criterion(src, "length"), p, f"{name}/{reading.key}/{spec.key}")
            cells.append(ratio_cell(spec, per[spec.improved], per[spec.baseline], reading.key, acted)
                         if acted else "n/a (no preset of the table uses it)")
        rows.append([reading.label, *cells])
    md = [f"## {title}", "",
          f"Experiment {name} runs the improved presets of Tables 1-3 on env1 under each alternative reading of "
          "docs/readings.md §8, one at a time (`conf/reading/`); the baseline q is untouched by every reading, so its runs of "
          "each table stand. Each cell is the table's ratio of means (improved / baseline, criterion length "
          "unless the row says otherwise) with its bootstrap 95% interval; ✓: the paper's ratio lies inside it; "
          "(n/a): the reading changes no preset of that table. Criterion rows re-score the tables' own runs.", "",
          table(header, rows, ["l"] + ["r"] * len(specs)), ""]
    verdicts = []
    for spec in specs:
        found = sorted(closeness[spec.key])
        if not found:
            continue
        _, best, r = found[0]
        default = next((x for x in found if x[1] == "default"), None)
        text = (f"Table {spec.number} (paper {spec.paper_ratio:.2f}x): closest under **{esc(best)}** ({fmt(r)}x)")
        if default is not None and best != "default":
            text += f"; qpp's readings give {fmt(default[2])}x"
        verdicts.append(text + ".")
    if verdicts:
        md += ["Which reading the paper's own numbers favour (the ratio nearest the paper's, in log terms): "
               + " ".join(verdicts) + " Defaults stay qpp's; a reading that moves a ratio toward the paper's is "
               "evidence about the paper's implementation, not proof.", ""]
    if notes:
        md += ["Notes: " + " ".join(notes), ""]
    return Section(name, title, "\n".join(md), tables={"readings": pd.DataFrame(records)})

