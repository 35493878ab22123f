"""The report stage: the paper's Tables 1-4 and Figures 1-5 regenerated from the MLflow runs, plus the ablations.

``build_report(uri_or_runs_frame, out_dir)`` writes ``REPORT.md``, ``figures/*.png`` and ``tables/*.csv``;
``python -m pipelines.report`` is its command line. The shared machinery is here: `load` (MLflow -> pandas),
`runs` (the runs frame, normalised), `variants` (which config each table uses), `context` (what a section reads
and returns), `summary` (per-variant statistics and cells), `stats`, `verdict`, `paper` (the paper's values as
data), `deviations` (the readings list), `md` (markdown), `figures/`, `page` (header, headline, deviations),
`owner` (report.out ownership, atomic writing) and `build` (the build order and assembly). The sections are
`qpp.report.sections`, one module each.

Importing it sets nothing: the entry point (or the caller) sets ``MLFLOW_DISABLE_TELEMETRY``.
"""

from __future__ import annotations

from qpp.report.build import Report, build_report
from qpp.report.load import ReportError, load_runs
from qpp.report.runs import normalize

__all__ = ["Report", "ReportError", "build_report", "load_runs", "normalize"]
