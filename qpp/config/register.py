"""Registration of the schemas in Hydra's ConfigStore and of the ``qpp.unique`` resolver: explicit, by
`register_configs` (the entry points call it before composing; importing qpp.config registers nothing)."""

from __future__ import annotations

import os
import secrets

from omegaconf import OmegaConf

from qpp.config.algorithm import AlgorithmConfig
from qpp.config.report import ReportAppConfig
from qpp.config.schema import Config, MapConfig


def unique_suffix() -> str:
    """``p<pid>-<4 hex>``: this process's id and a random part, for folder names that two processes starting in
    the same microsecond must not share (``${qpp.unique:}`` in hydra.run.dir and hydra.sweep.dir)."""
    return f"p{os.getpid()}-{secrets.token_hex(2)}"


def register_configs() -> None:
    """Register the schemas in Hydra's ConfigStore and the ``qpp.unique`` resolver (call before composing).

    The resolver is cached (like Hydra's ``now``): every job of a sweep, and every read of a folder name,
    sees the value of the launching process."""
    from hydra.core.config_store import ConfigStore  # only here: importing qpp.config does not load Hydra

    if not OmegaConf.has_resolver("qpp.unique"):
        OmegaConf.register_new_resolver("qpp.unique", unique_suffix, use_cache=True)

    cs = ConfigStore.instance()
    cs.store(name="base_config", node=Config)
    cs.store(name="report_schema", node=ReportAppConfig)
    cs.store(group="algorithm", name="algorithm_schema", node=AlgorithmConfig)
    cs.store(group="map", name="map_schema", node=MapConfig)

