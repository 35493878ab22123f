"""A variant's readable label (tag ``qpp.variant_label``): ``q``, ``q[alpha=0.25]``, ``sspfq[reading=mid_inverse]``.

The hash `qpp.variant.variant_id` stays a variant's id; the label is what a person reads in the MLflow UI, the
run names and the report. It is a function of a run's flattened params (and the configs in conf/), so a run
logged before labels existed gets the same label as a new run of its variant (`readable_label`).

The rule:

1. The head is the run's ``algorithm.name``: its preset (conf/algorithm/), or an ablation's name
   (conf/ablation/, which renames the preset it applies to).
2. The *reference* is that preset as its experiment composes it: the preset's chain of conf/algorithm/ files,
   the ablation that the head names, the reading and ablation the experiment's defaults choose, and the
   experiment's own settings (e.g. ``train.max_total_steps`` of ``experiment=beyond``); not its sweep. A head
   that is no preset (an ablation's name, or a user's ``algorithm.name=mine``) is compared with every preset
   and takes the closest (fewest differing keys; ties: the experiment's own preset, then by name).
3. The keys of ``algorithm``, ``train``, ``convergence`` whose value differs from the reference follow the
   head in brackets, sorted, ``algorithm.`` left out (``alpha=0.25``, ``train.max_episodes=500``). The map
   (``map.*``, a transfer's source map) is not part of a label: the map has its own tag and column.
4. A reading of conf/reading/ whose every key the run has, at the reading's values, is named instead of its
   keys (``reading=mid_inverse``), first.
5. Short: at most `MOST_PARTS` parts and about `MOST_CHARS` characters in the brackets, each value at most
   `MOST_VALUE` characters; what is cut is said (``+2 more``) and then the variant id's first 6 characters
   follow (``#85d46b``), so that two variants never share a label.

A run of the experiment's own declared config has the plain preset name, ``q``.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["MOST_CHARS", "MOST_PARTS", "default_conf_dir", "format_label", "readable_label", "reference_params"]

MOST_PARTS = 3
"""Parts in a label's brackets before the rest is cut (``+N more #id``)."""
MOST_CHARS = 60
"""Characters in a label's brackets before the rest is cut."""
MOST_VALUE = 24
"""Characters of one value before it is cut (``...``)."""
NOT_LABELLED = ("map.", "experiment.transfer.", "algorithm.name")
"""Variant keys (prefixes) a label leaves out: the map, a transfer's source map, and the head itself."""


def default_conf_dir() -> Path | None:
    """conf/ of the checkout that holds this package, else the installed copy (package ``pipelines.conf``)."""
    here = Path(__file__).resolve().parent.parent / "conf"
    if (here / "config.yaml").is_file():
        return here
    try:
        from importlib.resources import files

        found = Path(str(files("pipelines.conf")))
    except (ImportError, TypeError):
        return None
    return found if (found / "config.yaml").is_file() else None


def _load(path: Path) -> dict[str, Any]:
    from omegaconf import OmegaConf

    node = OmegaConf.to_container(OmegaConf.load(path), resolve=False)
    return node if isinstance(node, dict) else {}


@functools.lru_cache(maxsize=8)
def _group(conf_dir: str, group: str) -> dict[str, dict[str, Any]]:
    """Every config of a group of conf/ as loaded YAML (name -> mapping)."""
    folder = Path(conf_dir) / group
    return {p.stem: _load(p) for p in sorted(folder.glob("*.yaml"))} if folder.is_dir() else {}


def _defaults(node: Mapping[str, Any]) -> list[Any]:
    entries = node.get("defaults") or []
    return list(entries) if isinstance(entries, list) else []


