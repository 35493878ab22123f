"""The paper's own numbers and the experiments the report is built from, as data (SPEC section 6).

`PAPER_TABLES` holds Chen & Wang's Tables 1-4 (mean, SD, max, min of the training episodes to convergence
over 50 runs) in the paper's row order and with the paper's row names; `TABLES` says which MLflow
experiment, map and pair of presets regenerate each, and which variant the paper claims is better.
`LADDER` and `LOO` describe the ablation members (tag ``qpp.preset``) and what each one switches.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "ABLATION_LADDER", "ABLATION_LOO", "BASELINE_ORDER", "BASELINES", "EXPERIMENT_COMMANDS", "LADDER", "LOO", "LOO_FULL",
    "PAPER_RUNS", "PAPER_TABLES", "PaperRow", "Rung", "TABLES", "TableSpec",
]

PAPER_RUNS = 50
"""Runs per variant in every table of the paper (seeds 0..49 here)."""


@dataclass(frozen=True)
class PaperRow:
    """One row of a paper table: episodes to convergence over the paper's 50 runs."""

    preset: str
    """Our preset that the row corresponds to (SPEC 5)."""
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
    """File name of the figure of this table (SPEC 6: Figures 2-5)."""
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
"""The paper's Tables 1-4 (SPEC 6)."""

PAPER_TABLES = {t.key: t for t in TABLES}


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
