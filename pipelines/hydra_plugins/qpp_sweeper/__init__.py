"""Hydra's basic sweeper with a validation that costs one compose per combination of config groups.

Before launching, Hydra's `BasicSweeper` composes the config of every job of the sweep, in the parent
process, to catch a bad override before any job runs: ~0.1 s a job with qpp's typed configs, so 10 s of
serial work before the first of table2's 100 jobs (and again in every job, where the launcher composes
it for real). `QppSweeper` keeps that guarantee and Hydra's error messages, and gets there faster:

* jobs that share their config-group choices (``algorithm=q map=env1``, whatever their ``seed``) are
  composed in full once, for the first such job;
* every other job's plain value overrides (``seed=7``, ``algorithm.alpha=0.5``) are then applied to that
  composed config with Hydra's own override code (``ConfigLoaderImpl._apply_overrides_to_config``, what a
  full compose does last; `_hydra_private` holds every use of Hydra's internals), which type-checks them
  against the schema and raises the same errors;
* a job with anything else (``+key``, ``~key``, ``hydra.*`` keys, package overrides) is composed in full.

The launcher gets the same shortcut for the jobs it runs (`CachingConfigLoader`): each process composes the
first job of a combination of config-group choices in full and every later one by copying that config and
applying the job's own value overrides with Hydra's code (~0.1 s a job less; tested equal to a full compose).

Then every job's composed config goes through qpp's own checks (`job_check`: unknown keys, ranges, names and
the map, `qpp.run.check_config`), so that a bad value in any job stops the sweep before its first job; the
jobs then skip those checks (`qpp.sweep.task.sweep_job`): each job's config is checked once.

Before the first batch it records which jobs draw the run's pictures by default (the lowest seed of each
variant and map, `qpp.sweep.first_seeds`) in the sweep folder, for the jobs to read.

A resumed sweep's jobs whose run key has a FINISHED run end SKIPPED before launch (`qpp.sweep.prefilter`): qpp's
joblib launcher leaves them out itself, and Hydra's basic launcher is wrapped to (`SkippingLauncher`); other
launchers (submitit) launch every job, and each finds its FINISHED run itself.

Everything else (``params``, ``max_batch_size``, the cartesian product, batches, launching) is the basic
sweeper's, except that a set ``maps.dir`` turns the sweep's maps into the folder's Moving AI files
(`qpp.sweep.expand_maps_dir`). Selected by ``hydra/sweeper: qpp`` (conf/hydra/sweeper/qpp.yaml) in qpp's config.yaml.

The package is a Hydra plugin (``hydra_plugins.qpp_sweeper``): an installed qpp is discovered by Hydra's
plugin scan; an editable install maps the package in through setuptools' import hook, which Hydra's scan
does not walk, so `pipelines.cli.register_sweeper` registers the class itself (`Plugins.register`, idempotent) after the
scan. Import this module only after that scan: it re-executes plugin modules, and a `QppSweeper` made
from the `BasicSweeper` of before the scan fails in ``super().__init__``.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig

from hydra_plugins.qpp_sweeper._hydra_private import BasicSweeper, apply_overrides, overrides_dirname

__all__ = ["CachingConfigLoader", "QppSweeper", "SkippingLauncher", "forget_composed", "job_check",
           "set_task_overrides", "validate_batch"]


class QppSweeper(BasicSweeper):
    """`BasicSweeper` whose batch validation composes once per combination of config-group choices, whose
    launcher composes each job that way too (`CachingConfigLoader`), and whose sweep runs over a folder of
    Moving AI maps when ``maps.dir`` is set (`expand_maps_dir`)."""

    _arguments: list[str] | None = None
    _firsts_recorded: bool = False
    _checked: int = 0
    """Jobs checked so far (the next batch's first job number)."""
    _basic: bool = False
    _skips: bool = False
    """Whether the launcher skips the jobs `qpp.sweep.prefilter` finds FINISHED (qpp's joblib, Hydra's basic)."""

    def setup(self, *, hydra_context: Any, task_function: Any, config: DictConfig) -> None:
        from hydra.types import HydraContext

        from qpp.sweep import prefilter

        forget_composed()
        prefilter.forget()
        self._checked = 0
        loader = hydra_context.config_loader
        if not isinstance(loader, CachingConfigLoader):
            hydra_context = HydraContext(config_loader=CachingConfigLoader(loader), callbacks=hydra_context.callbacks)
        super().setup(hydra_context=hydra_context, task_function=task_function, config=config)
        launcher = type(self.launcher).__name__
        self._basic = launcher == "BasicLauncher"
        self._skips = self._basic or launcher == "QppLauncher"  # (qpp's launcher leaves them out itself)
        if self._basic:
            self.launcher = SkippingLauncher(self.launcher)

    def sweep(self, arguments: list[str]) -> Any:
        from qpp.sweep import expand_maps_dir

        assert self.config is not None
        self._arguments = expand_maps_dir(self.config, super()._parse_config() + list(arguments))
        return super().sweep([])

    def _parse_config(self) -> list[str]:
        return list(self._arguments) if self._arguments is not None else super()._parse_config()

    def validate_batch_is_legal(self, batch: Sequence[Sequence[str]]) -> None:
        from qpp.sweep import prefilter

        assert self.hydra_context is not None and self.config is not None
        loader = self.hydra_context.config_loader
        note = prefilter.noter(self._checked, self._basic) if self._skips else None
        validate_batch(getattr(loader, "inner", loader), self.config, batch, check=job_check(), note=note)
        self._checked += len(batch)
        if not self._firsts_recorded:  # every batch is known by now (BasicSweeper.sweep split them first)
            from qpp.sweep.first_seeds import record

            record(self.config.hydra.sweep.dir, [job for chunk in self.overrides for job in chunk])
            self._firsts_recorded = True


class SkippingLauncher:
    """Hydra's basic launcher (jobs one after the other, in this process), less the jobs whose run key has a
    FINISHED run (`qpp.sweep.prefilter`): the others are launched in runs of consecutive job numbers, so that each
    keeps its number."""

    def __init__(self, inner: Any):
        self.inner = inner

    def __getattr__(self, name: str) -> Any:
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Any:
        from qpp.sweep.prefilter import job_returns

        inner = self.inner
        jobs = [(initial_job_idx + i, list(o)) for i, o in enumerate(job_overrides)]
        done = job_returns(inner.config, jobs, Path(str(inner.config.hydra.sweep.dir)))
        returns: list[Any] = []
        run: list[tuple[int, list[str]]] = []
        for job in [*jobs, None]:
            if job is not None and job[0] not in done:
                run.append(job)
                continue
            if run:
                returns.extend(inner.launch([o for _, o in run], initial_job_idx=run[0][0]))
                run = []
            if job is not None:
                returns.append(done[job[0]])
        return returns


def _is_value_override(override: Any, is_group: Any) -> bool:
    """A plain ``key=value`` on the composed config (what Hydra applies after merging the defaults)."""
    if override.package is not None or override.is_add() or override.is_force_add() or override.is_delete():
        return False
    if override.key_or_group.split(".", 1)[0] == "hydra":
        return False
    return isinstance(override.value(), dict) or not is_group(override.key_or_group)


def validate_batch(loader: Any, master_config: DictConfig, batch: Sequence[Sequence[str]],
                   check: Callable[[int, Sequence[str], DictConfig], None] | None = None,
                   note: Callable[[int, list, DictConfig], None] | None = None) -> None:
    """Raise what composing each job of `batch` would raise (Hydra's exception and message), composing
    in full only the first job of each combination of config-group overrides and value-override keys (see the
    module doc); then ``check(job number, overrides, composed config)`` on each job (`job_check`: qpp's own
    checks), and ``note(job number, parsed overrides, composed config)`` (`qpp.sweep.prefilter.noter`)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    apply = apply_overrides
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
        shape = (tuple(o.input_line for o in parsed if not _is_value_override(o, is_group)),
                 tuple(o.key_or_group for o in values))
        cfg = composed.get(shape)
        if cfg is None or apply is None:
            cfg = loader.load_sweep_config(master_config=master_config, sweep_overrides=list(overrides))
            composed.setdefault(shape, cfg)
        else:
            apply(values, cfg)
        if check is not None:
            check(num, overrides, cfg)
        if note is not None:
            note(num, parsed, cfg)


def job_check() -> Callable[[int, Sequence[str], DictConfig], None]:
    """``check(num, overrides, cfg)``: `qpp.run.check_config` on a job's composed config (ranges, keys, names,
    the map), raising its error with the job's number and overrides; maps are loaded once per config."""
    from omegaconf import OmegaConf

    from qpp.errors import QppError
    from qpp.maps import load_map
    from qpp.run import check_config

    grids: dict[str, Any] = {}

    def cached_map(map_cfg: Any) -> Any:
        text = OmegaConf.to_yaml(map_cfg, resolve=True) if OmegaConf.is_config(map_cfg) else repr(map_cfg)
        if text not in grids:
            grids[text] = load_map(map_cfg)
        return grids[text]

    def check(num: int, overrides: Sequence[str], cfg: DictConfig) -> None:
        # read-only checks on the composed config itself: its hydra node is Hydra's (check_keys skips it)
        try:
            check_config(cfg, maps=cached_map, hydra=cfg.hydra if "hydra" in cfg else None)
        except QppError as e:
            raise type(e)(f"job {num} ({' '.join(overrides)}): {e} (the sweep stopped before its first job)") from None

    return check



