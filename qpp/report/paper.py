"""The experiments the report is built from beyond the paper's tables, as data.

The paper's own numbers (`PAPER_TABLES`, `TABLES`, `TableSpec`) live in the neutral `qpp.paper` and are
re-exported here; `LADDER` and `LOO` describe the ablation members (tag ``qpp.preset``) and what each one
switches.
"""

from __future__ import annotations

from dataclasses import dataclass

from qpp import switches
from qpp.paper import PAPER_RUNS, PAPER_TABLES, TABLES, PaperRow, TableSpec

__all__ = [
    "ABLATION_LADDER", "ABLATION_LOO", "BASELINE_ORDER", "BASELINES", "EXPERIMENT_COMMANDS", "LADDER", "LOO", "LOO_FULL",
    "PAPER_RUNS", "PAPER_TABLES", "PaperRow", "Rung", "TABLES", "TableSpec",
]


@dataclass(frozen=True)
class Rung:
    """One member of an ablation."""

    preset: str
    """Tag qpp.preset of its runs (conf/ablation/<preset>.yaml)."""
    label: str
    """Short label for tables and charts."""
    switches: str
    """What the member runs (docs/readings.md §4 letters)."""
    parent: str | None = None
    """Ladder: the rung it adds one switch to (its own effect is measured against it)."""
    side: bool = False
    """Ladder: a side branch (B is not part of sspfq; no later rung builds on it)."""


ABLATION_LADDER = "ablation_ladder"
ABLATION_LOO = "ablation_loo"
BASELINES = "baselines"

LADDER_BASE = "ladder_00_q"

LADDER: tuple[Rung, ...] = (
    Rung(LADDER_BASE, "00 q", "q (baseline)"),
    *(Rung(preset, label, what, parent, side) for preset, label, what, parent, side in switches.ladder(LADDER_BASE)),
)
"""The ladder (conf/experiment/ablation_ladder.yaml): each rung adds one switch to its parent (`qpp.switches`)."""

LOO_FULL = "loo_full"

LOO: tuple[Rung, ...] = (
    Rung(LOO_FULL, "full", "dyna_sspfq (all switches)"),
    *(Rung(preset, label, what) for preset, label, what in switches.leave_one_out()),
)
"""Leave-one-out (conf/experiment/ablation_loo.yaml): dyna_sspfq with one switch removed each (`qpp.switches`)."""

BASELINE_ORDER = ("q", "dyna_sspfq", "dynaq_classic", "prioritized_sweeping", "watkins_q_lambda")
"""Row order of the baselines table (conf/experiment/baselines.yaml)."""

EXPERIMENT_COMMANDS = {
    "movingai": "python -m pipelines.train -m experiment=movingai",
    "scaling": "python -m pipelines.train -m experiment=scaling",
    "scaling_kinds": "python -m pipelines.train -m experiment=scaling_kinds",
}
"""Commands of the extra studies; every other experiment runs as ``python -m pipelines.train -m experiment=<name>``."""
