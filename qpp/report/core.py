"""What every section shares: the `Context` it reads, the `Section` it returns, per-variant statistics.

A section is one function ``section(ctx) -> Section``: it takes the runs frame (through the context, which
also holds the store for series and artifacts, the bootstrap settings and the experiment selection) and
returns its markdown, its figures and its tables; an experiment that is missing gives a section that says
so and how to run it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from qpp.report import stats
from qpp.report.load import Store, metric
from qpp.report.md import esc, fmt, fmt_ci, fmt_int, table
from qpp.report.variants import OTHER, Selection, differing_keys

__all__ = ["CONF_DIR", "Context", "Section", "VariantStats", "converged_text", "differing_text", "others_lines",
           "representative_run", "variant_stats"]

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
"""The project's conf/ folder (to tell whether an experiment config exists, and for the maps of Figure 1)."""


@dataclass
class Section:
    """One part of the report."""

    key: str
    title: str
    markdown: str
    figures: dict[str, Any] = field(default_factory=dict)
    """File name (in figures/) -> matplotlib Figure."""
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    """File stem (in tables/, as CSV) -> the section's numbers at full precision."""
    status: str = "ok"
    """'ok', 'partial', 'not run', 'no finished runs', 'refused' (its runs mix configs) or 'not selected'."""
    refusal: str | None = None
    """Why the section refused its runs (status 'refused'): one line."""
    headline: str | None = None
    """One line for the report's headline (the paper tables)."""


@dataclass
class Context:
    """The runs and settings every section reads."""

    runs: pd.DataFrame
    """Every run of the store, normalised (`qpp.report.load.normalize`), used or not."""
    selected: list[str] | None
    """Experiments asked for (None: every experiment in the store)."""
    store: Store | None
    """Series and artifacts (None when the report is built from a frame without a store)."""
    n_boot: int = 10000
    seed: int = 0
    selection: Selection | None = None
    """Which variant each experiment, preset and map uses (`qpp.report.variants.select`); None: not selected."""

    @property
    def used(self) -> pd.DataFrame:
        """The runs the report uses: FINISHED, not superseded, of the selected experiments."""
        used = self.runs[self.runs["used"]]
        if self.selected is not None:
            used = used[used["experiment"].isin(self.selected)]
        return used

    def experiment(self, name: str) -> pd.DataFrame:
        """Used runs of experiment `name` (possibly empty)."""
        used = self.used
        return used[used["experiment"] == name]

    def others(self, name: str, presets: Sequence[str] | None = None) -> pd.DataFrame:
        """FINISHED runs of experiment `name` (of `presets`) left out as another variant than the one used."""
        runs = self.runs[(self.runs["experiment"] == name) & (self.runs["excluded"] == OTHER)]
        return runs if presets is None else runs[runs["preset"].isin(presets)]

    def refusal(self, name: str, presets: Sequence[str]) -> str | None:
        """The refusal line of the first of `presets` whose runs in experiment `name` mix configs, else None."""
        refusals = self.selection.refusals if self.selection is not None else {}
        return next((refusals[(name, p)] for p in presets if (name, p) in refusals), None)

    def refused(self, key: str, title: str, line: str, heading: str = "##") -> Section:
        """The section of a table whose runs mix configs: one line, no numbers."""
        return Section(key, title, f"{heading} {title}\n\n**Refused:** {esc(line)}.\n", status="refused",
                       refusal=f"{title}: {line}")

    def rng(self, *labels: Any) -> np.random.Generator:
        return stats.rng(self.seed, *[str(x) for x in labels])

    @staticmethod
    def command(name: str) -> str:
        """The command that runs experiment `name`, noting when its config does not exist yet."""
        cmd = f"python -m pipelines.train -m experiment={name}"
        if not (CONF_DIR / "experiment" / f"{name}.yaml").is_file():
            cmd = f"`{cmd}` (conf/experiment/{name}.yaml does not exist yet)"
            return cmd
        return f"`{cmd}`"

    def gate(self, key: str, title: str, experiments: Sequence[str], heading: str = "##") -> Section | None:
        """A placeholder section when none of `experiments` can be reported, else None."""
        if self.selected is not None and not any(e in self.selected for e in experiments):
            return Section(key, title, f"{heading} {title}\n\nNot in this report (report.experiments="
                           f"{esc(','.join(self.selected))}).\n", status="not selected")
        present = self.runs[self.runs["experiment"].isin(experiments)]
        if present.empty:
            cmds = "; ".join(self.command(e) for e in experiments)
            return Section(key, title, f"{heading} {title}\n\n**Not run:** {cmds}\n", status="not run")
        if not present["used"].any():
            counts = present["excluded"].value_counts()
            what = ", ".join(f"{n} {esc(s)}" for s, n in counts.items())
            cmds = "; ".join(self.command(e) for e in experiments)
            return Section(key, title, f"{heading} {title}\n\n**No FINISHED runs** ({what}); run {cmds}\n",
                           status="no finished runs")
        return None


