"""Statistics of the report: per-variant summaries, seeded bootstrap intervals, Mann-Whitney U, log-log slopes.

Every random draw comes from a generator seeded by the report's seed and a label (`rng`), so a statistic
does not depend on the order in which the report computes the others, and a rerun gives the same report.
Episodes to convergence are summarised over converged runs only; censored runs are counted, never averaged
in (docs/readings.md §2).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Summary", "bootstrap_ci", "bootstrap_diff_ci", "bootstrap_ratio_ci", "loglog_slope", "mann_whitney",
    "mann_whitney_censored", "mann_whitney_ranked", "probability_of_improvement", "rng", "summarize",
]


def rng(seed: int, *labels: str) -> np.random.Generator:
    """The generator of one statistic: seeded by the report's `seed` and the statistic's `labels`."""
    return np.random.default_rng([int(seed), *(zlib.crc32(str(x).encode()) for x in labels)])


def _finite(values: Sequence[float]) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    return a[np.isfinite(a)]


def bootstrap_ci(values: Sequence[float], n_boot: int, gen: np.random.Generator,
                 level: float = 0.95) -> tuple[float, float]:
    """Percentile-bootstrap interval of the mean of `values`; (nan, nan) for fewer than 2 values."""
    a = _finite(values)
    if a.size < 2 or n_boot < 1:
        return (math.nan, math.nan)
    means = a[gen.integers(0, a.size, size=(n_boot, a.size))].mean(axis=1)
    tail = (1.0 - level) / 2.0 * 100.0
    lo, hi = np.percentile(means, [tail, 100.0 - tail])
    return (float(lo), float(hi))


def _two_sample(a: Sequence[float], b: Sequence[float], n_boot: int, gen: np.random.Generator):
    x, y = _finite(a), _finite(b)
    if x.size < 2 or y.size < 2 or n_boot < 1:
        return None
    mx = x[gen.integers(0, x.size, size=(n_boot, x.size))].mean(axis=1)
    my = y[gen.integers(0, y.size, size=(n_boot, y.size))].mean(axis=1)
    return mx, my


def bootstrap_diff_ci(a: Sequence[float], b: Sequence[float], n_boot: int, gen: np.random.Generator,
                      level: float = 0.95) -> tuple[float, float]:
    """Percentile-bootstrap interval of mean(a) - mean(b), the two samples resampled independently."""
    pair = _two_sample(a, b, n_boot, gen)
    if pair is None:
        return (math.nan, math.nan)
    tail = (1.0 - level) / 2.0 * 100.0
    lo, hi = np.percentile(pair[0] - pair[1], [tail, 100.0 - tail])
    return (float(lo), float(hi))


def bootstrap_ratio_ci(a: Sequence[float], b: Sequence[float], n_boot: int, gen: np.random.Generator,
                       level: float = 0.95) -> tuple[float, float]:
    """Percentile-bootstrap interval of mean(a) / mean(b), the two samples resampled independently."""
    pair = _two_sample(a, b, n_boot, gen)
    if pair is None:
        return (math.nan, math.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = pair[0] / pair[1]
    ratio = ratio[np.isfinite(ratio)]
    if ratio.size == 0:
        return (math.nan, math.nan)
    tail = (1.0 - level) / 2.0 * 100.0
    lo, hi = np.percentile(ratio, [tail, 100.0 - tail])
    return (float(lo), float(hi))


def mann_whitney(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    """Two-sided Mann-Whitney U test of two samples: (U of `a`, p); (nan, nan) when a sample is empty."""
    from scipy.stats import mannwhitneyu

    x, y = _finite(a), _finite(b)
    if x.size == 0 or y.size == 0:
        return (math.nan, math.nan)
    res = mannwhitneyu(x, y, alternative="two-sided")
    return (float(res.statistic), float(res.pvalue))


def mann_whitney_censored(a: Sequence[float], n_censored_a: int, b: Sequence[float], n_censored_b: int,
                          censor_at: float) -> tuple[float, float]:
    """Mann-Whitney U with censored runs ranked above every converged run (tied with each other).

    Valid when both samples were censored at the same `censor_at` (runs are censored at max_episodes):
    a censored run needed more episodes than any converged one. Censored runs enter as ``censor_at + 1``.
    """
    top = float(censor_at) + 1.0
    x = np.concatenate([_finite(a), np.full(int(n_censored_a), top)])
    y = np.concatenate([_finite(b), np.full(int(n_censored_b), top)])
    return mann_whitney(x, y)


@dataclass(frozen=True)
class Summary:
    """Episodes to convergence of one variant: counts over all its runs, statistics over converged ones."""

    n: int
    """FINISHED runs used."""
    converged: int
    censored: int
    unknown: int
    """Runs whose convergence metrics are missing (older schema): counted, not used."""
    mean: float
    sd: float
    """Sample standard deviation (n - 1); nan for fewer than 2 converged runs."""
    max: float
    min: float
    median: float
    ci: tuple[float, float]
    """Percentile-bootstrap 95% interval of the mean."""


def summarize(converged_values: Sequence[float], censored: int, unknown: int, n_boot: int,
              gen: np.random.Generator) -> Summary:
    """Summary of the converged runs' episodes to convergence; `censored`, `unknown` runs only counted."""
    a = _finite(converged_values)
    k = int(a.size)
    return Summary(
        n=k + int(censored) + int(unknown), converged=k, censored=int(censored), unknown=int(unknown),
        mean=float(a.mean()) if k else math.nan,
        sd=float(a.std(ddof=1)) if k >= 2 else math.nan,
        max=float(a.max()) if k else math.nan,
        min=float(a.min()) if k else math.nan,
        median=float(np.median(a)) if k else math.nan,
        ci=bootstrap_ci(a, n_boot, gen),
    )


