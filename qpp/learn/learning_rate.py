"""Switch L: the episode-dependent learning rate (paper section 2.2, Eq. 1).

    lambda(episode) = lambda_a / episode^(1/5)

used by every update of the improved variants instead of the constant alpha (SPEC 4 L). Episodes are
counted from 1.
"""

from __future__ import annotations

from numba import njit

CONSTANT = 0
PAPER = 1


def mode_of(cfg) -> int:
    """Kernel code of the learning-rate schedule."""
    return PAPER if cfg.schedule == "paper" else CONSTANT


@njit(cache=True)
def rate(mode, alpha, lambda_a, episode):
    """The learning rate of `episode` (1-based): Eq. 1 under 'paper', else the constant alpha."""
    if mode == PAPER:
        return lambda_a / episode ** 0.2
    return alpha


def learning_rate(cfg, alpha: float, episode: int) -> float:
    """The learning rate of `episode` for a config node (schedule, lambda_a)."""
    return float(rate(mode_of(cfg), float(alpha), float(cfg.lambda_a), episode))