def _mean_known(values: pd.Series) -> tuple[float, int]:
    v = values.dropna()
    return (float(v.mean()) if len(v) else math.nan, int(len(v)))


@dataclass
class VariantStats:
    """Episodes to convergence and the run-quality metrics of one variant's runs."""

    preset: str
    runs: pd.DataFrame
    summary: stats.Summary
    values: np.ndarray
    """Episodes to convergence of the converged runs."""
    censor_at: list[float]
    """The caps (max_episodes) of the censored runs, distinct values."""
    optimal: tuple[int, int]
    """(runs whose final greedy path is optimal, runs with the metric)."""
    over_optimal: tuple[float, int]
    """(mean path length over optimal length, runs where it is defined: greedy path reaches the goal)."""
    train_seconds: tuple[float, int]
    env_steps: tuple[float, int]
    planning_updates: tuple[float, int]
    missing: list[str]
    """Summary metrics that some of these runs do not have at all (an older schema)."""

    @property
    def n(self) -> int:
        return self.summary.n


def variant_stats(ctx: Context, runs: pd.DataFrame, preset: str, label: str,
                  prefix: str = "") -> VariantStats:
    """Statistics of `runs` (one variant); `prefix` 'source/' reads the first phase of a transfer run."""
    runs = runs.copy()
    if prefix:
        conv = metric(runs, prefix + "converged")
        e = metric(runs, prefix + "episodes_to_convergence")
        converged = ((conv == 1) & e.notna()) | (conv.isna() & e.notna())
        runs["outcome"] = np.where(converged, "converged", np.where(conv == 0, "censored", "unknown"))
        runs["episodes"] = e.where(converged)
        cap = runs["censor_at"].where(runs["censor_at"].notna(), metric(runs, prefix + "n_episodes"))
        runs["censor_at"] = cap.where(runs["outcome"] == "censored")
    values = runs.loc[runs["outcome"] == "converged", "episodes"].to_numpy(float)
    censored = int((runs["outcome"] == "censored").sum())
    unknown = int((runs["outcome"] == "unknown").sum())
    summary = stats.summarize(values, censored, unknown, ctx.n_boot, ctx.rng(label, preset, prefix, "mean"))
    caps = sorted(set(pd.to_numeric(runs["censor_at"], errors="coerce").dropna().tolist()))
    missing = []
    for name in ("converged", "path_optimal", "path_over_optimal", "train_seconds", "env_steps"):
        if f"metrics.{prefix}{name}" not in runs.columns:
            missing.append(prefix + name)
    opt = metric(runs, prefix + "path_optimal")
    return VariantStats(
        preset=preset, runs=runs, summary=summary, values=values, censor_at=caps,
        optimal=(int((opt == 1).sum()), int(opt.notna().sum())),
        over_optimal=_mean_known(metric(runs, prefix + "path_over_optimal")),
        train_seconds=_mean_known(metric(runs, prefix + "train_seconds")),
        env_steps=_mean_known(metric(runs, prefix + "env_steps")),
        planning_updates=_mean_known(metric(runs, prefix + "planning_updates")),
        missing=missing,
    )


