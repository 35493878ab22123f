"""What tuning searches (docs/fair-comparisons.md): each preset's learning rate, its epsilon schedule's parameters
and its planning effort, read from the preset's composed config so that every preset gets the same kind of space.

* the learning rate: ``alpha``, or ``learning_rate.lambda_a`` under switch L (Eq. 1 replaces alpha);
* the epsilon schedule: ``epsilon.initial`` (epsilon of episode 1 of the 1/episode schedule); under switch E also
  ``step_renew``, ``n_min``, ``n_max`` and ``f_e`` of Eq. 8;
* planning, where the preset plans: ``model.n`` (Dyna-Q's or prioritized sweeping's updates a step), or D's
  ``dyna2.rollouts`` and ``dyna2.depth``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["Dimension", "distributions", "own_values", "search_space", "set_values"]


@dataclass(frozen=True)
class Dimension:
    """One tuned config key and its range (both ends included)."""

    key: str
    """The config key under ``algorithm`` (``alpha``, ``epsilon.initial``, ...)."""
    kind: type
    """int or float."""
    low: float
    high: float
    log: bool = False
    """Sampled on a log scale."""


LEARNING_RATE = (0.01, 1.0)
"""alpha and L's lambda_a (both in (0, 1])."""
EPSILON_INITIAL = (0.01, 1.0)


def search_space(algo: Any) -> list[Dimension]:
    """The dimensions of the preset `algo` (its composed ``algorithm`` node), in a fixed order."""
    dims = [Dimension("learning_rate.lambda_a" if algo.learning_rate.schedule == "paper" else "alpha", float,
                      *LEARNING_RATE, log=True),
            Dimension("epsilon.initial", float, *EPSILON_INITIAL, log=True)]
    if algo.epsilon.schedule == "pathnum":
        dims += [Dimension("epsilon.step_renew", float, 0.005, 0.5, log=True),
                 Dimension("epsilon.n_min", int, 1, 20), Dimension("epsilon.n_max", int, 20, 200),  # n_max >= n_min
                 Dimension("epsilon.f_e", float, 5.0, 500.0, log=True)]
    if algo.model.kind != "none":
        dims.append(Dimension("model.n", int, 1, 50, log=True))
    if algo.dyna2.enabled:
        dims += [Dimension("dyna2.rollouts", int, 1, 5), Dimension("dyna2.depth", int, 2, 20)]
    return dims


def distributions(dims: list[Dimension]) -> dict[str, Any]:
    """Optuna's distribution of each dimension, by key."""
    from optuna.distributions import FloatDistribution, IntDistribution

    return {d.key: (IntDistribution(int(d.low), int(d.high), log=d.log) if d.kind is int
                    else FloatDistribution(float(d.low), float(d.high), log=d.log)) for d in dims}


def _get(algo: Any, key: str) -> Any:
    node = algo
    for part in key.split("."):
        node = node[part] if hasattr(node, "__getitem__") and not hasattr(node, part) else getattr(node, part)
    return node


def own_values(algo: Any, dims: list[Dimension]) -> dict[str, Any]:
    """The preset's own value of each dimension (its first trial); ValueError when one lies outside its range."""
    values = {d.key: d.kind(_get(algo, d.key)) for d in dims}
    for d in dims:
        if not d.low <= values[d.key] <= d.high:
            raise ValueError(f"algorithm.{d.key}={values[d.key]!r} of {algo.name} lies outside the tuned range "
                             f"[{d.low}, {d.high}]")
    return values


def set_values(cfg: Any, values: dict[str, Any]) -> Any:
    """A copy of the composed config `cfg` with ``algorithm.<key>`` set to each of `values`."""
    from omegaconf import OmegaConf

    out = cfg.copy()
    for key, value in values.items():
        OmegaConf.update(out, f"algorithm.{key}", value, merge=False)
    return out
