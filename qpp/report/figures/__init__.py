"""The report's figures (docs/readings.md §6: Figures 1-5, plus the ablation, robustness and scaling charts), seaborn on Agg.

`base` holds what they share (style, canvas, palette, `save`); `paper` the paper's Figures 1-5; `ablation` the
ablation and switch-effect charts; `studies` scaling, share-set growth, Table 4's family and the map-aware
presets; `compare` the comparison engine's facetted figures. Every figure function returns a matplotlib Figure
on its own canvas; nothing happens at import.
"""

from __future__ import annotations

from qpp.report.figures.ablation import ablation, effects
from qpp.report.figures.base import DPI, figure, mean_band, palette, panel_grid, save, style
from qpp.report.figures.compare import across_figure, curves_panels, drawable, episodes_panels, pareto_figure
from qpp.report.figures.paper import MIN_RUNS, maps, per_run, steps_curve, table_figure
from qpp.report.figures.studies import beyond_episodes, ratio_family, scaling, share_set

__all__ = ["DPI", "MIN_RUNS", "ablation", "across_figure", "beyond_episodes", "curves_panels", "drawable", "effects",
           "episodes_panels", "figure", "maps", "mean_band", "palette", "panel_grid", "pareto_figure", "per_run",
           "ratio_family", "save", "scaling", "share_set", "steps_curve", "style", "table_figure"]