def loglog_slope(x: Sequence[float], y: Sequence[float]) -> tuple[float, float, int]:
    """Least-squares slope and intercept of log10 y against log10 x (numpy polyfit), and the points used.

    Points with a non-positive or non-finite coordinate are left out; (nan, nan, k) with fewer than 2
    distinct x values.
    """
    xs, ys = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(xs) & np.isfinite(ys) & (xs > 0) & (ys > 0)
    xs, ys = xs[ok], ys[ok]
    if np.unique(xs).size < 2:
        return (math.nan, math.nan, int(xs.size))
    slope, intercept = np.polyfit(np.log10(xs), np.log10(ys), 1)
    return (float(slope), float(intercept), int(xs.size))


def _scores(converged: Sequence[float], n_censored: int) -> np.ndarray:
    """Higher-is-better scores of episodes to convergence for rliable: 1 / episodes, a censored run 0 (worse than
    every converged run, tied with the other censored ones)."""
    a = _finite(converged)
    return np.concatenate([1.0 / np.maximum(a, 1e-12), np.zeros(int(n_censored))])


def probability_of_improvement(a: Sequence[float], n_censored_a: int, b: Sequence[float], n_censored_b: int) -> float:
    """P(a run of `a` needs fewer episodes than a run of `b`), ties counted half (rliable's
    ``probability_of_improvement``, one task); censored runs are worse than every converged run and tie with
    each other. NaN when a side has no run."""
    from rliable import metrics

    x, y = _scores(a, n_censored_a), _scores(b, n_censored_b)
    if x.size == 0 or y.size == 0:
        return math.nan
    return float(metrics.probability_of_improvement(x[:, None], y[:, None]))


def mann_whitney_ranked(a: Sequence[float], n_censored_a: int, b: Sequence[float], n_censored_b: int
                        ) -> tuple[float, float]:
    """Two-sided Mann-Whitney U over every run: converged runs by their episodes, censored runs ranked above all
    of them (tied with each other), whatever their caps. (U of `a`, p); (nan, nan) when a side has no run."""
    x, y = _finite(a), _finite(b)
    if x.size + int(n_censored_a) == 0 or y.size + int(n_censored_b) == 0:
        return (math.nan, math.nan)
    if not (n_censored_a or n_censored_b):
        return mann_whitney(x, y)
    top = float(max([*x, *y, 0.0]))
    return mann_whitney_censored(x, n_censored_a, y, n_censored_b, top)
