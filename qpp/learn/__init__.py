"""Learning: the shared loop (`train`), its numba kernels, the paper's pieces, the classical baselines and the
single-chain set.

    loop.py         train and warmup: episodes of the kernel, then the between-episode pieces, then convergence
    between.py      the between-episode pieces (C, S, T, PT, E) and the run state their hooks share
    episode.py      one episode (and a block of episodes) in one numba kernel; PIECES, the per-step pieces
    core.py         per-step primitives: action selection, the one-step update, the greedy path
    convergence.py  the three criteria of docs/readings.md §2
    cache.py        numba's on-disk cache kept in step with the sources (`refresh`, `kernels_cached`)
    result.py       RunResult and RECORD_FIELDS, what a run returns
    reference.py    plain-Python references of the loop and of convergence, for tests and the benchmark
    pieces/         the paper's switches, one module each (and the worked example, count_bonus)
    baselines/      Dyna-Q, prioritized sweeping, Watkins's Q(lambda)
    chains/         the single-chain set: reference.py (pure Python) and kernel.py (numba), side by side

Importing this package imports and does nothing else; `train` and `warmup` refresh numba's cache
(`qpp.learn.cache.refresh`) before their first kernel runs.
"""

from __future__ import annotations

from qpp.learn.cache import kernels_cached
from qpp.learn.loop import RECORD_FIELDS, RunResult, train, warmup

__all__ = ["RECORD_FIELDS", "RunResult", "kernels_cached", "train", "warmup"]
