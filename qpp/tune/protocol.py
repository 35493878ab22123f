"""The tuning protocol (docs/fair-comparisons.md): one fixed budget for every preset, its objective and the penalty
of a censored run, and the seeded sampler that makes a tuning deterministic given its seed, resumed or not.

Every trial runs the preset with the trial's values on `Protocol.map` for each of `Protocol.seeds` (disjoint
from the evaluation seeds 0..49), at most `Protocol.budget` environment steps a run. Its objective is the mean
over those runs of the episodes to convergence (the headline criterion), a censored run counting
`Protocol.penalty` times ``train.max_episodes`` (PAR-k scoring of algorithm configuration, k = 2: a censored run
is worse than any run that converged). Trial 0 is the preset's own values; trials 1.. are proposed by Optuna's
TPE sampler, created anew for trial k with the seed ``sampler_seed * 1_000_003 + k`` from the trials before k:
trial k depends only on those trials and the seed, so a tuning that was interrupted and resumed proposes what an
uninterrupted one would.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

from qpp.tracking import schema
from qpp.tune.space import Dimension

__all__ = ["PRESETS", "Protocol", "Score", "score"]

PRESETS = ("q", "q_pathnum", "sspfq", "dyna_sspfq", "dynaq_classic", "prioritized_sweeping")
"""The presets that are tuned: the paper's Tables 1-3 and the two classical planners."""


@dataclass(frozen=True)
class Protocol:
    """One preset's tuning: what is fixed before its first trial (its digest tags every trial's run)."""

    preset: str
    map: str = "env1"
    trials: int = 60
    seeds: tuple[int, ...] = (1000, 1001, 1002, 1003, 1004)
    budget: int = 500_000
    """train.max_total_steps of a trial's run (a run that reaches it is censored)."""
    penalty: float = 2.0
    """A censored run counts penalty x train.max_episodes episodes."""
    sampler_seed: int = 0
    startup: int = 10
    """Trials proposed at random (seeded) before TPE models the others (Optuna's default)."""
    dims: tuple[Dimension, ...] = field(default=())

    @property
    def experiment(self) -> str:
        """The MLflow experiment of its trials."""
        return f"tune_{self.preset}"

    def digest(self) -> str:
        """A short hash of the protocol but its number of trials, the search space included: trials of another
        protocol never mix, and a larger budget goes on from the trials of a smaller one (trial k depends only on
        the trials before it)."""
        data = asdict(self)
        del data["trials"]
        data["dims"] = [[d.key, d.kind.__name__, d.low, d.high, d.log] for d in self.dims]
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:12]

    def sampler(self, k: int) -> Any:
        """The TPE sampler that proposes trial `k` (see the module's docstring)."""
        from optuna.samplers import TPESampler

        return TPESampler(seed=self.sampler_seed * 1_000_003 + k, n_startup_trials=self.startup)


@dataclass(frozen=True)
class Score:
    """A trial's outcome over its runs."""

    objective: float
    """Mean episodes to convergence, a censored run counted as the penalty."""
    converged: int
    runs: int
    mean_converged: float
    """Mean episodes of the runs that converged (nan when none did)."""
    env_steps: float
    updates: float
    """Mean Q updates of every kind (real, planning, chain) a run."""
    seconds: float
    """Mean train seconds a run."""


def score(runs: list[dict[str, Any]], max_episodes: int, penalty: float) -> Score:
    """The `Score` of a trial's `runs` (dicts with episodes (None: censored), env_steps, updates, seconds)."""
    cost = penalty * max_episodes
    done = [r["episodes"] for r in runs if r["episodes"] is not None]
    n = len(runs)
    return Score(objective=sum(cost if r["episodes"] is None else r["episodes"] for r in runs) / n,
                 converged=len(done), runs=n, mean_converged=sum(done) / len(done) if done else math.nan,
                 env_steps=sum(r[schema.ENV_STEPS] for r in runs) / n, updates=sum(r["updates"] for r in runs) / n,
                 seconds=sum(r["seconds"] for r in runs) / n)