_COMPOSED: dict[tuple, DictConfig] = {}
"""This process's composed job configs of the current sweep, one per (master overrides, config-group shape, value
keys)."""


def forget_composed() -> None:
    """Empty `_COMPOSED`: at the start of a sweep, so that a process that runs several (a kept worker, or
    `pipelines.reproduce`) composes from the config files as they are now."""
    _COMPOSED.clear()


class CachingConfigLoader:
    """A Hydra config loader whose `load_sweep_config` composes in full only the first job of each combination of
    config-group overrides (and of value-override keys) in this process; a later job gets a copy of that config
    with its own value overrides applied by Hydra's ``_apply_overrides_to_config`` (what a full compose does last),
    its ``hydra.overrides.task`` and ``hydra.job.override_dirname`` set as a full compose sets them. Jobs with
    ``+``/``~``/package or ``hydra.*`` overrides are part of the combination, so they are composed in full.
    Everything else is delegated to the wrapped loader (`inner`). Picklable: launchers send it to workers."""

    def __init__(self, inner: Any):
        self.inner = inner

    def __getattr__(self, name: str) -> Any:
        if name == "inner":  # unpickling: before __dict__ is restored
            raise AttributeError(name)
        return getattr(self.inner, name)

    def load_sweep_config(self, master_config: DictConfig, sweep_overrides: list[str]) -> DictConfig:
        from hydra.core.override_parser.overrides_parser import OverridesParser
        from omegaconf import OmegaConf

        apply = apply_overrides if overrides_dirname is not None else None
        parser = OverridesParser.create(config_loader=self.inner)
        parsed = parser.parse_overrides(list(sweep_overrides))
        repo = self.inner.repository

        def is_group(key: str) -> bool:
            return bool(repo.group_exists(key))

        values = [o for o in parsed if _is_value_override(o, is_group)]
        key = (str(master_config.hydra.job.config_name), tuple(master_config.hydra.overrides.hydra),
               tuple(o.input_line for o in parsed if not _is_value_override(o, is_group)),
               tuple(o.key_or_group for o in values))
        cached = _COMPOSED.get(key)
        if cached is None or apply is None or any(isinstance(o.value(), dict) for o in values):
            cfg = self.inner.load_sweep_config(master_config=master_config, sweep_overrides=list(sweep_overrides))
            _COMPOSED.setdefault(key, copy.deepcopy(cfg))  # the launcher then sets this job's hydra.job fields
            return cfg
        cfg = copy.deepcopy(cached)
        apply(values, cfg)
        set_task_overrides(cfg, parsed)
        OmegaConf.copy_cache(from_config=master_config, to_config=cfg)
        return cfg


def set_task_overrides(cfg: DictConfig, parsed: list) -> list:
    """Set ``hydra.overrides.task`` and ``hydra.job.override_dirname`` of a job's config from its parsed
    overrides, as a full compose sets them (the dirname only where Hydra's function is found); returns the task
    overrides (those not of ``hydra``)."""
    from omegaconf import open_dict

    task = [o for o in parsed if not o.is_hydra_override()]
    with open_dict(cfg.hydra):
        cfg.hydra.overrides.task = [o.input_line for o in task]
        if overrides_dirname is not None:
            dirname = cfg.hydra.job.config.override_dirname
            cfg.hydra.job.override_dirname = overrides_dirname(
                overrides=task, kv_sep=dirname.kv_sep, item_sep=dirname.item_sep, exclude_keys=dirname.exclude_keys)
    return task