def _chain(conf_dir: str, preset: str, seen: tuple[str, ...] = ()) -> list[dict[str, Any]] | None:
    """The bodies of a preset's files in the order Hydra merges them (parents first); None when a file is
    missing or its defaults list is not the presets' simple form (``- parent``, ``- algorithm_schema``)."""
    presets = _group(conf_dir, "algorithm")
    node = presets.get(preset)
    if node is None or preset in seen:
        return None
    before, after, past_self = [], [], False
    for entry in _defaults(node):
        if entry == "_self_":
            past_self = True
        elif entry == "algorithm_schema":
            continue
        elif isinstance(entry, str):
            parent = _chain(conf_dir, entry, (*seen, preset))
            if parent is None:
                return None
            (after if past_self else before).extend(parent)
        else:
            return None
    body = {k: v for k, v in node.items() if k != "defaults"}
    return [*before, body, *after] if past_self or not _defaults(node) else [*before, *after, body]


def _experiment(conf_dir: str, experiment: str | None) -> tuple[dict[str, Any], dict[str, str], str | None]:
    """(its own settings, its group choices {reading, ablation}, its preset) of conf/experiment/<experiment>."""
    node = _group(conf_dir, "experiment").get(str(experiment)) if experiment else None
    if node is None:
        return {}, {}, None
    choices, preset = {}, None
    for entry in _defaults(node):
        if isinstance(entry, dict):
            for key, value in entry.items():
                group = str(key).removeprefix("override").strip().lstrip("/")
                if group in ("reading", "ablation"):
                    choices[group] = str(value)
                elif group == "algorithm":
                    preset = str(value)
    body = {k: v for k, v in node.items() if k in ("algorithm", "train", "convergence")}
    return body, choices, preset


def _deep_merge(into: dict[str, Any], node: Mapping[str, Any]) -> dict[str, Any]:
    """`node` merged into `into` (in place, mappings key by key, other values replaced, as OmegaConf merges); `into`."""
    for key, value in node.items():
        if isinstance(value, Mapping) and isinstance(into.get(key), dict):
            _deep_merge(into[key], value)
        else:
            into[key] = dict(value) if isinstance(value, Mapping) else value
    return into


@functools.lru_cache(maxsize=256)
def _reference(conf_dir: str, preset: str, ablation: str | None, reading: str | None,
               experiment: str | None) -> dict[str, str] | None:
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from qpp.tracking import flatten_params
    from qpp.variant import structured_schema, variant_params

    chain = _chain(conf_dir, preset)
    if chain is None:
        return None
    body, choices, _ = _experiment(conf_dir, experiment)
    algorithm = [*chain]
    for group, name in (("ablation", ablation or choices.get("ablation")), ("reading", reading or choices.get("reading"))):
        if name:
            node = _group(conf_dir, group).get(name)
            if node is None:
                return None
            algorithm.append({k: v for k, v in node.items() if k != "defaults"})
    merged: dict[str, Any] = {}
    for node in algorithm:
        _deep_merge(merged, node)
    try:
        cfg = OmegaConf.merge(structured_schema(), _deep_merge({"algorithm": merged}, body))
        return variant_params(flatten_params(cfg))
    except OmegaConfBaseException:  # a config that does not fit the schema: no reference
        return None


def reference_params(preset: str, experiment: str | None = None, conf_dir: str | Path | None = None,
                     ablation: str | None = None, reading: str | None = None) -> dict[str, str] | None:
    """The variant params (those that differ from the schema's defaults) of `preset` as `experiment` composes
    it, with `ablation` and `reading` (None: the experiment's own choice); None when conf/ has no such preset."""
    conf = conf_dir or default_conf_dir()
    if conf is None:
        return None
    return _reference(str(conf), preset, ablation, reading, experiment)


def _labelled(diff: Mapping[str, str]) -> dict[str, str]:
    return {k: v for k, v in diff.items() if not k.startswith(NOT_LABELLED)}


