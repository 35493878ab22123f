"""The experiments the report is built from beyond the paper's tables, as data.

The paper's own numbers (`PAPER_TABLES`, `TABLES`, `TableSpec`) live in the neutral `qpp.paper` and are
re-exported here; `LADDER` and `LOO` describe the ablation members (tag ``qpp.preset``) and what each one
switches.
"""

from __future__ import annotations

from dataclasses import dataclass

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
    """What the member runs (SPEC 4 letters)."""
    parent: str | None = None
    """Ladder: the rung it adds one switch to (its own effect is measured against it)."""
    side: bool = False
    """Ladder: a side branch (B is not part of sspfq; no later rung builds on it)."""


ABLATION_LADDER = "ablation_ladder"
ABLATION_LOO = "ablation_loo"
BASELINES = "baselines"

LADDER: tuple[Rung, ...] = (
    Rung("ladder_00_q", "00 q", "q (baseline)"),
    Rung("ladder_01_L", "01 +L", "q + L", "ladder_00_q"),
    Rung("ladder_02_LB", "02 +B", "q + L + B (side branch: scbq)", "ladder_01_L", side=True),
    Rung("ladder_03_LC", "03 +C", "q + L + C", "ladder_01_L"),
    Rung("ladder_04_LCS", "04 +S", "q + L + C + S", "ladder_03_LC"),
    Rung("ladder_05_T", "05 +T", "+ T", "ladder_04_LCS"),
    Rung("ladder_06_P", "06 +P", "+ P", "ladder_05_T"),
    Rung("ladder_07_PT", "07 +PT", "+ PT", "ladder_06_P"),
    Rung("ladder_08_E", "08 +E", "+ E", "ladder_07_PT"),
    Rung("ladder_09_R", "09 +R", "+ R (= sspfq)", "ladder_08_E"),
    Rung("ladder_10_D", "10 +D", "+ D (= dyna_sspfq)", "ladder_09_R"),
)
"""The ladder (conf/experiment/ablation_ladder.yaml): each rung adds one switch to its parent."""

LOO_FULL = "loo_full"

LOO: tuple[Rung, ...] = (
    Rung("loo_full", "full", "dyna_sspfq (all switches)"),
    Rung("loo_no_L", "-L", "without L (constant alpha)"),
    Rung("loo_no_C", "-C", "without C (no chain update)"),
    Rung("loo_no_S", "-S", "without S (episode's chains only)"),
    Rung("loo_no_T", "-T", "without T (no sub-targets)"),
    Rung("loo_no_P", "-P", "without P (Q starts at 0)"),
    Rung("loo_no_PT", "-PT", "without PT (no sub-target field)"),
    Rung("loo_no_E", "-E", "without E (epsilon = 1/episode)"),
    Rung("loo_no_R", "-R", "without R (paper rewards, constant gamma)"),
    Rung("loo_no_D", "-D", "without D (= sspfq)"),
)
"""Leave-one-out (conf/experiment/ablation_loo.yaml): dyna_sspfq with one switch removed each."""

BASELINE_ORDER = ("q", "dyna_sspfq", "dynaq_classic", "prioritized_sweeping", "watkins_q_lambda")
"""Row order of the baselines table (conf/experiment/baselines.yaml)."""

EXPERIMENT_COMMANDS = {
    "movingai": "python -m pipelines.train -m experiment=movingai",
    "scaling": "python -m pipelines.train -m experiment=scaling",
}
"""Commands of the extra studies; every other experiment runs as ``python -m pipelines.train -m experiment=<name>``."""
