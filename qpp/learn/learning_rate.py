"""Switch L: the episode-dependent learning rate (paper section 2.2, Eq. 1).

    lambda(episode) = lambda_a / episode^(1/5)

used by every update of the improved variants instead of the constant alpha (SPEC 4 L). Episodes are
counted from 1.
"""

from __future__ import annotations


def learning_rate(cfg, alpha: float, episode: int) -> float:
    """The learning rate of `episode` (1-based): Eq. 1 under schedule 'paper', else the constant alpha."""
    if cfg.schedule == "paper":
        return float(cfg.lambda_a) / episode ** 0.2
    return float(alpha)
