"""The checks of a composed config, each refusing a bad value with a one-line `ConfigError` naming the key before
any run starts: `check_finite` (no NaN or infinity anywhere), `check_ranges` (every range and choice) and
`check_keys` (no key the schema does not have, with the closest one as a suggestion).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import typing
from collections.abc import Mapping, Sequence
from typing import Any

from omegaconf import DictConfig, OmegaConf

from qpp.config.schema import FIGURES, SERIES_CHOICES, Config
from qpp.errors import QppError
from qpp.switches import SWITCHES, by_letter, switches_on


class ConfigError(QppError, ValueError):
    """A user's mistake in a config: one line naming the key."""


MAX_EPISODES = 1_000_000
"""Upper bound of train.max_episodes: the run keeps ~15 float64 records per episode (~120 MB at the bound)."""

MAX_STEPS = 10_000_000
"""Upper bound of train.max_steps: an episode's trajectory buffers take 24 bytes a step (~240 MB at the bound)."""

MAX_TOTAL_STEPS = 2**62
"""Upper bound of train.max_total_steps: the kernels count steps in int64, with room for one more episode."""


def check_finite(node: Any, prefix: str = "") -> None:
    """Raise ConfigError naming the first float of `node` (a config, mapping or list, walked in full) that is NaN
    or infinite: no formula of qpp takes one, and a NaN reward or gain gives a NaN Q table counted as data."""
    if isinstance(node, DictConfig):
        node = OmegaConf.to_container(node, resolve=True, throw_on_missing=False)
    if isinstance(node, Mapping):
        for k, v in node.items():
            check_finite(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(node, Sequence) and not isinstance(node, (str, bytes)):
        for i, v in enumerate(node):
            check_finite(v, f"{prefix}[{i}]")
    elif isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(f"config key {prefix}={node!r}: must be a finite number")


def check_ranges(algo: Any, train: Any = None, convergence: Any = None, map: Any = None,  # noqa: A002
                 tracking: Any = None) -> None:
    """Raise ConfigError naming the first key whose value is out of range (`map`: its diagonal cost and the
    generated-map and perturbation keys; the map loader checks the rest of a map; `tracking`: its choices)."""

    def bad(key: str, value: Any, rule: str) -> None:
        raise ConfigError(f"config key {key}={value!r}: must be {rule}")

    a = algo
    if not 0.0 < a.alpha <= 1.0:
        bad("algorithm.alpha", a.alpha, "in (0, 1]")
    if not 0.0 <= a.gamma <= 1.0:
        bad("algorithm.gamma", a.gamma, "in [0, 1]")
    if a.learning_rate.schedule not in ("constant", "paper"):
        bad("algorithm.learning_rate.schedule", a.learning_rate.schedule, "one of constant, paper")
    if a.epsilon.schedule not in ("inverse", "constant", "pathnum"):
        bad("algorithm.epsilon.schedule", a.epsilon.schedule, "one of inverse, constant, pathnum")
    if not 0.0 <= a.epsilon.initial <= 1.0:
        bad("algorithm.epsilon.initial", a.epsilon.initial, "in [0, 1]")
    if a.epsilon.n_min < 0 or a.epsilon.n_max < a.epsilon.n_min:
        bad("algorithm.epsilon.n_max", a.epsilon.n_max, f">= n_min ({a.epsilon.n_min}) >= 0")
    check_switches(a, bad)
    if train is not None:
        if not 1 <= train.max_episodes <= MAX_EPISODES:
            bad("train.max_episodes", train.max_episodes, f"in [1, {MAX_EPISODES:_}] (memory of the records)")
        if train.max_steps is not None and not 1 <= train.max_steps <= MAX_STEPS:
            bad("train.max_steps", train.max_steps, f"in [1, {MAX_STEPS:_}] (memory of a trajectory) or null")
        budget = getattr(train, "max_total_steps", None)
        if budget is not None and not 1 <= budget <= MAX_TOTAL_STEPS:
            bad("train.max_total_steps", budget, "in [1, 2**62] (an int64 step counter) or null")
    if map is not None:
        cost = getattr(map, "diagonal_cost", "1")
        if cost not in ("1", "sqrt2"):
            bad("map.diagonal_cost", cost, "one of 1, sqrt2")
        _check_map_ranges(map, bad)
    if convergence is not None:
        if convergence.patience < 1:
            bad("convergence.patience", convergence.patience, ">= 1")
        criterion = getattr(convergence, "criterion", "length")
        if criterion not in ("length", "identical", "optimal"):
            bad("convergence.criterion", criterion, "one of length, identical, optimal")
    if tracking is not None:
        for key, allowed in (("figures", FIGURES), ("series", SERIES_CHOICES)):
            value = getattr(tracking, key, None) if not hasattr(tracking, "get") else tracking.get(key)
            if value not in allowed:
                bad(f"tracking.{key}", value, "one of " + ", ".join(allowed))


def check_switches(algo: Any, bad: Any) -> None:
    """The ranges of every switch's keys and the pairs of switches that may not run together (`qpp.switches`),
    through bad(key, value, rule)."""
    for sw in SWITCHES:
        node = getattr(algo, sw.node)
        for r in sw.ranges:
            value = getattr(node, r.key)
            if not r.holds(value):
                bad(f"algorithm.{sw.node}.{r.key}", value, r.rule)
    on = switches_on(algo)
    for letter in on:
        sw = by_letter(letter)
        clash = [x for x in sw.excludes if x in on]
        if clash:
            bad(sw.gate_key, sw.on, f"used without {', '.join(clash)}")


def _check_map_ranges(m: Any, bad: Any) -> None:
    """The ranges of MapConfig's generator and perturbation keys (None: not used)."""
    get = m.get if hasattr(m, "get") else (lambda k, d=None: getattr(m, k, d))
    kind = get("kind")
    if kind is not None and kind not in ("maze", "rooms", "random"):
        bad("map.kind", kind, "one of maze, rooms, random")
    lows = {"map.size": (get("size"), 4), "map.seed": (get("seed"), 0), "map.room": (get("room"), 1)}
    perturb = get("perturb")
    if perturb is not None:
        lows.update({"map.perturb.seed": (perturb.seed, 0), "map.perturb.cells": (perturb.cells, 1)})
    for key, (value, low) in lows.items():
        if value is not None and value < low:
            bad(key, value, f">= {low}")
    if get("pair") is not None and not 0 <= get("pair") <= 4:
        bad("map.pair", get("pair"), "in 0..4")
    if get("corridor") is not None and get("corridor") not in (1, 2):
        bad("map.corridor", get("corridor"), "1 or 2")
    if get("density") is not None and not 0.0 <= get("density") <= 0.5:
        bad("map.density", get("density"), "in [0, 0.5]")



@functools.lru_cache(maxsize=1)
def schema_keys() -> tuple[frozenset[str], frozenset[str]]:
    """(every dotted key of the `Config` schema, nodes and leaves; the keys of nodes typed Any, under which any
    key is allowed): what `check_keys` accepts. Computed once (typing.get_type_hints over the schema costs ~1 ms,
    and `check_keys` asks for every key of every job)."""
    keys: set[str] = set()
    free: set[str] = {"hydra"}

    def walk(cls: Any, prefix: str) -> None:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            key = f"{prefix}{f.name}"
            keys.add(key)
            kind = hints.get(f.name, Any)
            args = [a for a in typing.get_args(kind) if a is not type(None)]
            inner = args[0] if typing.get_origin(kind) is typing.Union and len(args) == 1 else kind
            if dataclasses.is_dataclass(inner):
                walk(inner, key + ".")
            elif inner is Any:
                free.add(key)

    walk(Config, "")
    return frozenset(keys), frozenset(free)


def unknown_key_message(key: str) -> str | None:
    """None when `key` (dotted, as typed without +/~) is a schema key or lies under a free node (``experiment``,
    ``hydra``); else "config key K: not a config key" with the closest schema key as a suggestion (difflib)."""
    keys, free = schema_keys()
    if key in keys or key in free or any(key.startswith(f + ".") for f in free):
        return None
    text = f"config key {key}: not a config key"
    close = difflib.get_close_matches(key, sorted(keys), n=1, cutoff=0.6)
    if not close:  # a typo in the node name only: match the node, keep the rest
        head, _, rest = key.partition(".")
        node = difflib.get_close_matches(head, sorted(k for k in keys if "." not in k), n=1, cutoff=0.6)
        if node and rest and f"{node[0]}.{rest}" in keys:
            close = [f"{node[0]}.{rest}"]
    return text + (f"; did you mean `{close[0]}`?" if close else " (see qpp/config/ for the keys)")


def check_keys(cfg: Any) -> None:
    """ConfigError naming the first key of `cfg` (a composed config) that the schema does not have (added with
    ``+key=...``, or by a YAML file), with the closest schema key as a suggestion. A top-level ``hydra`` node
    (Hydra's own config, in a config composed for a job) is not the schema's and is not walked."""
    keys, free = schema_keys()

    def walk(node: Any, prefix: str) -> None:
        if prefix in free or (isinstance(node, DictConfig) and node._is_none()):
            return
        items = node.items_ex(resolve=False) if isinstance(node, DictConfig) else node.items()
        for k, v in items:
            if not prefix and k == "hydra":
                continue
            key = f"{prefix}.{k}" if prefix else str(k)
            leaf = v
            while key not in keys and isinstance(leaf, (DictConfig, dict)) and len(leaf):  # name the key as typed
                first = next(iter(leaf.keys()))
                key, leaf = f"{key}.{first}", leaf[first]
            message = unknown_key_message(key)
            if message is not None:
                raise ConfigError(message)
            if isinstance(v, (DictConfig, dict)):
                walk(v, key)

    walk(cfg, "")
