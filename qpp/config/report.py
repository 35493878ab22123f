"""The report stage's schema (`ReportAppConfig`, composed by conf/report.yaml): the report's settings and its
comparisons, each one a declaration of conf/report/comparisons/ (docs/comparisons.md).

A comparison is data: which experiments, which of their runs (filters on the preset, the variant label, the
map and the map family), the baseline, the columns and figures, how runs are grouped, and optionally a
renderer of `qpp.report.sections` that draws it its own way. The report runs every declared comparison in
the order conf/report.yaml lists them, then a default comparison (`ComparisonConfig()` on the experiment) for
every experiment of the store that no declaration names.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from qpp.config.schema import TrackingConfig
from qpp.tracking import schema

__all__ = ["COLUMNS", "FIGURE_KINDS", "GROUPS", "ComparisonConfig", "ControlConfig", "ReportAppConfig", "ReportConfig",
           "RunsFilter"]

COLUMNS = ("runs", schema.CONVERGED, "mean", "sd", "median", "ci", "optimal", schema.PATH_OVER_OPTIMAL,
           schema.ENV_STEPS, "updates", schema.TRAIN_SECONDS, "information", "ratio", "ratio_ci", "p", "p_improvement")
"""The per-variant table's columns, in their order (`qpp.report.compare.columns` defines each)."""

FIGURE_KINDS = ("episodes", "curves", "pareto")
"""The engine's figures: per-run strip and box of episodes to convergence; steps per episode; per map family,
mean episodes against mean Q updates (log-log, information classes marked)."""

GROUPS = ("map", "map_family", "across")
"""Groupings of a comparison's tables: per map, per map family (runs tagged qpp.map_family), across maps."""


@dataclass
class RunsFilter:
    """Which runs of the comparison's experiments it reads (every list: null keeps all)."""

    preset: Optional[list[str]] = None
    """Presets (tag qpp.preset) to keep."""
    variant: Optional[list[str]] = None
    """Variant labels (tag qpp.variant_label, e.g. q[alpha=0.25]) to keep."""
    map: Optional[list[str]] = None
    """Maps (tag qpp.map) to keep."""
    map_family: Optional[list[str]] = None
    """Map families (tag qpp.map_family) to keep."""


@dataclass
class ControlConfig:
    """A control: runs shown beside the compared variants (marked as controls), from any experiment."""

    variant: str = ""
    """Preset or variant label of the control's runs."""
    experiment: Optional[str] = None
    """Experiment the control's runs come from; null: the comparison's own experiments."""
    label: Optional[str] = None
    """Its row label; null: 'control: <variant>'."""


@dataclass
class ComparisonConfig:
    """One comparison of conf/report/comparisons/ (docs/comparisons.md)."""

    title: Optional[str] = None
    """The section's heading; null: 'Experiment <name>'."""
    experiments: list[str] = field(default_factory=list)
    """Experiments (MLflow experiment names) whose runs it compares; empty: the declaration's own name."""
    runs: RunsFilter = field(default_factory=RunsFilter)
    """Which of their runs."""
    baseline: Optional[str] = None
    """Preset or variant label every variant is compared with; null: report.baseline."""
    metric: str = "episodes"
    """What is compared: episodes to convergence (lower is better)."""
    criterion: Optional[str] = None
    """Convergence criterion to score the runs by (length, identical, optimal); null: each run's own."""
    group: list[str] = field(default_factory=lambda: list(GROUPS))
    """Groupings, of GROUPS: a table per map, per map family (where runs carry one), across maps (with 2 or more)."""
    columns: list[str] = field(default_factory=lambda: list(COLUMNS))
    """The per-variant table's columns, of COLUMNS (more may be registered in qpp.report.compare.columns)."""
    figures: list[str] = field(default_factory=lambda: list(FIGURE_KINDS))
    """The engine's figures to draw, of FIGURE_KINDS (more may be registered in qpp.report.compare.figures)."""
    controls: list[ControlConfig] = field(default_factory=list)
    """Controls shown beside the variants (each its own row, marked)."""
    renderer: Optional[str] = None
    """A renderer of qpp.report.sections.RENDERERS that draws this section its own way; null: the engine's."""
    options: dict[str, Any] = field(default_factory=dict)
    """The renderer's own settings (e.g. paper: table1)."""


@dataclass
class ReportConfig:
    """The report's settings (``report.*``)."""

    experiments: Optional[list[str]] = None
    """Experiments to report, e.g. [table1,table2]; null: every experiment found in the store."""
    out: Optional[str] = None
    """Output folder; null: outputs/report/<time>/ (printed). reports/ only with report.out=reports."""
    force: bool = False
    """Replace a report that has sections this one would lose (e.g. a partial store over reports/)."""
    bootstrap: int = 10000
    """Bootstrap resamples of every 95% interval."""
    seed: int = 0
    """Seed of the bootstrap draws."""
    baseline: Optional[str] = None
    """Preset or variant label a comparison compares with when it names none; null: q when present, else the
    variant with most runs."""
    comparisons: dict[str, ComparisonConfig] = field(default_factory=dict)
    """The declared comparisons (conf/report/comparisons/), in report order."""


@dataclass
class ReportAppConfig:
    """The primary config of ``python -m pipelines.report`` (conf/report.yaml)."""

    report: ReportConfig = field(default_factory=ReportConfig)
    """The report's settings and comparisons."""
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    """Where the runs are (conf/tracking/)."""
