"""The comparison engine: a comparison is declared data (`declare`: conf/report/comparisons/, or an experiment's
default), its runs are selected, labelled and grouped (`select`), compared with the baseline per map and map
family (`table`, its declared columns) and across maps with rliable (`across`), and drawn (`section`, with the
figures of `qpp.report.figures.compare`). docs/comparisons.md is the user's description.
"""

from qpp.report.compare.declare import Comparison, declared, default_comparison, plan, read_declarations

__all__ = ["Comparison", "declared", "default_comparison", "plan", "read_declarations"]
