"""Across maps and scenarios: the interquartile mean with stratified bootstrap intervals, performance profiles and
the probability of improvement over the baseline, computed with rliable (Agarwal et al. 2021).

A *problem* (rliable's task) is a map family with its move set (column ``problem``); its runs are rliable's
runs. Each run's score is its speed-up over the baseline's median on the same problem: the baseline's median
episodes to convergence (converged runs) over the run's own episodes, so 1 is as fast as the baseline's typical
run and 2 needs half the episodes. A censored run scores 0: worse than every converged run, tied with the
other censored runs. Problems where the baseline has no converged run have no scale and are left out (named).
Intervals resample runs within each problem (rliable's stratified, independent bootstrap), seeded by the
report's seed; rliable draws from numpy's global generator, which is saved and restored around each call.
P(improvement) is rliable's per-problem probability averaged over the problems a variant shares with the
baseline, a point estimate (its bootstrap costs one Mann-Whitney U per problem and resample).
"""

from __future__ import annotations

import contextlib
import math
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from qpp.report.runs import OUTCOME_CONVERGED

__all__ = ["ACROSS_REPS", "PROFILE_REPS", "Across", "across", "quiet"]

ACROSS_REPS = 1000
"""Bootstrap resamples of the IQM's interval (at most report.bootstrap): rliable calls Python per resample."""

PROFILE_REPS = 200
"""Bootstrap resamples of the performance profiles' bands."""

PROFILE_POINTS = 40
"""Thresholds of a performance profile (log-spaced over the scores)."""


@dataclass
class Across:
    """The across-maps statistics of one comparison."""

    baseline: str
    problems: list[str]
    dropped: list[str]
    """Problems left out: the baseline has no converged run there."""
    rows: list[dict] = field(default_factory=list)
    """Per label: problems, runs, censored, IQM and its interval, P(improvement) over the problems it shares with
    the baseline (their number)."""
    taus: np.ndarray = field(default_factory=lambda: np.zeros(0))
    profiles: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    """label -> (fraction of runs with a score above each tau, its interval's low and high ends)."""
    reps: int = 0
    """Resamples of the IQM's interval."""
    profile_reps: int = 0
    """Resamples of the profiles' bands."""


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """rliable's per-estimate INFO lines (absl logging) held back for the block; the level is restored after."""
    import logging

    logger = logging.getLogger("absl")
    level = logger.level
    logger.setLevel(logging.WARNING)
    try:
        yield
    finally:
        logger.setLevel(level)


@contextlib.contextmanager
def _seeded(seed: int, *labels: str) -> Iterator[None]:
    """numpy's global generator seeded for one rliable call (it draws from it), restored afterwards."""
    state = np.random.get_state()
    np.random.seed(zlib.crc32("/".join([str(seed), *labels]).encode()) % (2 ** 32))
    try:
        yield
    finally:
        np.random.set_state(state)


def _scores(part: pd.DataFrame, scale: float) -> np.ndarray:
    e = pd.to_numeric(part["episodes"], errors="coerce").to_numpy(float)
    done = (part["outcome"] == OUTCOME_CONVERGED).to_numpy() & np.isfinite(e) & (e > 0)
    return np.where(done, scale / np.where(done, e, 1.0), 0.0)


def across(runs: pd.DataFrame, baseline: str, n_boot: int, seed: int, seed_label: str) -> Across:
    """The across-maps statistics of `runs` (columns label, problem, outcome, episodes) against `baseline`."""
    with quiet():
        return _across(runs, baseline, n_boot, seed, seed_label)


def _across(runs: pd.DataFrame, baseline: str, n_boot: int, seed: int, seed_label: str) -> Across:
    from rliable import library, metrics

    reps = max(1, min(int(n_boot), ACROSS_REPS))
    profile_reps = max(1, min(int(n_boot), PROFILE_REPS))
    scales, dropped = {}, []
    for prob, part in runs[runs["label"] == baseline].groupby("problem", sort=True):
        done = pd.to_numeric(part.loc[part["outcome"] == OUTCOME_CONVERGED, "episodes"], errors="coerce").dropna()
        if len(done):
            scales[str(prob)] = float(done.median())
        else:
            dropped.append(str(prob))
    out = Across(baseline=baseline, problems=sorted(scales), dropped=dropped, reps=reps, profile_reps=profile_reps)
    if not scales:
        return out
    scored = runs[runs["problem"].astype(str).isin(scales)]
    per: dict[str, dict[str, np.ndarray]] = {}
    for (label, prob), part in scored.groupby(["label", "problem"], sort=True):
        per.setdefault(str(label), {})[str(prob)] = _scores(part, scales[str(prob)])
    every = np.concatenate([s for tasks in per.values() for s in tasks.values()])
    positive = every[every > 0]
    out.taus = (np.geomspace(positive.min() / 1.5, positive.max() * 1.5, PROFILE_POINTS) if positive.size
                else np.linspace(0.0, 1.0, PROFILE_POINTS))
    base = per.get(baseline, {})
    order = sorted(per, key=lambda x: (x != baseline, x))
    for label in order:
        tasks = per[label]
        arrays = [tasks[p] for p in sorted(tasks)]
        with _seeded(seed, seed_label, label, "iqm"):
            point, ci = library.get_interval_estimates(
                {label: arrays}, lambda *xs: np.array([metrics.aggregate_iqm(np.concatenate(xs))]), reps=reps)
        with _seeded(seed, seed_label, label, "profile"):
            prof, prof_ci = library.get_interval_estimates(
                {label: arrays}, lambda *xs: library.score_distributions(np.concatenate(xs), out.taus),
                reps=profile_reps)
        out.profiles[label] = (prof[label], prof_ci[label][0], prof_ci[label][1])
        row = {"label": label, "problems": len(tasks), "runs": int(sum(a.size for a in arrays)),
               "censored": int(sum((a == 0).sum() for a in arrays)), "iqm": float(point[label][0]),
               "iqm_ci_lo": float(ci[label][0][0]), "iqm_ci_hi": float(ci[label][1][0]),
               "p_improvement": math.nan, "common_problems": 0}
        common = sorted(set(tasks) & set(base))
        if label != baseline and common:
            per_task = [metrics.probability_of_improvement(tasks[p][:, None], base[p][:, None]) for p in common]
            row.update(p_improvement=float(np.mean(per_task)), common_problems=len(common))
        out.rows.append(row)
    return out
