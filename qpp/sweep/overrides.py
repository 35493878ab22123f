"""What a sweep's overrides expand to: its number of jobs, the names it gives folders, a folder of maps.

A sweep's overrides are its config's ``hydra.sweeper.params``, then the command line's. Parsed with Hydra's
public override parser (`hydra.core.override_parser`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from qpp.config import ConfigError
from qpp.config.bounds import MAX_JOBS, MAX_WORKERS
from qpp.run.checks import NAME_KEYS, check_name, check_names

MAPS_DIR_KEPT = ("map.moves", "map.diagonal_cost", "map.scen_sample")
"""Map keys of a sweep that `expand_maps_dir` keeps (every other ``map``/``map.*`` override is replaced)."""


def _sweeper_is(config: DictConfig, *names: str) -> bool:
    return str(config.hydra.sweeper.get("_target_", "")).endswith(names)


def _arguments(config: DictConfig) -> list[str]:
    params = config.hydra.sweeper.get("params") or {}
    return [f"{k}={v}" for k, v in params.items()] + list(config.hydra.overrides.task)


def count_jobs(config: DictConfig) -> int | None:
    """Number of jobs the basic (or qpp) sweeper will launch (config sweep params + command line), or None."""
    try:
        if not _sweeper_is(config, "BasicSweeper", "QppSweeper"):
            return None
        from hydra.core.override_parser.overrides_parser import OverridesParser

        args = _arguments(config)
        if _sweeper_is(config, "QppSweeper"):
            args = expand_maps_dir(config, args)
        sizes: dict[str, int] = {}
        for override in OverridesParser.create().parse_overrides(args):
            key = override.get_key_element()
            sizes[key] = len(list(override.sweep_string_iterator())) if override.is_sweep_override() else 1
        return math.prod(sizes.values())
    except Exception:  # noqa: BLE001 - a progress total is a nicety
        return None


def _sweep_size(override: Any) -> int:
    """How many values a parsed override sweeps over, counted without listing a range."""
    if not override.is_sweep_override():
        return 1
    value = override.value()
    if type(value).__name__ == "RangeSweep":
        step = value.step or 1
        return max(0, math.ceil((value.stop - value.start) / step))
    return len(list(override.sweep_string_iterator()))


def check_sweep_size(config: DictConfig) -> None:
    """ConfigError (one line) for a sweep of more than `MAX_JOBS` jobs (its config's params and the command line;
    ranges counted, not listed), before the sweeper lists them."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    try:
        parsed = OverridesParser.create().parse_overrides(_arguments(config))
    except Exception:  # noqa: BLE001 - Hydra reports a bad override itself
        return
    sizes = {o.get_key_element(): _sweep_size(o) for o in parsed}
    total = math.prod(sizes.values())
    if total > MAX_JOBS:
        biggest = max(sizes, key=lambda k: sizes[k])
        raise ConfigError(f"the sweep has {total:_} jobs ({biggest}: {sizes[biggest]:_} values): at most "
                          f"{MAX_JOBS:_} (split it into several sweeps)")


def check_launcher(config: DictConfig) -> None:
    """ConfigError for a joblib launcher's ``hydra.launcher.n_jobs`` that joblib cannot start workers with: 0, not
    an integer, beyond `MAX_WORKERS`, or below -(cores)."""
    launcher = config.hydra.get("launcher") or {}
    if "n_jobs" not in launcher:
        return
    n = launcher.get("n_jobs")
    cores = os.cpu_count() or 1
    if isinstance(n, bool) or not isinstance(n, int) or n == 0 or not -cores <= n <= MAX_WORKERS:
        raise ConfigError(f"config key hydra.launcher.n_jobs={n!r}: must be an integer in [1, {MAX_WORKERS}] "
                          f"(workers), or in [-{cores}, -1] (all {cores} cores but |n| - 1)")


