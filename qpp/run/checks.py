"""The checks of a job before it runs: its config's values, its maps, the names that become folder names,
and the folders it writes to.

`check_config` is every check that needs no store (qpp's sweeper runs it on every job of a sweep before the
first starts); `check_values` is its part that needs no map, and `load_maps` the part that loads them.
"""

from __future__ import annotations

import errno
import os
import re
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from qpp.config import ConfigError, check_finite, check_keys, check_ranges
from qpp.config.bounds import BOUNDS, check_bound
from qpp.console import error_text
from qpp.errors import QppError
from qpp.maps import Grid, load_map


class DivergedError(QppError, ArithmeticError):
    """A run's Q table turned NaN or infinite during training: the run ends FAILED with this line as its reason
    (exit status 1: the config passed every check, the learning diverged)."""

    exit_code = 1

    def __init__(self, message: str, run_id: str | None = None):
        super().__init__(message)
        self.run_id = run_id


def check_q_finite(q_table: Any, phase: str = "") -> None:
    """DivergedError naming how many of the Q table's values are NaN or infinite, if any."""
    import numpy as np

    q = np.asarray(q_table, dtype=float)
    bad = ~np.isfinite(q)
    if bad.any():
        where = f" of the {phase}" if phase else ""
        raise DivergedError(f"the Q table{where} turned non-finite during training ({int(np.isnan(q).sum())} NaN, "
                            f"{int(np.isinf(q).sum())} infinite of {q.size} values): the rewards, gains or discount "
                            "make the values diverge")


class OutputError(QppError, RuntimeError):
    """A folder the run writes to (Hydra output folder, sweep folder, artifact root) is read-only, full or not a
    folder: one line naming it. Found before the run: no MLflow run; found during the run: the run ends FAILED and
    the exception carries its ``run_id``."""

    def __init__(self, message: str, run_id: str | None = None):
        super().__init__(message)
        self.run_id = run_id


FOLDER_ERRNOS = frozenset(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EROFS", "EACCES", "EPERM", "ENOTDIR",
                                                       "EEXIST", "EISDIR", "ENOENT", "EFBIG") if hasattr(errno, n))
"""errno values that mean "this folder cannot take the files" (full, read-only, not a folder), not a bug."""

NAME_KEYS = ("algorithm.name", "map.name", "experiment.name")
"""Config names that Hydra puts into folder names (hydra.run.dir, hydra.sweep.dir and .subdir in conf/)."""

_SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,99}")


def check_config(cfg: DictConfig, maps: Callable[[Any], Grid] = load_map,
                 hydra: Any = None) -> tuple[Grid, Grid | None]:
    """Every check of a job's config that needs no store: `check_values`, then `load_maps` (with `maps`);
    returns (map, source map or None). Raises ConfigError or MapError. `hydra` is the job's Hydra config
    (the map's config-file name; `load_maps`)."""
    check_values(cfg)
    return load_maps(cfg, maps, hydra)


def check_values(cfg: DictConfig) -> None:
    """Names, unknown keys, finite floats, ranges and the seed of a job's config; ConfigError otherwise."""
    try:
        check_names(cfg)
        check_keys(cfg)
        check_finite({k: OmegaConf.to_container(v, resolve=True) if isinstance(v, DictConfig) else v
                      for k, v in ((k, cfg[k]) for k in cfg if k not in ("hydra", "tracking"))})
        check_ranges(cfg.algorithm, cfg.train, cfg.convergence, cfg.map, cfg.tracking)
        check_bound("seed", cfg.seed, BOUNDS["seed"], ConfigError)
    except OmegaConfBaseException as e:
        raise ConfigError(error_text(e)) from None


def load_maps(cfg: DictConfig, maps: Callable[[Any], Grid] = load_map, hydra: Any = None) -> tuple[Grid, Grid | None]:
    """The job's map and its transfer source (None for ordinary runs), loaded with `maps`; ConfigError for a
    transfer source missing or of another size than the map, MapError for a bad map."""
    node = _hydra_node(cfg, hydra)
    try:
        grid = maps(_named_map(cfg.map, _map_choice(node, "map"), node))
        transfer = _transfer_cfg(cfg)
        if transfer is None:
            return grid, None
        if not hasattr(transfer, "get") or transfer.get("source") is None:
            raise ConfigError("config key experiment.transfer: must hold a map config as 'source' "
                              "(e.g. defaults: - /map@experiment.transfer.source: env1)")
        group = "map@experiment.transfer.source"
        source = maps(_named_map(transfer.source, _map_choice(node, group), node))
        if source.blocked.shape != grid.blocked.shape or source.moves != grid.moves:
            raise ConfigError(
                f"config key experiment.transfer.source: the source map {source.name} "
                f"({source.H} x {source.W}, {source.moves} moves) must match the map {grid.name} "
                f"({grid.H} x {grid.W}, {grid.moves} moves) so that its Q table carries over"
            )
    except OmegaConfBaseException as e:
        raise ConfigError(error_text(e)) from None
    return grid, source


