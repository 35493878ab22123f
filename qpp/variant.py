"""Variants: what a run computes apart from its seed (tags ``qpp.variant`` and ``qpp.overrides``).

A run's *variant* is its resolved ``algorithm``, ``map``, ``train`` and ``convergence`` config (and a transfer
experiment's source map, ``experiment.transfer``), without the seed, the tracking and Hydra settings and
``rerun``. `variant_id` hashes the keys of the flattened config (`qpp.tracking.flatten_params`) whose value
differs from the schema's default (`qpp.config`): a config field added later with its default (every new switch
is off by default) leaves the id of every older run as it was, and a run logged before that field existed reads
the same from its params. It hashes the maps' contents too (`maps_digest`: `qpp.maps.Grid.digest`, the digest
the run key holds, tags ``qpp.map_digest`` and ``qpp.source_map_digest``), so a map file edited between two runs
makes two variants; a run logged before those tags existed has an unknown digest and the id of its params alone.

* The training pipeline tags every run with ``qpp.variant`` (`variant_id`) and ``qpp.overrides`` (the overrides
  as typed that change the config from what the experiment declares, `typed_overrides`), and a sweep that writes
  other variants into a paper experiment warns once before its first job (`sweep_warning`).
* The report reads each run's variant from its params, compares it with the experiment's declared variants
  (`declared_variants`: the experiment config composed with each of its declared config-group and value
  choices, as its sweep would), and names a variant by its preset and the keys that differ (`label`).
* Every run is tagged ``qpp.variant_label``, its readable label (`readable_label`, ``q[alpha=0.25]``; the rule is
  in `qpp.variant_label`).
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["PAPER_EXPERIMENTS", "config_maps_digest", "declared_values", "declared_variants", "differing",
           "is_variant_key", "label", "maps_digest", "readable_label", "schema_defaults", "sweep_warning",
           "typed_overrides", "variant_id", "variant_params"]

VARIANT_ROOTS = ("algorithm", "map", "train", "convergence")
"""Config nodes that make a variant (besides ``experiment.transfer``, the transfer experiment's source map)."""

PAPER_EXPERIMENTS = ("table1", "table2", "table3", "table4", "ablation_ladder", "ablation_loo")
"""Experiments the report publishes as the paper's tables and ablations: a sweep that writes other variants into
one of them is warned before its first job."""

NOT_VARIANT_OVERRIDES = ("seed", "experiment", "rerun", "tracking", "hydra")
"""Override keys (or their first part) that never change a variant."""

ID_CHARS = 12
"""Hex characters of a variant id."""


def is_variant_key(key: str) -> bool:
    """True for a flattened config key that is part of the variant (see the module doc)."""
    return key.split(".", 1)[0] in VARIANT_ROOTS or key.startswith("experiment.transfer.")


@functools.lru_cache(maxsize=1)
def structured_schema() -> Any:
    """The schema's config with every default (``qpp.config.Config`` as an OmegaConf structured config), once."""
    from omegaconf import OmegaConf

    from qpp.config import Config

    return OmegaConf.structured(Config)


@functools.lru_cache(maxsize=1)
def schema_defaults() -> dict[str, str]:
    """The schema's default of every variant key, flattened as run params are (``qpp.config.Config``)."""
    from qpp.tracking import flatten_params

    return {k: v for k, v in flatten_params(structured_schema()).items() if is_variant_key(k)}


def variant_params(params: Mapping[str, Any]) -> dict[str, str]:
    """The variant keys of flattened `params` whose value differs from the schema default (a missing key is
    its default)."""
    defaults = schema_defaults()
    return {k: str(v) for k, v in params.items()
            if v is not None and is_variant_key(k) and defaults.get(k) != str(v)}


def maps_digest(map_digest: str | None, source_digest: str | None = None) -> str | None:
    """The contents of a run's maps as one text: the map's digest, and a transfer run's source map's after a
    ``/``; None when the map's is unknown (a run logged before the digest tags)."""
    if not map_digest:
        return None
    return f"{map_digest}/{source_digest}" if source_digest else str(map_digest)


def variant_id(params: Mapping[str, Any], maps: str | None = None) -> str:
    """Short sha256 of `variant_params` (canonical JSON) and the maps' contents (`maps_digest`; None: unknown,
    the params alone): equal for two runs that compute the same but for the seed."""
    items: list[Any] = sorted(variant_params(params).items())
    if maps:
        items.append(["maps", maps])
    text = json.dumps(items, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:ID_CHARS]


def config_maps_digest(cfg: Mapping[str, Any]) -> str | None:
    """`maps_digest` of a plain resolved config's maps (loaded as the run key loads them); None when its map does
    not load."""
    from qpp.maps import content_keyed

    keyed = content_keyed(cfg)
    transfer = (keyed.get("experiment") or {}).get("transfer") if isinstance(keyed.get("experiment"), Mapping) else None
    source = transfer.get("source") if isinstance(transfer, Mapping) else None
    return maps_digest((keyed.get("map") or {}).get("digest"),
                       source.get("digest") if isinstance(source, Mapping) else None)


def differing(params: Mapping[str, Any], reference: Mapping[str, Any]) -> dict[str, str]:
    """The variant keys whose value in `params` differs from `reference` (both flattened; missing = default):
    key -> the value in `params`."""
    mine, ref = variant_params(params), variant_params(reference)
    defaults = schema_defaults()
    return {k: mine.get(k, defaults.get(k, "null")) for k in sorted(set(mine) | set(ref)) if mine.get(k) != ref.get(k)}


def readable_label(params: Mapping[str, Any], conf_dir: str | Path | None = None, preset: str | None = None) -> str:
    """The readable label of the variant of a run's flattened `params` (``q``, ``q[alpha=0.25]``,
    ``sspfq[reading=mid_inverse]``): `qpp.variant_label.readable_label`, where the rule is."""
    from qpp.variant_label import readable_label as label_of

    return label_of(params, conf_dir=conf_dir, preset=preset)


def short_key(key: str) -> str:
    """``algorithm.alpha`` -> ``alpha``; other nodes keep their name (``train.max_episodes``)."""
    return key.removeprefix("algorithm.")


def label(preset: str, diff: Mapping[str, str], most: int = 4) -> str:
    """A variant's name: its preset and the keys that differ, e.g. ``q (alpha=0.25)``."""
    keys = [k for k in diff if k != "algorithm.name"]
    if not keys:
        return preset
    parts = [f"{short_key(k)}={diff[k]}" for k in keys[:most]]
    if len(keys) > most:
        parts.append(f"+{len(keys) - most} more")
    return f"{preset} ({', '.join(parts)})"


# --------------------------------------------------------------------------------------------------
# Overrides as typed


def _key_of(override: str) -> tuple[str, str]:
    """(key without +/++/~, value text) of one override as typed."""
    key, _, value = override.partition("=")
    return key.lstrip("+~"), value


def _never_variant(key: str) -> bool:
    head = key.split("@", 1)[0].split("/", 1)[0].split(".", 1)[0]
    return head in NOT_VARIANT_OVERRIDES


def declared_values(params: Mapping[str, Any] | None) -> dict[str, set[str]]:
    """An experiment's declared sweep (``hydra.sweeper.params``) as key -> the set of its values (strings)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    out: dict[str, set[str]] = {}
    if not params:
        return out
    parser = OverridesParser.create()
    for key, value in params.items():
        try:
            override = parser.parse_override(f"{key}={value}")
            values = (list(override.sweep_string_iterator()) if override.is_sweep_override()
                      else [override.get_value_element_as_str()])
        except Exception:  # noqa: BLE001 - glob() and others that need the config loader: no declared values
            continue
        out[str(key)] = {str(v) for v in values}
    return out


def typed_overrides(overrides: Iterable[str] | None, declared: Mapping[str, set[str]]) -> list[str]:
    """The overrides as typed that may change the variant from the experiment's declaration: every override
    but the seed, the experiment, tracking, Hydra and rerun settings, and the declared choices (a value the
    experiment's sweep declares for that key)."""
    kept = []
    for override in overrides or ():
        key, value = _key_of(override)
        if _never_variant(key):
            continue
        if key in declared and value in declared[key]:
            continue
        kept.append(override)
    return kept


def _sweep_values(override: Any) -> list[str]:
    try:
        if override.is_sweep_override():
            return [str(v) for v in override.sweep_string_iterator()]
        return [override.get_value_element_as_str()]
    except Exception:  # noqa: BLE001 - glob() and the like: compared as typed
        return [override.input_line.partition("=")[2]]


def sweep_warning(experiment: str, task_overrides: Sequence[str], params: Mapping[str, Any] | None) -> str | None:
    """The warning of a sweep into paper experiment `experiment` whose command line (`task_overrides`) makes
    variants other than the declared ones (`params`: its ``hydra.sweeper.params``); None when it makes none."""
    if experiment not in PAPER_EXPERIMENTS:
        return None
    from hydra.core.override_parser.overrides_parser import OverridesParser

    declared = declared_values(params)
    keys: list[str] = []
    try:
        parsed = OverridesParser.create().parse_overrides(list(task_overrides))
    except Exception:  # noqa: BLE001 - Hydra reports a bad override itself
        return None
    for override in parsed:
        key = override.get_key_element().lstrip("+~")
        if _never_variant(key):
            continue
        values = [v for v in _sweep_values(override) if v not in declared.get(key, ())]
        if values:
            keys.append(f"{override.input_line.partition('=')[0]}={','.join(values)}")
    if not keys:
        return None
    first = keys[0].lstrip("+~").partition("=")[0].split("@", 1)[0].split(".")[-1].replace("/", "_")
    return (f"warning: this sweep writes variants that the paper experiment '{experiment}' does not declare "
            f"({', '.join(keys)}); the report keeps them apart from its tables. To write them elsewhere, add "
            f"tracking.experiment={experiment}_{first} (any name)")


# --------------------------------------------------------------------------------------------------
# An experiment's declared variants (for the report)


def _parse_value(text: str) -> Any:
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


@functools.lru_cache(maxsize=64)
def declared_variants(experiment: str, conf_dir: str) -> dict[str, dict[str, str]] | None:
    """variant id -> flattened config of every variant that `experiment`'s sweep declares (each combination
    of its ``hydra.sweeper.params`` but the seed), composed from `conf_dir` as the sweep would, each under its
    id with the maps' contents of today (`config_maps_digest`) and its id without (a run of unknown digest);
    None when conf/experiment/<experiment>.yaml does not exist or cannot be composed."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from omegaconf import OmegaConf, open_dict

    from qpp.config import register_configs
    from qpp.tracking import flatten_params

    if not (Path(conf_dir) / "experiment" / f"{experiment}.yaml").is_file():
        return None
    conf_dir = str(Path(conf_dir).absolute())
    register_configs()
    outer = GlobalHydra.instance().hydra  # inside a Hydra app (pipelines.report): put it back afterwards
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(conf_dir), version_base="1.3"):
            head = compose(config_name="config", overrides=[f"experiment={experiment}"], return_hydra_config=True)
            axes = [(k, sorted(v)) for k, v in declared_values(head.hydra.sweeper.get("params")).items()
                    if k != "seed"]
            groups = [(k, v) for k, v in axes if (Path(conf_dir) / k.split("@", 1)[0]).is_dir()]
            values = [(k, v) for k, v in axes if (k, v) not in groups]
            found: dict[str, dict[str, str]] = {}
            for choice in itertools.product(*[[f"{k}={x}" for x in v] for k, v in groups]):
                base = compose(config_name="config", overrides=[f"experiment={experiment}", *choice])
                for setting in itertools.product(*[[(k, x) for x in v] for k, v in values]):
                    cfg = base.copy()
                    with open_dict(cfg):
                        for key, text in setting:
                            OmegaConf.update(cfg, key, _parse_value(text), merge=False)
                    params = flatten_params(cfg)
                    found[variant_id(params)] = params  # runs logged before the digest tags
                    found[variant_id(params, config_maps_digest(OmegaConf.to_container(cfg, resolve=True)))] = params
    except Exception:  # noqa: BLE001 - an experiment config that does not compose declares nothing we can use
        return None
    finally:
        GlobalHydra.instance().clear()
        if outer is not None:
            GlobalHydra.instance().initialize(outer)
    return found