def _closest(params: Mapping[str, str], head: str, experiment: str | None, conf: str
             ) -> tuple[str, str | None, dict[str, str]] | None:
    """(preset, ablation, reference) of `head`: its preset's, else the closest of every preset (rule 2)."""
    from qpp.variant import differing

    presets = _group(conf, "algorithm")
    if head in presets:
        ref = _reference(conf, head, None, None, experiment)
        return (head, None, ref) if ref is not None else None
    ablation = next((n for n, node in sorted(_group(conf, "ablation").items()) if node.get("name") == head), None)
    own = _experiment(conf, experiment)[2]
    order = ([own] if own in presets else []) + sorted(p for p in presets if p != own)
    best = None
    for preset in order:
        ref = _reference(conf, preset, ablation, None, experiment)
        if ref is not None:
            n = len(_labelled(differing(params, ref)))
            if best is None or n < best[0]:
                best = (n, preset, ref)
            if n == 0:
                break
    return (best[1], ablation, best[2]) if best is not None else None


def _reading(diff: dict[str, str], found: tuple[str, str | None, dict[str, str]], experiment: str | None,
             conf: str) -> str | None:
    """The reading (rule 4) whose every effect on the reference the run has (the largest such); its keys are
    taken out of `diff`."""
    from qpp.variant import differing

    preset, ablation, ref = found
    matches = []
    for name in sorted(_group(conf, "reading")):
        with_reading = _reference(conf, preset, ablation, name, experiment)
        if with_reading is None:
            continue
        effect = _labelled(differing(with_reading, ref))
        if effect and all(diff.get(k) == v for k, v in effect.items()):
            matches.append((-len(effect), name, effect))
    if not matches:
        return None
    _, name, effect = min(matches)
    for key in effect:
        diff.pop(key)
    return name


def short_key(key: str) -> str:
    """``algorithm.alpha`` -> ``alpha``; the other nodes keep their name (``train.max_episodes``)."""
    return key.removeprefix("algorithm.")


def format_label(head: str, named: list[str], diff: Mapping[str, str], variant: str) -> str:
    """``head[named...,key=value...]`` cut to `MOST_PARTS` parts and `MOST_CHARS` characters (rule 5); `variant` is
    the variant id whose first 6 characters follow a cut."""
    parts, cut = list(named), False
    for key in sorted(diff):
        value = str(diff[key])
        if len(value) > MOST_VALUE:
            value, cut = value[:MOST_VALUE - 3] + "...", True
        parts.append(f"{short_key(key)}={value}")
    if not parts:
        return head
    if len(parts) > MOST_PARTS or len(",".join(parts)) > MOST_CHARS:
        kept: list[str] = []
        for part in parts:
            if len(kept) < MOST_PARTS - 1 and len(",".join([*kept, part])) <= MOST_CHARS - 16:
                kept.append(part)
            else:
                break
        rest = len(parts) - len(kept)
        parts, cut = [*kept, f"+{rest} more"], True
    if cut:
        parts[-1] += f" #{variant[:6]}"
    return f"{head}[{','.join(parts)}]"


def readable_label(params: Mapping[str, Any], conf_dir: str | Path | None = None, preset: str | None = None) -> str:
    """The readable label of the variant of a run's flattened `params` (MLflow params, strings), by the
    module's rule. The experiment is read from ``experiment.name``; `conf_dir` is the conf/ folder to read the
    presets from (None: `default_conf_dir`); `preset` names the head of params without ``algorithm.name``.

    Params without ``algorithm.name`` (runs that logged no config) get their `preset` (or ``unknown``); a head
    that no config of conf/ explains gets ``head[#<id>]``."""
    from qpp.variant import differing, variant_id

    params = {k: str(v) for k, v in params.items() if v is not None}
    head = params.get("algorithm.name") or preset or "unknown"
    if "algorithm.name" not in params:
        return head
    experiment = params.get("experiment.name")
    experiment = None if experiment in (None, "null") else experiment
    conf = conf_dir or default_conf_dir()
    found = _closest(params, head, experiment, str(conf)) if conf is not None else None
    vid = variant_id(params)
    if found is None:
        return f"{head}[#{vid[:6]}]"
    diff = _labelled(differing(params, found[2]))
    reading = _reading(diff, found, experiment, str(conf)) if diff else None
    return format_label(head, [f"reading={reading}"] if reading else [], diff, vid)
