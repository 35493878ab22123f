"""Every use of Hydra's private internals (``hydra._internal``), in one place, each with its fallback.

Hydra 1.3 exposes none of these publicly:

* `BasicSweeper`, the base class of `QppSweeper` (no fallback: without it there is no qpp sweeper, and
  ``hydra/sweeper=basic`` still runs every sweep);
* `apply_overrides`: ``ConfigLoaderImpl._apply_overrides_to_config``, what a full compose does last (fallback
  None: every job is composed in full, as Hydra's own sweeper does);
* `overrides_dirname`: ``get_overrides_dirname`` (``hydra.job.override_dirname`` of a job; fallback None: as
  above);
* `config_loader`: a ``ConfigLoaderImpl`` over a config folder (the benchmarks compose sweeps with it);
* `save_config` and `flush_loggers`: ``hydra.core.utils._save_config`` and ``_flush_loggers``, what Hydra's
  ``run_job`` writes and flushes (qpp's launcher's `run_job` does the same; no fallback);
* `callbacks`: ``hydra._internal.callbacks.Callbacks``, a job's callbacks as Hydra builds them (tests/test_launcher.py
  runs a job with them; no fallback).

tests/test_sweeper.py fails when Hydra moves any of them (test_hydra_private_internals_are_where_qpp_looks).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper

try:
    from hydra._internal.config_loader_impl import ConfigLoaderImpl as _ConfigLoaderImpl
    from hydra._internal.config_loader_impl import get_overrides_dirname as _get_overrides_dirname
except ImportError:  # pragma: no cover - a Hydra that moved them: every job composed in full
    _ConfigLoaderImpl = None
    _get_overrides_dirname = None

__all__ = ["BasicSweeper", "apply_overrides", "config_loader", "overrides_dirname"]

apply_overrides: Callable[[list, Any], None] | None = getattr(_ConfigLoaderImpl, "_apply_overrides_to_config", None)
"""``apply_overrides(parsed value overrides, cfg)``: Hydra's own application of overrides to a composed config
(type-checked against the schema, with Hydra's errors); None when Hydra no longer has it."""

overrides_dirname: Callable[..., str] | None = _get_overrides_dirname
"""``overrides_dirname(overrides=, kv_sep=, item_sep=, exclude_keys=)``: ``hydra.job.override_dirname``; None when
Hydra no longer has it."""


def config_loader(conf_dir: str) -> Any:
    """Hydra's config loader over the folder `conf_dir` (a ``ConfigLoaderImpl``, as a Hydra app has)."""
    from hydra._internal.utils import create_config_search_path

    if _ConfigLoaderImpl is None:  # pragma: no cover
        raise ImportError("hydra._internal.config_loader_impl.ConfigLoaderImpl: moved in this Hydra version")
    return _ConfigLoaderImpl(config_search_path=create_config_search_path(conf_dir))


def save_config(cfg: Any, filename: str, output_dir: Any) -> None:
    """Hydra's ``_save_config``: `cfg` as YAML in ``output_dir/filename`` (a job's ``.hydra/`` files)."""
    from hydra.core.utils import _save_config

    _save_config(cfg, filename, output_dir)


def flush_loggers() -> None:
    """Hydra's ``_flush_loggers``: every logging handler flushed (the end of a job)."""
    from hydra.core.utils import _flush_loggers

    _flush_loggers()


def callbacks(config: Any) -> Any:
    """Hydra's ``Callbacks`` of `config` (``hydra.callbacks``), as Hydra builds them for a job's ``HydraContext``."""
    from hydra._internal.callbacks import Callbacks

    return Callbacks(config)