def check_sweep_names(config: DictConfig) -> None:
    """`check_names` on the sweep config and on every value the sweep gives a key of NAME_KEYS (before Hydra
    makes any job folder from them)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    check_names(config)
    try:
        parsed = OverridesParser.create().parse_overrides(_arguments(config))
    except Exception:  # noqa: BLE001 - Hydra reports bad overrides itself
        return
    for override in parsed:
        key = override.key_or_group
        if key not in NAME_KEYS:
            continue
        try:
            values = list(override.sweep_iterator()) if override.is_sweep_override() else [override.value()]
        except Exception:  # noqa: BLE001 - glob() and other sweeps that need the config loader
            continue
        for value in values:
            check_name(key, getattr(value, "text", value))


def check_maps_dir(config: DictConfig, multirun: bool) -> None:
    """ConfigError for a ``maps.dir`` that the sweep cannot expand (missing, empty, a map without its .scen;
    `expand_maps_dir`), or that is given to a single run or another sweeper."""
    folder = OmegaConf.select(config, "maps.dir", default=None)
    if not folder:
        return
    if not multirun:
        raise ConfigError(f"config key maps.dir={folder}: a folder of maps is a sweep: add -m "
                          "(e.g. -m experiment=generalisation maps.dir=...)")
    if not _sweeper_is(config, "QppSweeper"):
        raise ConfigError(f"config key maps.dir={folder}: needs qpp's sweeper (hydra/sweeper=qpp, the default)")
    expand_maps_dir(config, [])


def _quote(text: str) -> str:
    """A Hydra override value quoted (single quotes; backslashes and quotes escaped)."""
    return "'" + text.replace("\\", "\\\\").replace("'", "\\'") + "'"


def expand_maps_dir(config: Any, arguments: Sequence[str]) -> list[str]:
    """The sweep's overrides (``key=value`` strings: params, then the command line) for a set ``maps.dir``.

    ``maps.dir=DIR`` replaces every ``map``/``map.*`` override but `MAPS_DIR_KEPT` by ``map=movingai_dir``
    (conf/map/movingai_dir.yaml) and a ``map.file`` sweep over DIR's ``*.map`` files (sorted by name), each
    with its ``<file>.scen``; a ``map.pair`` sweep (the generated maps' start-goal pairs) becomes
    ``map.scen_sample`` over the same values, and without either the sweep takes scen_sample 0..4. Without
    ``maps.dir`` the arguments are returned unchanged. A missing or empty folder, or a map without its
    scenario file, is a one-line ConfigError.
    """
    folder = OmegaConf.select(config, "maps.dir", default=None) if config is not None else None
    if not folder:
        return list(arguments)
    root = Path(str(folder)).expanduser()
    if not root.is_dir():
        raise ConfigError(f"config key maps.dir={folder}: no such folder")
    files = sorted(p for p in root.glob("*.map") if p.is_file())
    if not files:
        raise ConfigError(f"config key maps.dir={folder}: no .map files in the folder")
    for path in files:
        if not Path(f"{path}.scen").is_file():
            raise ConfigError(f"config key maps.dir={folder}: {path.name} has no scenario file {path.name}.scen "
                              "beside it")
    kept, pair = [], None
    for arg in arguments:
        key = arg.split("=", 1)[0].lstrip("+~")
        if key == "map.pair":
            pair = arg.split("=", 1)[1]
        elif key in MAPS_DIR_KEPT or not (key == "map" or key.startswith("map.")):
            kept.append(arg)
    if not any(a.split("=", 1)[0] == "map.scen_sample" for a in kept):
        kept.append(f"map.scen_sample={pair if pair is not None else 'range(0,5)'}")
    files_arg = ",".join(_quote(str(p.resolve())) for p in files)
    # an experiment's own map values (a generated map's kind, ...) are merged after the map group: cleared here
    cleared = [f"map.{k}=null" for k in ("layout", "random", "kind", "perturb")]
    return ["map=movingai_dir", f"map.file={files_arg}", *cleared, *kept]
