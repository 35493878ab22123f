"""The limits of a run, as numbers (no imports): the bounds that `qpp.config.bounds` and the switches'
descriptors (`qpp.switches`) put on config values, and how a bound's end is written.
"""

from __future__ import annotations

MAX_EPISODES = 1_000_000
"""Upper bound of train.max_episodes: the run keeps ~15 float64 records per episode (~120 MB at the bound)."""

MAX_STEPS = 10_000_000
"""Upper bound of train.max_steps: an episode's trajectory buffers take 24 bytes a step (~240 MB at the bound)."""

MAX_TOTAL_STEPS = 2**62
"""Upper bound of train.max_total_steps: the kernels count steps in int64, with room for one more episode."""

MAX_SIDE = 1024
"""Upper bound of a generated or random map's side: its Q table (8 actions, float64) takes 64 MB at the bound."""

MAX_SEED = 2**63 - 1
"""Upper bound of every seed: numpy's generators take any int64."""

MAX_JOBS = 100_000
"""Upper bound of a sweep's jobs (the full study is ~7,000): the sweeper holds every job's overrides at once."""

MAX_WORKERS = 1024
"""Upper bound of hydra.launcher.n_jobs (joblib's workers); -k means all cores but k - 1, 0 is no worker."""

MAX_BOOTSTRAP = 100_000
"""Upper bound of report.bootstrap: a resample draws n_boot x runs indices at once (80 MB for 100 runs)."""

REWARD = 1e6
"""Bound of the magnitude of a reward or gain: a Q value sums at most max_steps x max_episodes of them, far
from float64's range."""


def number_text(x: float) -> str:
    """A bound's end as the docstrings and error lines write it (``1e6``, ``1_000_000``, ``2**62``, ``0.5``)."""
    return _number(x)


def _number(x: float) -> str:
    if isinstance(x, float) and x.is_integer() and abs(x) >= 1e5:
        return f"{x:.0e}".replace("e+0", "e").replace("e+", "e")
    if isinstance(x, int) and abs(x) >= 10_000:
        return "2**63 - 1" if x == MAX_SEED else "2**62" if x == MAX_TOTAL_STEPS else f"{x:_}"
    return f"{x:g}" if isinstance(x, float) else str(x)
