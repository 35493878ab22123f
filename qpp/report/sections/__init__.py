"""The report's renderers: a declared comparison (conf/report/comparisons/) that names a ``renderer`` is drawn by
one function ``<name>_section(ctx, cmp) -> Section`` of this package, one module each, listed in `RENDERERS`.

The study's sections: `maps` (Figure 1), `paper_tables` (Tables 1-4 with Figures 2-5), `criteria` (the three
convergence criteria), `table4_family` (Table 4 over a family of env2), `readings` (the readings as
sensitivities), `ablation` (ladder and leave-one-out, ending with `effects`), `baselines`, `movingai`, `scaling`,
`design_breaks` (where Eq. 9-10's optimum misses the goal), `beyond` (the map-aware presets) and
`generalisation` (the same on held-out maps), `transplant` (the paper's improvements added to the classical
planners) and `tuned` (Tables 1-3 with tuned configs); `tuning` (the tuning studies' trials, which no comparison
reads as training runs) is added by the build itself. A comparison without a renderer is drawn by the engine
(`qpp.report.compare.section`). What they share (the `Context` and `Section`, per-variant statistics,
markdown helpers, figures) is in `qpp.report` itself.
"""

from __future__ import annotations

from collections.abc import Callable

from qpp.report.context import Context, Section
from qpp.report.sections.ablation import ablation_section
from qpp.report.sections.baselines import baselines_section
from qpp.report.sections.beyond import beyond_section
from qpp.report.sections.criteria import criteria_section
from qpp.report.sections.design_breaks import design_breaks_section
from qpp.report.sections.generalisation import generalisation_section
from qpp.report.sections.maps import maps_section
from qpp.report.sections.movingai import movingai_section
from qpp.report.sections.paper_tables import paper_table_section
from qpp.report.sections.readings import readings_section
from qpp.report.sections.scaling import scaling_section
from qpp.report.sections.table4_family import table4_family_section
from qpp.report.sections.transplant import transplant_section
from qpp.report.sections.tuned import tuned_section

__all__ = ["ONE_VARIANT", "RENDERERS"]

RENDERERS: dict[str, Callable[[Context, object], Section]] = {
    "maps": maps_section, "paper_table": paper_table_section, "criteria": criteria_section,
    "table4_family": table4_family_section, "readings": readings_section, "ablation": ablation_section,
    "baselines": baselines_section, "movingai": movingai_section, "scaling": scaling_section,
    "design_breaks": design_breaks_section, "beyond": beyond_section, "generalisation": generalisation_section,
    "transplant": transplant_section, "tuned": tuned_section,
}
"""Renderer name (a comparison's ``renderer``) -> its function."""

ONE_VARIANT = frozenset({"paper_table", "ablation", "baselines", "scaling"})
"""Renderers whose rows pool a preset's runs on a map as one config: the experiments they draw keep one variant per
preset and map (`qpp.report.variants.select`); runs of other variants are shown apart, never pooled."""
