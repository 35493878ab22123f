"""Hydra's basic sweeper with a validation that costs one compose per combination of config groups.

Before launching, Hydra's `BasicSweeper` composes the config of every job of the sweep, in the parent
process, to catch a bad override before any job runs: ~0.1 s a job with qpp's typed configs, so 10 s of
serial work before the first of table2's 100 jobs (and again in every job, where the launcher composes
it for real). `QppSweeper` keeps that guarantee and Hydra's error messages, and gets there faster:

* jobs that share their config-group choices (``algorithm=q map=env1``, whatever their ``seed``) are
  composed in full once, for the first such job;
* every other job's plain value overrides (``seed=7``, ``algorithm.alpha=0.5``) are then applied to that
  composed config with Hydra's own override code (`ConfigLoaderImpl._apply_overrides_to_config`, what a
  full compose does last), which type-checks them against the schema and raises the same errors;
* a job with anything else (``+key``, ``~key``, ``hydra.*`` keys, package overrides) is composed in full.

Then every job's composed config goes through qpp's own checks (`job_check`: unknown keys, ranges, names and
the map, as `pipelines.train.check_config` does in the job), so that a bad value in any job stops the sweep
before its first job.

Everything else (``params``, ``max_batch_size``, the cartesian product, batches, launching) is the basic
sweeper's. Selected by ``hydra/sweeper: qpp`` (conf/hydra/sweeper/qpp.yaml) in qpp's config.yaml.

The package is a Hydra plugin (``hydra_plugins.qpp_sweeper``): an installed qpp is discovered by Hydra's
plugin scan; an editable install maps the package in through setuptools' import hook, which Hydra's scan
does not walk, so `pipelines.train` registers the class itself (`Plugins.register`, idempotent) after the
scan. Import this module only after that scan: it re-executes plugin modules, and a `QppSweeper` made
from the `BasicSweeper` of before the scan fails in ``super().__init__``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper
from omegaconf import DictConfig

__all__ = ["QppSweeper", "job_check", "validate_batch"]


class QppSweeper(BasicSweeper):
    """`BasicSweeper` whose batch validation composes once per combination of config-group choices."""

    def validate_batch_is_legal(self, batch: Sequence[Sequence[str]]) -> None:
        assert self.hydra_context is not None and self.config is not None
        validate_batch(self.hydra_context.config_loader, self.config, batch, check=job_check())


def _is_value_override(override: Any, is_group: Any) -> bool:
    """A plain ``key=value`` on the composed config (what Hydra applies after merging the defaults)."""
    if override.package is not None or override.is_add() or override.is_force_add() or override.is_delete():
        return False
    if override.key_or_group.split(".", 1)[0] == "hydra":
        return False
    return isinstance(override.value(), dict) or not is_group(override.key_or_group)


def validate_batch(loader: Any, master_config: DictConfig, batch: Sequence[Sequence[str]],
                   check: Callable[[int, Sequence[str], DictConfig], None] | None = None) -> None:
    """Raise what composing each job of `batch` would raise (Hydra's exception and message), composing
    in full only the first job of each combination of config-group overrides (see the module doc); then
    ``check(job number, overrides, composed config)`` on each job (`job_check`: qpp's own checks)."""
    from hydra._internal.config_loader_impl import ConfigLoaderImpl
    from hydra.core.override_parser.overrides_parser import OverridesParser

    apply = getattr(ConfigLoaderImpl, "_apply_overrides_to_config", None)
    parser = OverridesParser.create(config_loader=loader)
    groups: dict[str, bool] = {}

    def is_group(key: str) -> bool:
        if key not in groups:
            groups[key] = bool(loader.repository.group_exists(key))
        return groups[key]

    composed: dict[tuple[str, ...], DictConfig] = {}
    for num, overrides in enumerate(batch):
        parsed = parser.parse_overrides(list(overrides))
        values = [o for o in parsed if _is_value_override(o, is_group)]
        shape = tuple(o.input_line for o in parsed if not _is_value_override(o, is_group))
        cfg = composed.get(shape)
        if cfg is None or apply is None:
            cfg = loader.load_sweep_config(master_config=master_config, sweep_overrides=list(overrides))
            composed.setdefault(shape, cfg)
        else:
            apply(values, cfg)
        if check is not None:
            check(num, overrides, cfg)


def job_check() -> Callable[[int, Sequence[str], DictConfig], None]:
    """``check(num, overrides, cfg)``: `pipelines.train.check_config` on a job's composed config (ranges, keys,
    names, the map), raising its error with the job's number and overrides; maps are loaded once per config."""
    from omegaconf import OmegaConf, open_dict, read_write

    from pipelines.train import USER_ERRORS, check_config
    from qpp.maps import load_map

    grids: dict[str, Any] = {}

    def cached_map(map_cfg: Any) -> Any:
        text = OmegaConf.to_yaml(map_cfg, resolve=True) if OmegaConf.is_config(map_cfg) else repr(map_cfg)
        if text not in grids:
            grids[text] = load_map(map_cfg)
        return grids[text]

    def check(num: int, overrides: Sequence[str], cfg: DictConfig) -> None:
        job = cfg.copy()
        with read_write(job), open_dict(job):
            job.pop("hydra", None)
        try:
            check_config(job, maps=cached_map)
        except USER_ERRORS as e:
            raise type(e)(f"job {num} ({' '.join(overrides)}): {e} (the sweep stopped before its first job)") from None

    return check

