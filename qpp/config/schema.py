"""The primary config's schema (`Config`, composed by conf/config.yaml): the map, training, convergence and
tracking nodes and the algorithm's (`qpp.config.algorithm`), one dataclass per node, each field with a one-line
docstring. These dataclasses are the one place of every default (conf/config.yaml sets none of them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Optional

from qpp.config.algorithm import AlgorithmConfig

@dataclass
class RandomMapConfig:
    size: int = 16
    """Side of the square map; in [2, 1024]."""
    density: float = 0.2
    """Fraction of blocked cells; in [0, 0.5]."""
    seed: int = 0
    """Seed of the obstacle draw (independent of the run seed); in [0, 2**63 - 1]."""


@dataclass
class PerturbConfig:
    seed: int = 0
    """Seed of the cell draw (qpp.maps.perturb; independent of the run seed); in [0, 2**63 - 1]."""
    cells: int = 2
    """Cells flipped (blocked <-> free; never start or goal), redrawn until the optimal path changes; in [1, 1000]."""


@dataclass
class MapsConfig:
    dir: Optional[str] = None
    """A folder of Moving AI .map files (each with its .map.scen): the sweeper runs the sweep's maps over them."""


@dataclass
class MapConfig:
    name: Optional[str] = None
    """Map name (defaults to the file stem)."""
    layout: Optional[str] = None
    """ASCII layout: '.' free, '#' blocked, 'S' start, 'G' goal."""
    file: Optional[str] = None
    """Moving AI .map file; a bare name is looked up among the packaged maps."""
    start: Optional[list[int]] = None
    """[row, col] of the start for a .map file."""
    goal: Optional[list[int]] = None
    """[row, col] of the goal for a .map file."""
    scen: Optional[str] = None
    """Moving AI .scen file giving start, goal and optimal length."""
    scen_index: Optional[int] = None
    """Scenario line of `scen`, counted from 0; in [0, 10_000_000]."""
    scen_sample: Optional[int] = None
    """Instead of scen_index: the k-th line of a fixed seeded sample of the scenario file (qpp.maps.scenario_sample); in [0, 10_000_000]."""
    moves: int = 4
    """4 (up, right, down, left) or 8 (adds diagonals, no corner cutting); in [4, 8]."""
    diagonal_cost: str = "1"
    """8 moves: '1' (Eq. 11's reward per move; scored against the fewest moves) or 'sqrt2' (move reward times the move's length; scored against the octile optimum). No effect with 4 moves."""
    random: Optional[RandomMapConfig] = None
    """A random square map for the scaling study (instead of layout or file)."""
    perturb: Optional[PerturbConfig] = None
    """Flip cells of the map, seeded (map=env1_perturbed: a family of env2 for Table 4); null: none."""
    kind: Optional[str] = None
    """A generated map (map=generated): maze, rooms or random (instead of layout, file or random)."""
    size: Optional[int] = None
    """Side of a generated map (a maze or rooms map needs 2 corridors or rooms per side); in [4, 1024]."""
    seed: Optional[int] = None
    """Seed of a generated map (independent of the run seed); in [0, 2**63 - 1]."""
    pair: Optional[int] = None
    """Start-goal pair of a generated map, 0..4, drawn from Moving AI-like length buckets (qpp.maps.generated.PAIR_RULE); in [0, 4]."""
    corridor: Optional[int] = None
    """Corridor width of a generated maze; in [1, 2]."""
    room: Optional[int] = None
    """Side (free cells) of a generated rooms map's rooms (3 as in room-32-32-4); in [1, 1024]."""
    density: Optional[float] = None
    """Blocked fraction of a generated random map (exact to one cell), in [0, 0.5]."""


@dataclass
class TrainConfig:
    max_episodes: int = 2000
    """Episodes before a run that has not converged stops (censored); in [1, 1_000_000]."""
    max_steps: Optional[int] = None
    """Steps before an episode is truncated; null means 10 x free cells; in [1, 10_000_000]."""
    max_total_steps: Optional[int] = None
    """Budget of environment steps for the whole run (the episode that crosses it is the last); null: none.
    A run stopped by the budget before converging is censored, like one that reaches max_episodes; in [1, 2**62]."""
    max_total_updates: Optional[int] = None
    """Budget of Q updates for the whole run: real, planning and chain (SQ) updates together (the episode that
    crosses it is the last); it bounds what a run spends where steps do not (the chain presets' SQ sweeps). A run
    stopped by it before converging is censored; null: none; in [1, 2**62]."""
    episodes_per_cell: Optional[float] = None
    """An episode cap that grows with the map: when set, it replaces max_episodes by ceil(episodes_per_cell x the
    map's free cells), at most 1_000_000 (the scaling experiments); null: max_episodes; in (0, 1000]."""
    steps_per_cell_length: Optional[float] = None
    """A step budget that grows with the map: when set, it replaces max_total_steps by ceil(steps_per_cell_length x
    free cells x the optimal path's moves) environment steps (the scaling experiments); null: max_total_steps;
    in (0, 1e6]."""


@dataclass
class ConvergenceConfig:
    criterion: str = "length"
    """Headline criterion (docs/readings.md §2): 'length' (K goal-reaching greedy paths of equal length), 'identical' (the same path) or 'optimal' (oracle: the optimal length); all three are always reported."""
    patience: int = 10
    """K: goal-reaching greedy paths in a row that mean convergence, for every criterion (docs/readings.md §2); in [1, 1_000_000]."""
    stop: bool = True
    """Stop once 'length' and 'identical' have both converged (false trains all max_episodes, still reporting every e*)."""



@dataclass
class TrackingConfig:
    uri: Optional[str] = None
    """MLflow tracking URI; null means the embedded SQLite store at the project root (absolute sqlite:/// URI)."""
    experiment: Optional[str] = None
    """MLflow experiment name; null means the experiment config's name (or 'default' for a single run)."""
    artifacts: Optional[str] = None
    """Artifact root for a new experiment on the embedded store; null means <project root>/mlartifacts."""
    figures: str = "first"
    """Per-run pictures path.png and q_values.png: first (default: the lowest seed of each variant and map of a
    sweep, and every single run) | all | none (python -m pipelines.show RUN_ID draws them for any run later)."""
    series: str = "charted"
    """MLflow metric series: charted (train/steps, train/greedy_path_length; default) | all (every record)."""


FIGURES = ("first", "all", "none")
"""Choices of tracking.figures."""

SERIES_CHOICES = ("charted", "all")
"""Choices of tracking.series (every record is in the episodes.csv.gz artifact either way)."""


@dataclass
class Config:
    """The primary config composed by `conf/config.yaml`."""

    seed: int = 0
    """Seed of the run's own np.random.Generator; in [0, 2**63 - 1]."""
    algorithm: AlgorithmConfig = field(default_factory=AlgorithmConfig)
    map: MapConfig = field(default_factory=MapConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    convergence: ConvergenceConfig = field(default_factory=ConvergenceConfig)
    maps: MapsConfig = field(default_factory=MapsConfig)
    tracking: TrackingConfig = field(default_factory=TrackingConfig)
    experiment: Any = None
    """The experiment config (a sweep declaration); see conf/experiment/."""
    rerun: bool = False
    """Run even when a FINISHED run with the same run key exists in the experiment."""

