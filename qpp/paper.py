"""The paper's own numbers, as data: Chen & Wang's Tables 1-4 and which experiment regenerates each.

`PAPER_TABLES` holds the paper's Tables 1-4 (mean, SD, max, min of the training episodes to convergence over
50 runs) in the paper's row order and with the paper's row names; each `TableSpec` says which MLflow
experiment, map and pair of presets regenerate it, and which variant the paper claims is better
(docs/readings.md §6). Neutral data: the report (`qpp.report`) and the tracking UI (`qpp.tracking.ui`) both
read it, neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PAPER_RUNS", "PAPER_TABLES", "PaperRow", "TABLES", "TableSpec"]

PAPER_RUNS = 50
"""Runs per variant in every table of the paper (seeds 0..49 here)."""


@dataclass(frozen=True)
class PaperRow:
    """One row of a paper table: episodes to convergence over the paper's 50 runs."""

    preset: str
    """Our preset that the row corresponds to (docs/readings.md §5)."""
    name: str
    """The row's name in the paper."""
    mean: float
    sd: float
    max: float
    min: float


@dataclass(frozen=True)
class TableSpec:
    """How one paper table is regenerated."""

    key: str
    """Section key and MLflow experiment (conf/experiment/<key>.yaml)."""
    number: int
    title: str
    """The paper's caption."""
    map: str
    """The map the table is scored on (Table 4: the second phase's map)."""
    baseline: str
    improved: str
    """The preset the paper claims needs fewer episodes."""
    figure: str
    """File name of the figure of this table (docs/readings.md §6: Figures 2-5)."""
    figure_number: int
    rows: tuple[PaperRow, ...]
    """The paper's rows, in the paper's order."""
    transfer: bool = False
    """Table 4: runs first train on env1 (metrics ``source/...``), then on env2."""

    @property
    def presets(self) -> tuple[str, ...]:
        return tuple(r.preset for r in self.rows)

    def paper(self, preset: str) -> PaperRow:
        return next(r for r in self.rows if r.preset == preset)

    @property
    def paper_ratio(self) -> float:
        """The paper's mean episodes of the improved variant over the baseline's."""
        return self.paper(self.improved).mean / self.paper(self.baseline).mean


_Q = PaperRow("q", "Q-learning", 350.74, 10.22, 380, 336)

TABLES: tuple[TableSpec, ...] = (
    TableSpec(
        key="table1", number=1, map="env1", baseline="q", improved="q_pathnum",
        title="Performance comparison between the original epsilon-greedy strategy and the improved "
              "exploration strategy based on the path number",
        figure="fig2_table1.png", figure_number=2,
        rows=(PaperRow("q_pathnum", "Path-num-based-epsilon", 312.92, 16.07, 389, 280),
              PaperRow("q", "epsilon-greedy", 350.74, 10.22, 380, 336)),
    ),
    TableSpec(
        key="table2", number=2, map="env1", baseline="q", improved="sspfq",
        title="Performance comparison between the traditional Q-learning algorithm and the sspfQ-learning",
        figure="fig3_env1.png", figure_number=3,
        rows=(_Q, PaperRow("sspfq", "sspfQ-learning", 55.54, 11.78, 111, 42)),
    ),
    TableSpec(
        key="table3", number=3, map="env1", baseline="sspfq", improved="dyna_sspfq",
        title="Performance comparison between the sspfQ-learning and the Dyna-sspfQ-learning",
        figure="fig4_env1.png", figure_number=4,
        rows=(PaperRow("sspfq", "sspfQ-learning", 55.54, 11.78, 111, 42),
              PaperRow("dyna_sspfq", "Dyna-sspfQ-learning", 41.30, 6.21, 62, 36)),
    ),
    TableSpec(
        key="table4", number=4, map="env2", baseline="q", improved="dyna_q", transfer=True,
        title="Performance comparison between the Q-learning and the Dyna-Q-learning (generalisation: "
              "trained on env1, then on env2; episodes on env2)",
        figure="fig5_env2.png", figure_number=5,
        rows=(PaperRow("q", "Q-learning", 75.94, 28.20, 147, 30),
              PaperRow("dyna_q", "Dyna-Q-learning", 69.72, 18.49, 122, 30)),
    ),
)
"""The paper's Tables 1-4 (docs/readings.md §6)."""

PAPER_TABLES = {t.key: t for t in TABLES}
