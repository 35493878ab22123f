"""What the rest of qpp reads off `qpp.switches.SWITCHES`: which switches a config or a run's params turn on
(`switches_on`, `is_on`), its information class (`information_class`), the report's per-switch keys (`run_keys`),
the ablation ladder and leave-one-out members (`ladder`, `leave_one_out`), the kernels' warm-up overrides
(`warmup_overrides`) and the keys the golden records do not know (`added_params`).

Values are compared as MLflow stores params (``true``, ``paper``), so every function takes a config (the full
config, or its ``algorithm`` node: OmegaConf, dataclass or namespace) or a run's flattened params (``{"algorithm
.apf.enabled": "true", ...}``, with or without the ``params.`` prefix of a runs table); a key a run lacks (an
older schema) has its default. `qpp.switches` re-exports each of them.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping
from typing import Any

from qpp.switches import CLASSES, SWITCHES, Switch, _text, by_letter

__all__ = ["added_params", "information_class", "is_on", "ladder", "leave_one_out", "run_keys", "switches_on",
           "warmup_overrides"]


@functools.lru_cache(maxsize=1)
def _defaults() -> dict[str, Any]:
    """{dotted key under algorithm: default} of the algorithm schema."""
    from qpp.config.algorithm import AlgorithmConfig

    out: dict[str, Any] = {}

    def walk(obj: Any, prefix: str) -> None:
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                walk(value, f"{prefix}{f.name}.")
            else:
                out[prefix + f.name] = value

    walk(AlgorithmConfig(), "")
    return out


def _reader(cfg_or_params: Any):
    """get(key under algorithm) -> the value as a param's text, for a config, an algorithm node or flat params."""
    defaults = _defaults()
    if isinstance(cfg_or_params, Mapping) and any("." in str(k) for k in cfg_or_params):
        flat = cfg_or_params

        def get(key: str) -> str:
            for name in (f"algorithm.{key}", f"params.algorithm.{key}"):
                value = flat.get(name)
                if value is not None and value == value:  # NaN: the runs table's missing param
                    return _text(value)
            return _text(defaults[key])

        return get
    node = cfg_or_params
    algo = _attr(node, "algorithm")
    node = algo if algo is not None else node

    def get_node(key: str) -> str:
        value: Any = node
        for part in key.split("."):
            value = _attr(value, part)
            if value is None:
                return _text(defaults[key])
        return _text(value)

    return get_node


def _attr(node: Any, name: str) -> Any:
    return node.get(name) if isinstance(node, Mapping) else getattr(node, name, None)


def is_on(switch: Switch, cfg_or_params: Any, _get=None) -> bool:
    """Whether `switch` (and every switch it requires) is on in the config or params."""
    get = _get or _reader(cfg_or_params)
    return get(f"{switch.node}.{switch.gate}") == _text(switch.on) and all(
        is_on(by_letter(r), cfg_or_params, get) for r in switch.requires)


def switches_on(cfg_or_params: Any) -> list[str]:
    """The letters of the switches on, in `SWITCHES`' order."""
    get = _reader(cfg_or_params)
    return [s.letter for s in SWITCHES if is_on(s, cfg_or_params, get)]


def information_class(cfg_or_params: Any) -> str:
    """The run's information class (`CLASSES`): the highest among its switches' (docs/readings.md §9)."""
    get = _reader(cfg_or_params)
    rank = 0
    for s in SWITCHES:
        if not is_on(s, cfg_or_params, get):
            continue
        cls = s.information
        for key, value, higher in s.information_if:
            if get(key) == _text(value):
                cls = max(cls, higher, key=CLASSES.index)
        rank = max(rank, CLASSES.index(cls))
    return CLASSES[rank]


def run_keys() -> list[tuple[str, str, str, str]]:
    """(dotted key, label, its switch's gate key, the gate's "on" text) of every switch's listed keys."""
    return [(f"algorithm.{s.node}.{key}", label, s.gate_key, _text(s.on)) for s in SWITCHES for key, label in s.run_keys]


def ladder(base: str) -> list[tuple[str, str, str, str, bool]]:
    """The ladder's rungs after the `base` rung, in order: (preset, label, switches, parent, side); a rung's parent
    is the last rung before it that is not a side branch."""
    rungs, parent = [], base
    for s in sorted((s for s in SWITCHES if s.ladder), key=lambda s: s.ladder.position):
        rungs.append((s.ladder.preset, f"{s.ladder.position:02d} +{s.letter}", s.ladder.switches, parent, s.ladder.side))
        if not s.ladder.side:
            parent = s.ladder.preset
    return rungs


def leave_one_out() -> list[tuple[str, str, str]]:
    """The leave-one-out members after the full one: (preset, label, switches), in `SWITCHES`' order."""
    return [(f"loo_no_{s.letter}", f"-{s.letter}", f"without {s.letter} ({s.loo})") for s in SWITCHES if s.loo]


def _overrides(s: Switch) -> dict[str, dict[str, Any]]:
    """The algorithm overrides that turn `s` on (with the switches it requires and its warm-up values)."""
    out: dict[str, dict[str, Any]] = {}
    for r in s.requires:
        for node, values in _overrides(by_letter(r)).items():
            out.setdefault(node, {}).update(values)
    out.setdefault(s.node, {}).update({s.gate: s.on, **s.warmup})
    return out


def _conflict(a: Switch, b: Switch) -> bool:
    return (a.letter in b.excludes or b.letter in a.excludes
            or (a.node, a.gate) == (b.node, b.gate) and a.on != b.on)


def warmup_overrides() -> list[dict[str, dict[str, Any]]]:
    """Algorithm overrides that together turn every switch on: as few as the switches' conflicts allow (each
    switch joins the first that it can run with)."""
    groups: list[list[Switch]] = []
    for s in SWITCHES:
        group = next((g for g in groups if not any(_conflict(s, t) for t in g)), None)
        if group is None:
            groups.append(group := [])
        group.append(s)
    merged = []
    for g in groups:
        out: dict[str, dict[str, Any]] = {}
        for s in g:
            for node, values in _overrides(s).items():
                out.setdefault(node, {}).update(values)
        merged.append(out)
    return merged


def added_params() -> dict[str, Any]:
    """{dotted key: default} of every key of the switches that the golden records do not know (`Switch.recorded`)."""
    nodes = {s.node for s in SWITCHES if not s.recorded}
    return {f"algorithm.{k}": v for k, v in _defaults().items() if k.split(".", 1)[0] in nodes}
