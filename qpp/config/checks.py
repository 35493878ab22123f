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

from qpp.config.bounds import BOUNDS, MAX_EPISODES, MAX_STEPS, MAX_TOTAL_STEPS, check_bounds  # noqa: F401
from qpp.config.schema import FIGURES, SERIES_CHOICES, Config
from qpp.errors import QppError
from qpp.switches import SWITCHES, by_letter, switches_on


class ConfigError(QppError, ValueError):
    """A user's mistake in a config: one line naming the key."""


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
    """Raise ConfigError naming the first key whose value is out of range: every numeric key outside its bound
    (`qpp.config.bounds.BOUNDS`, and a switch's keys their descriptor's `qpp.switches.Range`), every choice, and the
    rules between keys (the map loader checks the rest of a map; `tracking`: its choices)."""

    def bad(key: str, value: Any, rule: str) -> None:
        raise ConfigError(f"config key {key}={value!r}: must be {rule}")

    a = algo
    check_bounds({"algorithm": algo, "train": train, "convergence": convergence, "map": map}, BOUNDS, ConfigError)
    if a.learning_rate.schedule not in ("constant", "paper"):
        bad("algorithm.learning_rate.schedule", a.learning_rate.schedule, "one of constant, paper")
    if a.epsilon.schedule not in ("inverse", "constant", "pathnum"):
        bad("algorithm.epsilon.schedule", a.epsilon.schedule, "one of inverse, constant, pathnum")
    check_switches(a, bad)
    if a.epsilon.n_max < a.epsilon.n_min:
        bad("algorithm.epsilon.n_max", a.epsilon.n_max, f">= n_min ({a.epsilon.n_min})")
    if map is not None:
        cost = getattr(map, "diagonal_cost", "1")
        if cost not in ("1", "sqrt2"):
            bad("map.diagonal_cost", cost, "one of 1, sqrt2")
        kind = map.get("kind") if hasattr(map, "get") else getattr(map, "kind", None)
        if kind is not None and kind not in ("maze", "rooms", "random"):
            bad("map.kind", kind, "one of maze, rooms, random")
    if convergence is not None:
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
