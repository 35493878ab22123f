"""Switch L: the episode-dependent learning rate (paper section 2.2, Eq. 1).

    lambda(episode) = lambda_a / episode^(1/5)

used by every update of the improved variants instead of the constant alpha (docs/readings.md §4 L). Episodes are
counted from 1.
"""

from __future__ import annotations

from collections import namedtuple

from numba import njit

CONSTANT = 0
PAPER = 1

LearningRate = namedtuple("LearningRate", "mode alpha lambda_a")
"""The kernels' learning-rate schedule: mode (CONSTANT or PAPER), alpha and Eq. 1's lambda_a."""


def mode_of(cfg) -> int:
    """Kernel code of the learning-rate schedule."""
    return PAPER if cfg.schedule == "paper" else CONSTANT


def alloc(tables, algo, max_steps: int) -> LearningRate:
    """The schedule of the variant `algo` (its ``learning_rate`` node and ``alpha``)."""
    return LearningRate(mode_of(algo.learning_rate), float(algo.alpha), float(algo.learning_rate.lambda_a))


@njit(cache=True)
def rate(lr, episode):
    """The learning rate of `episode` (1-based): Eq. 1 under 'paper', else the constant alpha."""
    if lr.mode == PAPER:
        return lr.lambda_a / episode ** 0.2
    return lr.alpha


def learning_rate(cfg, alpha: float, episode: int) -> float:
    """The learning rate of `episode` for a config node (schedule, lambda_a)."""
    return float(rate(LearningRate(mode_of(cfg), float(alpha), float(cfg.lambda_a)), episode))