def converged_text(v: VariantStats) -> str:
    """E.g. "48/50 converged; 2 censored at 2000" (and runs without convergence metrics)."""
    s = v.summary
    text = f"{s.converged}/{s.n} converged"
    if s.censored:
        caps = ", ".join(fmt_int(c) for c in v.censor_at) or "?"
        text += f"; {s.censored} censored at {caps}"
    if s.unknown:
        text += f"; {s.unknown} without convergence metrics"
    return text


def known_text(value: tuple[Any, int], n: int, digits: int = 2, what: str = "") -> str:
    """A mean over the runs that have it, with "(k of n runs)" when some do not."""
    mean, k = value
    text = fmt(mean, digits)
    if k < n:
        text += f" ({k} of {n} runs{what})"
    return text


def optimal_text(v: VariantStats) -> str:
    k, known = v.optimal
    if known == 0:
        return "not logged"
    text = f"{k}/{known}"
    if known < v.n:
        text += f" ({v.n - known} not logged)"
    return text


def representative_run(runs: pd.DataFrame) -> str | None:
    """The median run: runs ranked by episodes to convergence (censored last, then by seed); the middle one."""
    if runs.empty:
        return None
    order = runs.assign(_c=(runs["outcome"] != "converged").astype(int),
                        _e=runs["episodes"].fillna(np.inf),
                        _s=pd.to_numeric(runs["seed"], errors="coerce").fillna(np.inf))
    order = order.sort_values(["_c", "_e", "_s"])
    return str(order["run_id"].iloc[(len(order) - 1) // 2])


def stats_cells(v: VariantStats) -> list[str]:
    """Mean, SD, max, min of the converged runs (the paper's columns)."""
    s = v.summary
    return [fmt(s.mean), fmt(s.sd), fmt_int(s.max), fmt_int(s.min)]


def seeds_text(runs: pd.DataFrame) -> str:
    """E.g. "seeds 0-49" or "seeds 0, 3, 7"."""
    seeds = sorted(int(s) for s in pd.to_numeric(runs["seed"], errors="coerce").dropna().unique())
    if not seeds:
        return "seeds unknown"
    if seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return "seeds " + ", ".join(map(str, seeds[:12])) + (", ..." if len(seeds) > 12 else "")


def ci_text(v: VariantStats) -> str:
    return fmt_ci(v.summary.ci)


def differing_text(runs: pd.DataFrame) -> str:
    """The line listing every config key whose values differ among the runs a section used."""
    keys = differing_keys(runs)
    if not keys:
        return "Config keys whose values differ among the runs used: none."
    return "Config keys whose values differ among the runs used: " + "; ".join(esc(k) for k in keys) + "."


def others_lines(ctx: Context, name: str, presets: Sequence[str] | None = None, what: str = "the table") -> list[str]:
    """A table of the other variants of experiment `name` (runs left out of `what`), or nothing."""
    others = ctx.others(name, presets)
    if others.empty:
        return []
    rows = []
    for label, part in others.groupby("variant_label", sort=True):
        v = variant_stats(ctx, part, str(part["preset"].iloc[0]), f"{name} other {label}")
        rows.append([esc(label), str(v.n), converged_text(v), fmt(v.summary.mean), fmt(v.summary.sd), seeds_text(part)])
    return [f"Other variants in experiment {esc(name)}, kept apart from {what} (another config than the one "
            "used; named by the keys that differ):", "",
            table(["variant", "runs", "converged", "mean", "SD", "seeds"], rows, ["l", "r", "l", "r", "r", "l"]), ""]
