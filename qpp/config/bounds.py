"""The bounds of every numeric config key, as data: key -> `Bound` (lowest and highest value, and why) for the keys
outside a switch's node (`BOUNDS`), and each switch's own keys in its descriptor (`qpp.switches.Range`).

Each bound is one a run could meet: a value inside it gives a run that ends, in memory, with finite numbers;
outside it the value is refused before the first job (`check_bounds`, one `ConfigError` line naming the key).
Each key's dataclass field docstring states its bound (`bound_texts`; tests/test_bounds.py checks that they
agree). Rules that are not an interval (choices, ``n_max >= n_min``, switches that exclude each other) stay in
`qpp.config.checks.check_ranges`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from qpp.limits import (MAX_BOOTSTRAP, MAX_EPISODES, MAX_JOBS, MAX_SEED, MAX_SIDE, MAX_STEPS,  # noqa: F401
                        MAX_TOTAL_STEPS, MAX_WORKERS, REWARD, number_text)

@dataclass(frozen=True)
class Bound:
    """The values a numeric key may take: ``lo <= value <= hi`` (``lo < value`` with `open_lo`)."""

    lo: float
    hi: float
    open_lo: bool = False
    why: str = ""

    def holds(self, value: float) -> bool:
        return (self.lo < value if self.open_lo else self.lo <= value) and value <= self.hi

    def text(self) -> str:
        """``in [lo, hi]`` (or ``in (lo, hi]``), as the key's docstring and error line say it."""
        return f"in {'(' if self.open_lo else '['}{number_text(self.lo)}, {number_text(self.hi)}]"


UNIT = Bound(0.0, 1.0)
GAIN = Bound(-REWARD, REWARD, why="a Q value sums many of them")
SEED = Bound(0, MAX_SEED)

BOUNDS: dict[str, Bound] = {
    "seed": SEED,
    "algorithm.alpha": Bound(0.0, 1.0, open_lo=True),
    "algorithm.gamma": UNIT,
    "algorithm.rewards.move": GAIN,
    "algorithm.rewards.collide": GAIN,
    "algorithm.rewards.goal": GAIN,
    "algorithm.epsilon.initial": UNIT,
    "train.max_episodes": Bound(1, MAX_EPISODES, why="memory of the records"),
    "train.max_steps": Bound(1, MAX_STEPS, why="memory of a trajectory"),
    "train.max_total_steps": Bound(1, MAX_TOTAL_STEPS, why="an int64 step counter"),
    "train.max_total_updates": Bound(1, MAX_TOTAL_STEPS, why="an int64 update counter"),
    "train.episodes_per_cell": Bound(0.0, 1000.0, open_lo=True, why="memory of the records"),
    "train.steps_per_cell_length": Bound(0.0, 1e6, open_lo=True, why="an int64 step counter"),
    "convergence.patience": Bound(1, MAX_EPISODES),
    "map.random.size": Bound(2, MAX_SIDE, why="memory of the Q table"),
    "map.random.density": Bound(0.0, 0.5, why="a solvable map is drawn"),
    "map.random.seed": SEED,
    "map.perturb.seed": SEED,
    "map.perturb.cells": Bound(1, 1000),
    "map.size": Bound(4, MAX_SIDE, why="memory of the Q table"),
    "map.seed": SEED,
    "map.pair": Bound(0, 4),
    "map.corridor": Bound(1, 2),
    "map.room": Bound(1, MAX_SIDE),
    "map.density": Bound(0.0, 0.5),
    "map.moves": Bound(4, 8, why="4 or 8"),
    "map.scen_index": Bound(0, 10_000_000),
    "map.scen_sample": Bound(0, 10_000_000),
}
"""Every numeric key of the training config (`qpp.config.Config`) outside a switch's node, and its bound; None
values (an optional key left unset) are not checked. A switch's keys are bounded by its descriptor
(`qpp.switches.Switch.ranges`); `bound_texts` lists both."""

REPORT_BOUNDS: dict[str, Bound] = {
    "report.bootstrap": Bound(1, MAX_BOOTSTRAP, why="memory of the resamples"),
    "report.seed": SEED,
}
"""The report config's numeric keys (conf/report.yaml)."""


def check_bound(key: str, value: Any, bound: Bound, error: Callable[[str], Exception]) -> None:
    """Raise ``error(line)`` unless `value` is a number (an int for an int bound) within `bound`."""
    integer = isinstance(bound.lo, int) and isinstance(bound.hi, int)
    kind = int if integer else (int, float)
    if isinstance(value, bool) or not isinstance(value, kind) or value != value:
        raise error(f"config key {key}={value!r}: must be {'an integer' if integer else 'a number'} {bound.text()}")
    if not bound.holds(value):
        why = f" ({bound.why})" if bound.why else ""
        raise error(f"config key {key}={value!r}: must be {bound.text()}{why}")


def check_bounds(cfg: Any, bounds: Mapping[str, Bound], error: Callable[[str], Exception]) -> None:
    """`check_bound` on every key of `bounds` that `cfg` (a DictConfig or nested mappings) sets to a value."""
    for key, bound in bounds.items():
        node: Any = cfg
        for part in key.split("."):
            getter = getattr(node, "get", None)
            node = getter(part) if getter is not None else getattr(node, part, None)
            if node is None:
                break
        if node is not None:
            check_bound(key, node, bound, error)


def bound_texts() -> dict[str, str]:
    """``key -> "in [lo, hi]"`` of every bounded numeric key: `BOUNDS` and the switches' interval ranges."""
    from qpp.switches import SWITCHES

    texts = {key: b.text() for key, b in BOUNDS.items()}
    for sw in SWITCHES:
        for r in sw.ranges:
            if not r.choices and r.low is not None and r.high is not None:
                texts[f"algorithm.{sw.node}.{r.key}"] = r.rule
    return texts
