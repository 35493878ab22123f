"""What a training run returns: `RunResult` and its per-episode records (`RECORD_FIELDS`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from qpp.learn import convergence
from qpp.tracking import schema as S
from qpp.tracking.schema import RECORD_FIELDS

__all__ = ["RECORD_FIELDS", "RunResult"]


@dataclass
class RunResult:
    """Everything one training run produced."""

    episodes_to_convergence: int | None
    """e* of the configured criterion (`criterion`); None when censored."""
    converged: bool
    path: list[tuple[int, int]]
    """The final greedy path, start first (cells)."""
    path_steps: int
    path_length: float
    """Length of the final greedy path in the map's metric (`scoring`): moves, or octile length."""
    reached_goal: bool
    optimal_length: float
    """The optimal length in the map's metric (`scoring`; octile from a scenario: the scenario's own)."""
    path_optimal: bool
    train_seconds: float
    """Wall time of the training loop only (kernels compiled beforehand)."""
    env_steps: int
    q_updates: int
    planning_updates: int
    n_episodes: int
    episodes: dict[str, np.ndarray]
    q_table: np.ndarray
    share_set_size: int = 0
    share_set_length: int = 0
    subtargets: list[tuple[int, int]] = field(default_factory=list)
    free_cells: int = 0
    criterion: str = "length"
    """The configured convergence criterion (``convergence.criterion``)."""
    e_star: dict[str, int | None] = field(default_factory=dict)
    """e* of every criterion of ``qpp.learn.convergence.CRITERIA``; None when censored."""
    scaled_limits: dict[str, int] = field(default_factory=dict)
    """The episode cap and step budget (`S.SCALED_LIMITS`) that the map scaled (``train.episodes_per_cell``,
    ``train.steps_per_cell_length``); empty when neither is set."""

    def summary(self) -> dict[str, Any]:
        """The summary metrics, as plain numbers (an episodes_to_convergence* is None when censored)."""
        per_criterion = {}
        for c in convergence.CRITERIA:
            e = self.e_star.get(c)
            per_criterion[S.e_star_metric(c)] = e
            per_criterion[S.converged_metric(c)] = int(e is not None)
        return {
            S.EPISODES_TO_CONVERGENCE: self.episodes_to_convergence,
            S.CONVERGED: int(self.converged),
            **per_criterion,
            S.PATH_LENGTH: self.path_length,
            S.PATH_STEPS: self.path_steps,
            S.OPTIMAL_LENGTH: self.optimal_length,
            S.PATH_OPTIMAL: int(self.path_optimal),
            S.PATH_OVER_OPTIMAL: self.path_length / self.optimal_length if self.reached_goal else math.nan,
            S.TRAIN_SECONDS: self.train_seconds,
            S.ENV_STEPS: self.env_steps,
            S.Q_UPDATES: self.q_updates,
            S.PLANNING_UPDATES: self.planning_updates,
            S.N_EPISODES: self.n_episodes,
            S.SHARE_SET_SIZE: self.share_set_size,
            S.SHARE_SET_LENGTH: self.share_set_length,
            S.N_SUBTARGETS: len(self.subtargets),
            S.FREE_CELLS: self.free_cells,
            **self.scaled_limits,
        }
