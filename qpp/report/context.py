"""What every section reads and returns: the `Context` (the runs and the report's settings) and the `Section`.

A section is one function ``section(ctx) -> Section`` (one module of `qpp.report.sections` each): it takes
the runs frame (through the context, which also holds the store for series and artifacts, the bootstrap
settings and the experiment selection) and returns its markdown, its figures and its tables; an experiment
that is missing gives a section that says so and how to run it (`Context.gate`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from qpp.report import stats
from qpp.report.load import Store
from qpp.report.md import esc
from qpp.report.variants import OTHER, Selection

__all__ = ["Context", "Section"]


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
    """Every run of the store, normalised (`qpp.report.runs.normalize`), used or not."""
    selected: list[str] | None
    """Experiments asked for (None: every experiment in the store)."""
    store: Store | None
    """Series and artifacts (None when the report is built from a frame without a store)."""
    n_boot: int = 10000
    seed: int = 0
    selection: Selection | None = None
    """Which variant each experiment, preset and map uses (`qpp.report.variants.select`); None: not selected."""
    conf_dir: Path | None = None
    """The app's conf/ folder, given by the entry point (`build_report`'s `conf_dir`); None: not looked up."""
    baseline: str | None = None
    """report.baseline: the preset or variant label a comparison that names none compares with."""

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

    def command(self, name: str) -> str:
        """The command that runs experiment `name`, noting when the app's conf/ (`conf_dir`) has no config of it."""
        cmd = f"python -m pipelines.train -m experiment={name}"
        if self.conf_dir is not None and not (Path(self.conf_dir) / "experiment" / f"{name}.yaml").is_file():
            return f"`{cmd}` (conf/experiment/{name}.yaml does not exist yet)"
        return f"`{cmd}`"

    def unselected(self, key: str, title: str, experiments: Sequence[str]) -> Section | None:
        """The placeholder of a section none of whose `experiments` is selected (report.experiments), else None."""
        if self.selected is not None and not any(e in self.selected for e in experiments):
            return Section(key, title, f"## {title}\n\nNot in this report (report.experiments="
                           f"{esc(','.join(self.selected))}).\n", status="not selected")
        return None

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
            refusals = self.selection.refusals if self.selection is not None else {}
            line = next((refusals[k] for k in refusals if k[0] in experiments), None)
            if line is not None:  # every run refused as mixed: say why, not only how many
                return self.refused(key, title, line, heading)
            counts = present["excluded"].value_counts()
            what = ", ".join(f"{n} {esc(s)}" for s, n in counts.items())
            cmds = "; ".join(self.command(e) for e in experiments)
            return Section(key, title, f"{heading} {title}\n\n**No FINISHED runs** ({what}); run {cmds}\n",
                           status="no finished runs")
        return None