def _transfer_cfg(cfg: Any) -> Any:
    experiment = cfg.get("experiment")
    if experiment is None or not hasattr(experiment, "get"):
        return None
    return experiment.get("transfer")


def _hydra_node(cfg: Any, hydra: Any) -> Any:
    """The job's Hydra config: `hydra` if given, else the config's own ``hydra`` node, else Hydra's (in a job)."""
    if hydra is not None:
        return hydra
    try:
        if "hydra" in cfg:
            return cfg.hydra
        from hydra.core.hydra_config import HydraConfig

        return HydraConfig.get() if HydraConfig.initialized() else None
    except Exception:  # noqa: BLE001 - no Hydra context (library use, tests)
        return None


def _map_choice(node: Any, group: str) -> str | None:
    """The conf/map/ file (stem) Hydra chose for `group` ("map", or a package such as the transfer source's),
    from the job's Hydra config `node` (None: no Hydra context)."""
    try:
        return node.runtime.choices.get(group) if node is not None else None
    except Exception:  # noqa: BLE001 - a Hydra config without choices: the config's own name
        return None


def _named_map(map_cfg: Any, stem: str | None, node: Any) -> Any:
    """`map_cfg`, named after its config file's stem when it carries the name of another map config of the app's
    own configs (a copy of conf/map/env1.yaml whose ``name: env1`` was not edited runs as its own file's name)."""
    name = map_cfg.get("name")
    if not stem or not name or name == stem or not _is_app_config(node, "map", str(name)):
        return map_cfg
    renamed = map_cfg.copy()
    renamed.name = stem
    return renamed


def _is_app_config(node: Any, group: str, name: str) -> bool:
    """Whether the app's primary config folder (the ``main`` entry of the search path in the job's Hydra config
    `node`: a folder or a package, chosen by the entry point) holds ``<group>/<name>.yaml``."""
    try:
        sources = list(node.runtime.config_sources) if node is not None else []
    except Exception:  # noqa: BLE001 - a Hydra config without its sources
        return False
    for source in sources:
        if source.get("provider") != "main":
            continue
        if source.get("schema") == "file":
            return (Path(str(source.path)) / group / f"{name}.yaml").is_file()
        if source.get("schema") == "pkg":
            from importlib.resources import files

            try:
                return files(str(source.path).replace("/", ".")).joinpath(group, f"{name}.yaml").is_file()
            except (ImportError, TypeError, ValueError):
                return False
    return False


def check_name(key: str, value: Any) -> None:
    """ConfigError unless `value` (a config name that becomes part of a folder name) is a safe file-name part."""
    if value is None:
        return
    if not isinstance(value, str) or not _SAFE_NAME.fullmatch(value):
        raise ConfigError(f"config key {key}={value!r}: must be 1-100 letters, digits, '.', '_', '+' or '-', "
                          "starting with a letter or digit (it names the run's folder)")


def check_names(cfg: Any) -> None:
    """`check_name` on each of NAME_KEYS that `cfg` sets (missing keys and nulls are fine)."""
    for key in NAME_KEYS:
        check_name(key, OmegaConf.select(cfg, key, default=None, throw_on_missing=False))


def check_writable(folder: str | Path, what: str) -> Path:
    """Create `folder` and write (then remove) a small file in it; OutputError naming it if that fails.

    Finds a read-only, full or permission-denied folder, or a file in the way, before any run is created.
    """
    folder = Path(folder).expanduser().absolute()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(prefix=".qpp-write-check-", dir=folder)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(b"\0" * 4096)
        finally:
            os.unlink(name)
    except OSError as e:
        raise OutputError(f"cannot write to the {what} {folder}: {e.strerror or e}") from None
    return folder


def local_folder(uri: str | None) -> Path | None:
    """The folder of a local artifact location (``file://`` URI or plain path), else None (any other scheme, also
    a server's proxied ``mlflow-artifacts:/1``, which has no ``//``)."""
    if not uri:
        return None
    from urllib.parse import unquote, urlparse

    parsed = urlparse(uri)
    if parsed.scheme == "file":
        return Path(unquote(parsed.path))
    return None if parsed.scheme else Path(uri)


def check_artifact_root(client: Any, experiment_id: str, location: str | None = None) -> None:
    """OutputError unless the experiment's artifact folder (when local) can be written; a known `location`
    spares the client's lookup."""
    if location is None:
        location = client.get_experiment(experiment_id).artifact_location
    folder = local_folder(location)
    if folder is not None:
        check_writable(folder, "artifact folder")


@contextmanager
def writing(folder: str | Path | None, what: str) -> Iterator[None]:
    """Within the block an OSError of FOLDER_ERRNOS (disk full, read-only, ...) becomes an OutputError naming
    `folder`."""
    try:
        yield
    except OSError as e:
        if folder is None or e.errno not in FOLDER_ERRNOS:
            raise
        raise OutputError(f"cannot write the {what} to {folder}: {e.strerror or e}") from e
