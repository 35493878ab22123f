"""The report stage: the paper's Tables 1-4 and Figures 1-5 regenerated from the MLflow runs, plus the ablations.

``build_report(uri_or_runs_frame, out_dir)`` writes ``REPORT.md``, ``figures/*.png`` and ``tables/*.csv``;
``python -m pipelines.report`` is its command line. Modules: `load` (MLflow -> pandas), `stats`, `paper`
(the paper's values as data), `readings` (the deviations list), `figures`, `tables`, `studies` and `beyond` (the
sections), `build` (assembly and atomic writing).
"""

from __future__ import annotations

from qpp.report.build import Report, build_report
from qpp.report.load import ReportError, load_runs, normalize

__all__ = ["Report", "ReportError", "build_report", "load_runs", "normalize"]
