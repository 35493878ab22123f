"""What a training run returns: `RunResult` and its per-episode records (`RECORD_FIELDS`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from qpp.learn import convergence

RECORD_FIELDS = (
    "episode", "steps", "return", "epsilon", "learning_rate", "q_updates", "planning_updates",
    "greedy_path_length", "reached_goal", "share_set_size", "share_set_length", "subtargets",
)
"""Per-episode records of every run (greedy_path_length is NaN when the greedy path misses the goal)."""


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

    def summary(self) -> dict[str, Any]:
        """The summary metrics, as plain numbers (an episodes_to_convergence* is None when censored)."""
        per_criterion = {}
        for c in convergence.CRITERIA:
            e = self.e_star.get(c)
            per_criterion[f"episodes_to_convergence_{c}"] = e
            per_criterion[f"converged_{c}"] = int(e is not None)
        return {
            "episodes_to_convergence": self.episodes_to_convergence,
            "converged": int(self.converged),
            **per_criterion,
            "path_length": self.path_length,
            "path_steps": self.path_steps,
            "optimal_length": self.optimal_length,
            "path_optimal": int(self.path_optimal),
            "path_over_optimal": self.path_length / self.optimal_length if self.reached_goal else math.nan,
            "train_seconds": self.train_seconds,
            "env_steps": self.env_steps,
            "q_updates": self.q_updates,
            "planning_updates": self.planning_updates,
            "n_episodes": self.n_episodes,
            "share_set_size": self.share_set_size,
            "share_set_length": self.share_set_length,
            "n_subtargets": len(self.subtargets),
            "free_cells": self.free_cells,
        }
