"""Training pipeline: one Hydra-composed config -> one MLflow run; multiruns are sweeps of those.

One run::

    python -m pipelines.train algorithm=sspfq map=env1 seed=3

A paper table (a declared sweep, conf/experiment/), serially or on both cores::

    python -m pipelines.train -m experiment=table2
    python -m pipelines.train -m experiment=table2 hydra/launcher=joblib        # hydra.launcher.n_jobs=N

On a SLURM cluster, with an MLflow server the nodes can reach (SQLite files on shared disks do not take
concurrent writers from many nodes). The server has no authentication: it binds to 127.0.0.1 (this machine
only) as below; for the nodes, give ``--host`` the head node's cluster-internal address instead, never
0.0.0.0 on a machine reachable from outside::

    mlflow server --host 127.0.0.1 --port 5000 --backend-store-uri sqlite:///$PWD/mlflow-server.db \
        --artifacts-destination $PWD/mlartifacts-server
    python -m pipelines.train -m experiment=table2 hydra/launcher=submitit_slurm \
        tracking=server tracking.uri=http://HEAD_NODE:5000 hydra.launcher.partition=PART \
        hydra.launcher.timeout_min=30 hydra.launcher.cpus_per_task=1 hydra.launcher.array_parallelism=50

Re-running any sweep skips the jobs that already have a FINISHED run (``rerun=true`` forces them).

`run_job` is the pure function (validation, training, logging; tests call it directly); `main` is the
thin ``@hydra.main`` task function; `SweepCallback` does the once-per-sweep work (MLflow schema and
experiment, numba cache, progress line, summary); `cli` is the command-line entry that turns user
mistakes into one ``error: ...`` line and exit status 2.

What a run logs (the MLflow schema; the report stage reads exactly this):

* tags ``qpp.preset`` (algorithm.name), ``qpp.map``, ``qpp.experiment`` (experiment config name or
  ``none``), ``qpp.seed``, ``qpp.variant`` (`qpp.variant.variant_id`: the config but the seed),
  ``qpp.overrides`` (the job's overrides that its experiment does not declare, as typed), ``qpp.git_commit`` (``<sha>[-dirty]`` or ``unknown``), ``qpp.run_key``,
  ``qpp.version``, ``qpp.output_dir``, ``qpp.source_map`` (transfer only), ``qpp.error`` (FAILED/KILLED
  only), ``qpp.superseded_by`` (on an older FINISHED run after a ``rerun=true``), ``mlflow.runName``
  (``<preset>-<map>-s<seed>``), ``mlflow.note.content`` (the run's description: preset, switches, map, seed,
  outcome; `run_description`), ``mlflow.source.git.commit``, ``mlflow.source.name``, ``mlflow.user``;
* params: the resolved config flattened (`qpp.tracking.flatten_params`);
* series (step = episode): ``train/steps`` and ``train/greedy_path_length`` (the ends of its stretches of
  equal values, `run_ends`), or with ``tracking.series=all`` ``train/<f>`` for f in `SERIES`; transfer runs
  also ``source/train/<f>``;
* summary metrics (step 0): `SUMMARY_METRICS`: ``episodes_to_convergence`` and ``converged`` of the
  configured ``convergence.criterion``, and ``episodes_to_convergence_<c>`` and ``converged_<c>`` (0/1) for
  c in length, identical, optimal (each episodes_to_convergence* only when converged; path_length and
  path_over_optimal only when the final greedy path reaches the goal); transfer runs also
  ``source/<metric>``;
* artifacts: ``config.yaml``, ``command.txt``, ``episodes.csv.gz`` (every per-episode record), ``q_table.npy``;
  transfer runs also ``source_episodes.csv.gz``; with ``tracking.figures=all`` also ``path.png`` (and
  ``source_path.png``).

The Hydra job folder gets ``summary.json`` (status, run_id, run_key, summary metrics) and ``episodes.csv``.
"""

from __future__ import annotations

import contextlib
import errno
import getpass
import json
import logging
import math
import os
import re
import shlex
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import hydra
import yaml
from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from qpp import tracking, variant
from qpp.tracking import lease
from qpp.errors import QppError
from qpp.config import ConfigError, check_finite, check_keys, check_ranges, register_configs, unknown_key_message
from qpp.maps import Grid, MapError, load_map

register_configs()

log = logging.getLogger("qpp.train")

from qpp.tracking.schema import ALWAYS_LOGGED, CHARTED, EPISODES_ARTIFACT, SERIES, SUMMARY_METRICS  # noqa: E402,F401


class OutputError(QppError, RuntimeError):
    """A folder the run writes to (Hydra output folder, sweep folder, artifact root) is read-only, full or not a
    folder: one line naming it. Found before the run: no MLflow run; found during the run: the run ends FAILED and
    the exception carries its ``run_id``."""

    def __init__(self, message: str, run_id: str | None = None):
        super().__init__(message)
        self.run_id = run_id


USER_ERRORS = (ConfigError, MapError, tracking.TrackingError, OutputError)
"""A user's mistake: one ``error: ...`` line, exit status 2, and no MLflow run (an OutputError during a run: a
FAILED one)."""

FOLDER_ERRNOS = frozenset(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EROFS", "EACCES", "EPERM", "ENOTDIR",
                                                       "EEXIST", "EISDIR", "ENOENT", "EFBIG") if hasattr(errno, n))
"""errno values that mean "this folder cannot take the files" (full, read-only, not a folder), not a bug."""

NAME_KEYS = ("algorithm.name", "map.name", "experiment.name")
"""Config names that Hydra puts into folder names (hydra.run.dir, hydra.sweep.dir and .subdir in conf/)."""

_SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,99}")

MARKERS = ".qpp_jobs"
"""Folder of the sweep dir where every job leaves ``<job num>.json`` (its outcome) for the sweep summary."""

_INT_FIELDS = frozenset(("episode", "steps", "q_updates", "planning_updates", "greedy_path_length", "reached_goal",
                         "share_set_size", "share_set_length", "subtargets"))


class Terminated(KeyboardInterrupt):
    """SIGTERM during a run (a scheduler or `kill`): handled like Ctrl-C, the run ends KILLED."""


def _one_line(e: BaseException | str) -> str:
    text = tracking.scrub(" ".join(str(e).split()))
    return text if len(text) <= 2000 else text[:1997] + "..."


def _say(message: str) -> None:
    """A line for the user on stderr (CLI output; job logs go through `logging`)."""
    sys.stderr.write(tracking.scrub(message.rstrip("\n")) + "\n")
    sys.stderr.flush()


def _progress_enabled() -> bool:
    """tqdm bars: on when stderr is a terminal; QPP_PROGRESS=0/1 forces."""
    forced = os.environ.get("QPP_PROGRESS")
    if forced is not None:
        return forced.strip().lower() not in ("0", "false", "no", "")
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


# --------------------------------------------------------------------------------------------------
# Validation


@dataclass
class Plan:
    """A validated run: everything known before training starts."""

    grid: Grid
    source: Grid | None
    """The transfer experiment's first-phase map (None for ordinary runs)."""
    target: tracking.Target
    """Where the run is logged (`qpp.tracking.target`: the store's URI resolved once, the experiment)."""
    key: str
    run_name: str
    params: dict[str, str]
    tags: dict[str, str]

    @property
    def uri(self) -> str:
        return self.target.uri

    @property
    def experiment(self) -> str:
        return self.target.experiment


def _transfer_cfg(cfg: Any) -> Any:
    experiment = cfg.get("experiment")
    if experiment is None or not hasattr(experiment, "get"):
        return None
    return experiment.get("transfer")


def check_config(cfg: DictConfig, maps: Callable[[Any], Grid] = load_map) -> tuple[Grid, Grid | None]:
    """Every check of a job's config that needs no store: names, unknown keys, finite floats, ranges, seed, the
    map and a transfer source (loaded with `maps`); returns (map, source map or None). Raises ConfigError or
    MapError.

    qpp's sweeper calls it on every job of a sweep before the first job starts."""
    try:
        check_names(cfg)
        check_keys(cfg)
        check_finite({k: OmegaConf.to_container(v, resolve=True) if isinstance(v, DictConfig) else v
                      for k, v in ((k, cfg[k]) for k in cfg if k not in ("hydra", "tracking"))})
        check_ranges(cfg.algorithm, cfg.train, cfg.convergence, cfg.map, cfg.tracking)
        seed = cfg.seed
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise ConfigError(f"config key seed={seed!r}: must be an integer in [0, 2**63)")
        grid = maps(_named_map(cfg.map, _map_choice(cfg, "map")))
        source = None
        transfer = _transfer_cfg(cfg)
        if transfer is not None:
            if not hasattr(transfer, "get") or transfer.get("source") is None:
                raise ConfigError("config key experiment.transfer: must hold a map config as 'source' "
                                  "(e.g. defaults: - /map@experiment.transfer.source: env1)")
            source = maps(_named_map(transfer.source, _map_choice(cfg, "map@experiment.transfer.source")))
            if source.blocked.shape != grid.blocked.shape or source.moves != grid.moves:
                raise ConfigError(
                    f"config key experiment.transfer.source: the source map {source.name} "
                    f"({source.H} x {source.W}, {source.moves} moves) must match the map {grid.name} "
                    f"({grid.H} x {grid.W}, {grid.moves} moves) so that its Q table carries over"
                )
    except OmegaConfBaseException as e:
        raise ConfigError(_one_line(e)) from None
    return grid, source


check_job = check_config
"""The same checks under the name the integrity tests use."""


def prepare(cfg: DictConfig) -> Plan:
    """Validate `cfg` (`check_config`, tracking URI); no MLflow call. Raises USER_ERRORS."""
    grid, source = check_config(cfg)
    seed = cfg.seed
    try:
        target = tracking.target(cfg)
        key = tracking.run_key(cfg)
        params = tracking.flatten_params(cfg)
    except OmegaConfBaseException as e:
        raise ConfigError(_one_line(e)) from None
    params.update({f"map.{k}": tracking.param_value(v) for k, v in grid.meta.items()})
    preset = str(cfg.algorithm.name)
    experiment = experiment_label(cfg)
    commit = tracking.git_commit()
    tags = {
        "qpp.preset": preset,
        "qpp.map": grid.name,
        "qpp.experiment": experiment,
        "qpp.seed": str(seed),
        "qpp.git_commit": commit,
        "qpp.run_key": key,
        "qpp.version": _version(),
        "mlflow.source.name": "pipelines.train",
        "mlflow.source.type": "LOCAL",
        "mlflow.user": _user(),
    }
    if commit != "unknown":
        tags["mlflow.source.git.commit"] = commit.removesuffix("-dirty")
    if source is not None:
        tags["qpp.source_map"] = source.name
    if "family" in grid.meta:
        tags["qpp.map_family"] = str(grid.meta["family"])
    if "perturb.blocks_route" in grid.meta:
        tags["qpp.map.perturb.blocks_route"] = str(grid.meta["perturb.blocks_route"]).lower()
    tags["qpp.variant"] = variant.variant_id(params)
    return Plan(grid=grid, source=source, target=target, key=key, run_name=f"{preset}-{grid.name}-s{seed}",
                params=params, tags=tags)


def _map_choice(cfg: Any, group: str) -> str | None:
    """The conf/map/ file (stem) Hydra chose for `group` ("map", or a package such as the transfer source's)."""
    try:
        if "hydra" in cfg:
            return cfg.hydra.runtime.choices.get(group)
        return HydraConfig.get().runtime.choices.get(group) if HydraConfig.initialized() else None
    except Exception:  # noqa: BLE001 - no Hydra context (library use, tests): the config's own name
        return None


def _named_map(map_cfg: Any, stem: str | None) -> Any:
    """`map_cfg`, named after its config file's stem when it carries the name of another packaged map config
    (a copy of conf/map/env1.yaml whose ``name: env1`` was not edited runs as its own file's name, issue 14)."""
    name = map_cfg.get("name")
    if not stem or not name or name == stem or not (CONF_DIR / "map" / f"{name}.yaml").is_file():
        return map_cfg
    renamed = map_cfg.copy()
    renamed.name = stem
    return renamed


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


def _local_folder(uri: str | None) -> Path | None:
    """The folder of a local artifact location (``file://`` URI or plain path), else None."""
    if not uri:
        return None
    if uri.startswith("file://"):
        from urllib.parse import unquote, urlparse

        return Path(unquote(urlparse(uri).path))
    return Path(uri) if "://" not in uri else None


def check_artifact_root(client: Any, experiment_id: str, location: str | None = None) -> None:
    """OutputError unless the experiment's artifact folder (when local) can be written; a known `location`
    spares the client's lookup."""
    if location is None:
        location = client.get_experiment(experiment_id).artifact_location
    folder = _local_folder(location)
    if folder is not None:
        check_writable(folder, "artifact folder")


@contextmanager
def _writing(folder: str | Path | None, what: str) -> Iterator[None]:
    """Within the block an OSError of FOLDER_ERRNOS (disk full, read-only, ...) becomes an OutputError naming
    `folder`."""
    try:
        yield
    except OSError as e:
        if folder is None or e.errno not in FOLDER_ERRNOS:
            raise
        raise OutputError(f"cannot write the {what} to {folder}: {e.strerror or e}") from e


def experiment_label(cfg: Any) -> str:
    """The experiment config's name (tag qpp.experiment), or ``none`` for a run outside any experiment."""
    experiment = cfg.get("experiment")
    name = experiment.get("name") if experiment is not None and hasattr(experiment, "get") else None
    return str(name) if name else "none"


def _version() -> str:
    import qpp

    version = getattr(qpp, "__version__", None)
    if version is None:  # qpp imported as a namespace package (a stale editable install)
        from importlib.metadata import PackageNotFoundError, version as dist_version

        try:
            version = dist_version("qpp")
        except PackageNotFoundError:
            version = "unknown"
    return str(version)


def _user() -> str:
    try:
        return getpass.getuser()
    except (KeyError, OSError):
        return "unknown"


# --------------------------------------------------------------------------------------------------
# Files


def command_argv() -> list[str]:
    """This process's command line, ``python -m pipelines.train ...`` when run as a module."""
    argv = list(sys.argv)
    if argv and Path(argv[0]).name == "train.py" and Path(argv[0]).parent.name == "pipelines":
        return ["python", "-m", "pipelines.train", *argv[1:]]
    return ["python", *argv] if argv and argv[0].endswith(".py") else argv


def command_text(overrides: Sequence[str] | None) -> str:
    """The command.txt artifact: the launching command line, this job's overrides, and its replay command."""
    launched = os.environ.get("QPP_ARGV") or shlex.join(command_argv())
    job = shlex.join(list(overrides or ()))
    return tracking.scrub(
        "# command line that launched this run (the whole sweep for a multirun job)\n"
        f"{launched}\n"
        "# this job's Hydra overrides\n"
        f"{job}\n"
        "# this job alone (add rerun=true to log it again when a FINISHED run exists)\n"
        f"python -m pipelines.train {job}".rstrip() + "\n"
    )


def _fmt(field: str, value: float) -> str:
    if math.isnan(value):
        return ""
    if field in _INT_FIELDS:
        return str(int(value))
    return repr(float(value))


def write_episodes_csv(path: Path, episodes: dict[str, Any]) -> Path:
    """episodes.csv: one row per episode, columns = qpp.learn.RECORD_FIELDS (NaN written empty); a `path`
    ending in ``.gz`` is gzip-compressed (no time stamp in the header: the same records, the same bytes)."""
    import gzip

    from qpp.learn import RECORD_FIELDS

    cols = [episodes[f] for f in RECORD_FIELDS]
    lines = [",".join(RECORD_FIELDS)]
    for row in zip(*cols):
        lines.append(",".join(_fmt(f, float(v)) for f, v in zip(RECORD_FIELDS, row)))
    text = "\n".join(lines) + "\n"
    if path.suffix == ".gz":
        path.write_bytes(gzip.compress(text.encode(), compresslevel=6, mtime=0))
    else:
        path.write_text(text)
    return path


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item"):
        return _jsonable(value.item())
    return value


def write_summary_json(output_dir: Path | None, outcome: dict[str, Any]) -> None:
    """summary.json in the Hydra job folder (NaN and infinities as null)."""
    if output_dir is None:
        return
    output_dir.mkdir(parents=True, exist_ok=True)
    data = {k: _jsonable(v) for k, v in outcome.items()}
    text = tracking.scrub(json.dumps(data, indent=2, sort_keys=False))
    (output_dir / "summary.json").write_text(text + "\n")


# --------------------------------------------------------------------------------------------------
# The pure run


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Within the block SIGTERM raises `Terminated` (main thread only; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise Terminated(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _interrupted(e: BaseException) -> KeyboardInterrupt | None:
    """The Ctrl-C or SIGTERM (`Terminated`) behind `e`: `e` itself, or one in its chain of causes.

    A signal whose handler raises while a numba kernel runs comes out of the kernel call as a SystemError
    ("... returned a result with an exception set") whose context is the interrupt: the run is then
    KILLED, as for any interrupt, not FAILED."""
    seen: set[int] = set()
    cur: BaseException | None = e
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return cur
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return None


COMPILING = "compiling kernels (first run only, ~20 s)"
"""Said on stderr before numba compiles the kernels (their cache is cold: a fresh clone, or edited kernels)."""


def warm_kernels() -> None:
    """`qpp.learn.warmup`, first saying `COMPILING` when it will compile rather than load the kernels' cache."""
    from qpp.learn import kernels_cached, loop, warmup

    if not getattr(loop, "_WARM", False) and not kernels_cached():
        _say(COMPILING)
    warmup()


def _episode_bar(desc: str, total: int, enabled: bool, position: int) -> tuple[Callable | None, Callable]:
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="ep", leave=False, position=position, dynamic_ncols=True,
               mininterval=0.2)

    def update(e: int, info: dict) -> None:
        bar.update(1)

    return update, bar.close


def run_job(
    cfg: DictConfig,
    output_dir: str | Path | None = None,
    overrides: Sequence[str] | None = None,
    show_progress: bool | None = None,
    progress_position: int = 0,
    watch_parent: bool = False,
    declared: dict[str, set[str]] | None = None,
) -> dict[str, Any]:
    """Validate `cfg`, train, and log exactly one MLflow run; return the outcome (summary.json's content).

    One job per run key at a time (`qpp.tracking.lease`): a second job of the same key waits for the first. With
    `watch_parent` (a job in a worker process) the run ends KILLED when the launching process dies.
    `overrides` (the job's, as typed) and `declared` (the experiment's declared sweep values,
    `qpp.variant.declared_values`) give tag ``qpp.overrides``: the overrides that are not declared.

    Raises a USER_ERRORS exception (before any run exists) for a bad config, map or tracking store, or an
    output or artifact folder that cannot be written (read-only, full). If a FINISHED run with the same run
    key exists in the experiment and ``rerun`` is false, nothing is logged and the outcome has status
    SKIPPED (with that run's id and summary metrics). RUNNING runs of the same key whose owner is gone are
    marked KILLED first; a run another process ended meanwhile is never set FINISHED. An exception during the run ends it FAILED (Ctrl-C or SIGTERM: KILLED),
    tagged ``qpp.error``, and is re-raised; a full or read-only folder found during the run is re-raised as
    an OutputError naming it (with the FAILED run's id). summary.json is written before the run is FINISHED.
    """
    plan = prepare(cfg)
    out = check_writable(output_dir, "output folder") if output_dir is not None else None
    tracking.configure_environment()
    experiment_id = tracking.open_experiment(plan.target)  # once per process: the callback's call is reused
    client = tracking.client(plan.uri)
    check_artifact_root(client, experiment_id)
    outcome: dict[str, Any] = {
        "status": None, "run_id": None, "run_name": plan.run_name, "run_key": plan.key,
        "experiment": plan.experiment, "experiment_id": experiment_id, "tracking_uri": plan.uri,
        "output_dir": str(out) if out else None,
    }

    try:
        held = lease.hold_key(plan.target.db, plan.key, say=log.warning)
        held.__enter__()
    except OSError as e:
        raise tracking.TrackingError(f"tracking.uri={plan.uri}: cannot hold the run key's lock: "
                                     f"{e.filename}: {e.strerror or e}") from None
    try:
        return _claimed_run(client, experiment_id, plan, cfg, out, outcome, overrides, show_progress,
                            progress_position, watch_parent, declared)
    finally:
        held.__exit__(None, None, None)


def _claimed_run(client: Any, experiment_id: str, plan: Plan, cfg: DictConfig, out: Path | None,
                 outcome: dict[str, Any], overrides: Sequence[str] | None, show_progress: bool | None,
                 progress_position: int, watch_parent: bool, declared: dict[str, set[str]] | None) -> dict[str, Any]:
    """`run_job` once the run key is held (`qpp.tracking.lease`): stale runs KILLED, skip or run."""
    from mlflow.exceptions import MlflowException

    tags = {**plan.tags, **lease.owner_tags()}
    tags["mlflow.note.content"] = run_description(cfg, plan)
    if out is not None:
        tags["qpp.output_dir"] = str(out)
    if overrides is not None:
        tags["qpp.overrides"] = shlex.join(variant.typed_overrides(overrides, declared or {}))

    def create() -> Any:
        warm_kernels()
        try:
            return tracking.retry_busy(client.create_run, experiment_id, run_name=plan.run_name, tags=tags)
        except MlflowException as e:  # the store cannot take a new run (full, locked): none was created
            raise tracking.TrackingError(f"tracking store {plan.uri}: cannot create the run: {e.message}") from None

    done, run = lease.claim(client, experiment_id, plan.key, create, rerun=bool(cfg.get("rerun", False)),
                            exclusive=not plan.target.server, say=log.warning)
    if done is not None:
        outcome.update(status="SKIPPED", run_id=done.info.run_id)
        outcome.update({k: v for k, v in done.data.metrics.items() if "/" not in k})
        write_summary_json(out, outcome)
        return outcome
    run_id = run.info.run_id
    outcome["run_id"] = run_id
    show = _progress_enabled() if show_progress is None else show_progress
    watch = lease.ParentWatch() if watch_parent else contextlib.nullcontext()
    beat = lease.Heartbeat(client, run_id) if plan.target.server else contextlib.nullcontext()
    try:
        with _sigterm_as_interrupt(), watch, beat:
            summary = _execute(client, run_id, cfg, plan, out, overrides, show, progress_position,
                               artifact_uri=run.info.artifact_uri)
            if getattr(watch, "gone", False):
                raise KeyboardInterrupt("the launching process died")
            outcome.update(status="FINISHED", **summary)
            status = client.get_run(run_id).info.status
            if status != "RUNNING":  # another process ended it (it thought this one gone): never set back
                error = f"marked {status} by another process during the run; not set FINISHED"
                outcome.update(status=status, error=error)
                _write_summary_quietly(out, outcome)
                return outcome
            with _writing(out, "job summary"):
                write_summary_json(out, outcome)  # before FINISHED: a FINISHED run always has its job files
            client.set_terminated(run_id, "FINISHED")
    except BaseException as e:
        interrupt = _interrupted(e)
        if interrupt is not None:
            reason = f"interrupted ({'SIGTERM' if isinstance(interrupt, Terminated) else 'KeyboardInterrupt'})"
            if getattr(watch, "gone", False):
                reason = "interrupted (the launching process died)"
            _end_run(client, run_id, "KILLED", reason)
            _write_summary_quietly(out, {**outcome, "status": "KILLED", "error": reason})
            if interrupt is e:
                raise
            raise interrupt from None
        error = f"{type(e).__name__}: {_one_line(e)}"
        _end_run(client, run_id, "FAILED", error)
        _write_summary_quietly(out, {**outcome, "status": "FAILED", "error": error})
        if isinstance(e, OutputError):
            raise OutputError(f"{e} (MLflow run {run_id} marked FAILED)", run_id=run_id) from e
        raise
    finally:
        if isinstance(watch, lease.ParentWatch):
            watch.done()  # an orphaned worker exits here, its run ended
    if cfg.get("rerun", False):
        for older in tracking.find_runs(client, experiment_id, plan.key, ("FINISHED",)):
            if older.info.run_id != run_id:
                client.set_tag(older.info.run_id, "qpp.superseded_by", run_id)
    _freeze_heap()
    return outcome


_heap_frozen = False


def _freeze_heap() -> None:
    """Once per process, after its first run: collect garbage, then freeze what is left.

    By then Hydra, MLflow, SQLAlchemy, matplotlib and numba are imported and warm: several hundred
    thousand long-lived objects that every full pass of Python's cyclic collector would walk again
    (~40 ms a run, more than a q run's training). `gc.freeze` moves them to the permanent generation,
    which the collector skips; objects of later runs are collected as usual.
    """
    global _heap_frozen
    if not _heap_frozen:
        import gc

        gc.collect()
        gc.freeze()
        _heap_frozen = True


def _write_summary_quietly(out: Path | None, outcome: dict[str, Any]) -> None:
    """summary.json of a failed or killed run; a folder that cannot take it is logged, never masks the error."""
    try:
        write_summary_json(out, outcome)
    except OSError as e:
        log.error("could not write %s: %s", (out or Path(".")) / "summary.json", _one_line(e))


def _end_run(client: Any, run_id: str, status: str, error: str) -> None:
    """End a run FAILED or KILLED with its error as tag qpp.error, never masking the original exception."""
    try:
        client.set_tag(run_id, "qpp.error", error[:5000])
        client.set_terminated(run_id, status)
    except Exception as e:  # noqa: BLE001 - the store may be what failed
        log.error("could not mark run %s %s: %s", run_id, status, _one_line(e))


def _execute(client: Any, run_id: str, cfg: DictConfig, plan: Plan, out: Path | None,
             overrides: Sequence[str] | None, show: bool, position: int,
             artifact_uri: str | None = None) -> dict[str, Any]:
    """The body of a run: params and config first, then training, series, summary and artifacts.

    A full or read-only output or artifact folder raises OutputError naming it (`_writing`)."""
    import numpy as np

    from qpp.learn import train

    artifacts = _local_folder(artifact_uri) or artifact_uri
    tracking.log_params(client, run_id, plan.params)
    with _writing(artifacts, "run's artifacts"), tempfile.TemporaryDirectory(prefix="qpp-run-") as tmp:
        (Path(tmp) / "config.yaml").write_text(tracking.scrub(OmegaConf.to_yaml(cfg, resolve=True)))
        (Path(tmp) / "command.txt").write_text(command_text(overrides))
        client.log_artifacts(run_id, tmp)

    seed = int(cfg.seed)
    source = None
    if plan.source is not None:
        # SPEC 6, Table 4: phase 1 trains on the source map until convergence, always under SPEC 2's stop rule
        # (length and identical both converged, whatever convergence.criterion heads), so the source Q table
        # handed to env2 is the same for every criterion; source/episodes_to_convergence is the configured one's
        conv = {"patience": int(cfg.convergence.patience), "stop": True,
                "criterion": str(cfg.convergence.criterion)}
        update, close = _episode_bar(f"{plan.run_name} [source {plan.source.name}]", int(cfg.train.max_episodes),
                                     show, position)
        try:
            source = train(cfg.algorithm, plan.source, seed, cfg.train, conv, progress=update)
        finally:
            close()
    update, close = _episode_bar(plan.run_name, int(cfg.train.max_episodes), show, position)
    try:
        result = train(cfg.algorithm, plan.grid, seed, cfg.train, cfg.convergence,
                       init_q=source.q_table if source is not None else None, progress=update)
    finally:
        close()

    all_series = cfg.tracking.get("series", "charted") == "all"
    metrics = dict(result.summary())
    rows = tracking.series_rows(_series(result, all_series), result.episodes["episode"], prefix="train/")
    if source is not None:
        rows += tracking.series_rows(_series(source, all_series), source.episodes["episode"], prefix="source/train/")
        metrics.update({f"source/{k}": v for k, v in source.summary().items()})
    tracking.log_rows(client, run_id, rows + tracking.metric_rows(metrics))
    client.set_tag(run_id, "mlflow.note.content", run_description(cfg, plan, metrics))

    with tempfile.TemporaryDirectory(prefix="qpp-run-") as tmp:
        art = Path(tmp)
        with _writing(out, "episode records"):
            if out is not None:
                write_episodes_csv(out / "episodes.csv", result.episodes)
        write_episodes_csv(art / EPISODES_ARTIFACT, result.episodes)
        np.save(art / "q_table.npy", np.ascontiguousarray(result.q_table, dtype=np.float64), allow_pickle=False)
        if source is not None:
            write_episodes_csv(art / f"source_{EPISODES_ARTIFACT}", source.episodes)
        if cfg.tracking.get("figures", "none") == "all":
            _save_figures(art, plan, result, source)
        with _writing(artifacts, "run's artifacts"):
            client.log_artifacts(run_id, str(art))

    return metrics


def switches_on(algorithm: Any) -> list[str]:
    """The paper's switches (README letters L, B, C, S, T, P, PT, E, R, D) that `algorithm` turns on, then the
    classical baselines' pieces (``model=<kind>``, ``traces``)."""
    a = algorithm
    on = [("L", a.learning_rate.schedule == "paper"), ("B", a.backtrack.enabled), ("C", a.chains.enabled),
          ("S", a.chains.enabled and a.chains.share), ("T", a.subtargets.enabled),
          ("P", a.apf.enabled), ("PT", a.subtargets.enabled and a.subtargets.potential),
          ("E", a.epsilon.schedule == "pathnum"), ("R", a.distance_reward.enabled), ("D", a.dyna2.enabled),
          (f"model={a.model.kind}", a.model.kind != "none"), ("traces", a.traces.enabled)]
    return [name for name, enabled in on if enabled]


def run_description(cfg: Any, plan: Plan, summary: dict[str, Any] | None = None) -> str:
    """The run's description (tag ``mlflow.note.content``, the run page's About text): preset, switches on, map,
    seed and, once trained, the outcome."""
    switches = switches_on(cfg.algorithm)
    where = f"on {plan.grid.name}" + (f" after {plan.source.name}" if plan.source is not None else "")
    text = f"{cfg.algorithm.name} ({' '.join(switches) or 'no switches'}) {where}, seed {cfg.seed}"
    if summary is None:
        return text + ": training"
    e = summary.get("episodes_to_convergence")
    outcome = (f"converged at episode {e:.0f}" if e is not None and summary.get("converged")
               else f"not converged in {summary.get('n_episodes', 0):.0f} episodes")
    path, optimal = summary.get("path_length"), summary.get("optimal_length")
    if path is not None and math.isfinite(path):
        outcome += f", greedy path {path:.4g} (optimal {optimal:.4g})"
    else:
        outcome += ", greedy path does not reach the goal"
    return f"{text}: {outcome}, {summary.get('train_seconds', 0.0):.3g} s of training."


"""The run's artifact with every per-episode record (`qpp.learn.RECORD_FIELDS`), gzip-compressed CSV; the
Hydra job folder keeps a plain ``episodes.csv``."""


def _save_figures(art: Path, plan: Plan, result: Any, source: Any) -> None:
    """``path.png`` (and ``source_path.png`` for a transfer run): the learned greedy path against the optimal one;
    ``q_values.png``: max_a Q per cell with the greedy path.
    Drawn only with ``tracking.figures=all``; the report draws the figures it shows from ``q_table.npy``."""
    from qpp.planning import scored_plan
    from qpp.plots import save_path_png, save_q_heatmap_png

    def optimal(grid: Grid) -> list | None:
        found = scored_plan(grid)  # off the default path: only runs that draw figures plan here
        return list(found.path) if found else None

    subs = {"sub-targets": result.subtargets} if result.subtargets else None
    save_path_png(art / "path.png", plan.grid, result.path if result.reached_goal else None,
                  optimal(plan.grid), markers=subs, title=_png_title(plan.run_name, plan.grid, result))
    save_q_heatmap_png(art / "q_values.png", plan.grid, result.q_table,
                       result.path if result.reached_goal else None, title=f"{plan.run_name}: max_a Q per cell")
    if source is not None:
        save_path_png(art / "source_path.png", plan.source, source.path if source.reached_goal else None,
                      optimal(plan.source), title=_png_title(f"{plan.run_name} [source]", plan.source, source))


def run_ends(values: Any) -> Any:
    """Boolean mask of the first and last entry of each stretch of equal values (NaN equals NaN).

    Carrying each kept value forward to the next kept entry rebuilds `values` exactly."""
    import numpy as np

    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return np.zeros(0, dtype=bool)
    same = (v[1:] == v[:-1]) | (np.isnan(v[1:]) & np.isnan(v[:-1]))
    keep = np.ones(v.size, dtype=bool)
    keep[1:-1] = ~(same[:-1] & same[1:])
    return keep


def _series(result: Any, every: bool = False) -> dict[str, Any]:
    """The series of a run to log as MLflow metrics.

    ``every`` (``tracking.series=all``): each of `SERIES` at every episode, but a series that is zero
    throughout (its piece is off: planning updates without a model, share-set sizes without chains) is left
    out unless in `ALWAYS_LOGGED`. Otherwise `CHARTED`: ``steps`` whole, ``greedy_path_length`` at the ends of
    its stretches of equal values (the entries `run_ends` drops are NaN, which `log_series` skips).
    EPISODES_ARTIFACT has every column either way."""
    import numpy as np

    if every:
        return {name: result.episodes[name] for name in SERIES
                if name in ALWAYS_LOGGED or np.any(result.episodes[name] != 0)}
    greedy = np.asarray(result.episodes["greedy_path_length"], dtype=float)
    return {"steps": result.episodes["steps"], "greedy_path_length": np.where(run_ends(greedy), greedy, np.nan)}


def _png_title(name: str, grid: Grid, result: Any) -> str:
    e = result.episodes_to_convergence
    conv = f"converged at episode {e}" if e is not None else f"not converged in {result.n_episodes} episodes"
    return f"{name}: {conv}"


# --------------------------------------------------------------------------------------------------
# Sweep bookkeeping


def _marker_dir(sweep_dir: str | Path) -> Path:
    return Path(sweep_dir) / MARKERS


def _write_marker(sweep_dir: str | Path, num: Any, outcome: dict[str, Any]) -> None:
    """The job's outcome for the sweep summary; a sweep folder that cannot take it (full) is logged, and the
    summary counts the job as never reported."""
    folder = _marker_dir(sweep_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{num}.json.tmp"
        tmp.write_text(tracking.scrub(json.dumps({k: _jsonable(v) for k, v in outcome.items()}, default=str)))
        tmp.replace(folder / f"{num}.json")
    except OSError as e:
        log.error("job %s: could not record its outcome in %s: %s", num, folder, _one_line(e))


def read_markers(sweep_dir: str | Path) -> list[dict[str, Any]]:
    """The outcomes the jobs of a sweep left (see MARKERS), in job order."""
    folder = _marker_dir(sweep_dir)
    found = []
    for path in sorted(folder.glob("*.json"), key=lambda p: int(p.stem) if p.stem.isdigit() else -1):
        try:
            found.append(json.loads(path.read_text()))
        except (OSError, ValueError):
            continue
    return found


def count_outcomes(outcomes: Sequence[dict[str, Any]]) -> dict[str, int]:
    """Jobs per status: FINISHED, SKIPPED, FAILED (run raised), INVALID (config error), KILLED."""
    counts = {"FINISHED": 0, "SKIPPED": 0, "FAILED": 0, "INVALID": 0, "KILLED": 0}
    for o in outcomes:
        counts[str(o.get("status"))] = counts.get(str(o.get("status")), 0) + 1
    return counts


def count_jobs(config: DictConfig) -> int | None:
    """Number of jobs the basic (or qpp) sweeper will launch (config sweep params + command line), or None."""
    try:
        if not str(config.hydra.sweeper.get("_target_", "")).endswith(("BasicSweeper", "QppSweeper")):
            return None
        from hydra.core.override_parser.overrides_parser import OverridesParser

        from hydra_plugins.qpp_sweeper import expand_maps_dir

        params = config.hydra.sweeper.get("params") or {}
        args = [f"{k}={v}" for k, v in params.items()] + list(config.hydra.overrides.task)
        if str(config.hydra.sweeper.get("_target_", "")).endswith("QppSweeper"):
            args = expand_maps_dir(config, args)
        sizes: dict[str, int] = {}
        for override in OverridesParser.create().parse_overrides(args):
            key = override.get_key_element()
            sizes[key] = len(list(override.sweep_string_iterator())) if override.is_sweep_override() else 1
        return math.prod(sizes.values())
    except Exception:  # noqa: BLE001 - a progress total is a nicety
        return None


def check_sweep_names(config: DictConfig) -> None:
    """`check_names` on the sweep config and on every value the sweep gives a key of NAME_KEYS (before Hydra
    makes any job folder from them)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    check_names(config)
    params = config.hydra.sweeper.get("params") or {}
    args = [f"{k}={v}" for k, v in params.items()] + list(config.hydra.overrides.task)
    try:
        parsed = OverridesParser.create().parse_overrides(args)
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
    `hydra_plugins.qpp_sweeper.expand_maps_dir`), or that is given to a single run or another sweeper."""
    folder = OmegaConf.select(config, "maps.dir", default=None)
    if not folder:
        return
    if not multirun:
        raise ConfigError(f"config key maps.dir={folder}: a folder of maps is a sweep: add -m "
                          "(e.g. -m experiment=generalisation maps.dir=...)")
    if not str(config.hydra.sweeper.get("_target_", "")).endswith("QppSweeper"):
        raise ConfigError(f"config key maps.dir={folder}: needs qpp's sweeper (hydra/sweeper=qpp, the default)")
    from hydra_plugins.qpp_sweeper import expand_maps_dir

    expand_maps_dir(config, [])


class _SweepState:
    """The launching process's sweep state (module level: Hydra pickles callbacks to the workers)."""

    def __init__(self) -> None:
        self.result: dict[str, int] | None = None
        self.config: DictConfig | None = None
        """The running sweep's config (set by on_multirun_start, cleared by its summary): cli's summary if
        Hydra itself stops half-way (a sweep folder that fills up)."""
        self.folder: Path | None = None
        """The Hydra run or sweep folder of this process's run or sweep (for cli's error line)."""
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, sweep_dir: Path, total: int | None, show: bool) -> None:
        """Follow the sweep's job markers: a tqdm bar on a terminal (`show`), else a `progress_line` each
        tenth of the sweep (serial and parallel launchers alike: the markers are what the jobs leave)."""
        self.result = None
        self._stop.clear()
        bar = None
        if show:
            from tqdm import tqdm

            bar = tqdm(total=total, desc="sweep", unit="job", position=0, dynamic_ncols=True)
        started = time.monotonic()
        every = max(1, (total or 10) // 10)

        def poll() -> None:
            seen = said = 0
            while True:
                stopping = self._stop.wait(0.5 if bar is not None else 2.0)
                outcomes = read_markers(sweep_dir)
                if len(outcomes) != seen:
                    c = count_outcomes(outcomes)
                    if bar is not None:
                        bar.set_postfix(run=c["FINISHED"], skipped=c["SKIPPED"],
                                        failed=c["FAILED"] + c["INVALID"] + c["KILLED"], refresh=False)
                        bar.update(len(outcomes) - seen)
                    elif len(outcomes) - said >= every and not stopping:
                        _say(progress_line(c, len(outcomes), total, time.monotonic() - started))
                        said = len(outcomes)
                    seen = len(outcomes)
                if stopping:
                    if bar is not None:
                        bar.close()
                    return

        self._thread = threading.Thread(target=poll, name="qpp-sweep-progress", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None


SWEEP = _SweepState()


def _duration(seconds: float) -> str:
    seconds = max(0, round(seconds))
    if seconds < 60:
        return f"{seconds} s"
    minutes, seconds = divmod(seconds, 60)
    if minutes < 60:
        return f"{minutes} min {seconds:02d} s"
    hours, minutes = divmod(minutes, 60)
    return f"{hours} h {minutes:02d} min"


def progress_line(counts: dict[str, int], done: int, total: int | None, elapsed: float) -> str:
    """``qpp sweep: k/N jobs done (r run, s skipped, f failed), ETA ...``: the sweep's progress without a terminal.
    The ETA assumes the remaining jobs take as long on average as the done ones."""
    failed = counts.get("FAILED", 0) + counts.get("INVALID", 0) + counts.get("KILLED", 0)
    text = (f"qpp sweep: {done}/{total if total is not None else '?'} jobs done ({counts.get('FINISHED', 0)} run, "
            f"{counts.get('SKIPPED', 0)} skipped, {failed} failed), {_duration(elapsed)} so far")
    if total and done and done < total:
        text += f", ETA {_duration(elapsed / done * (total - done))}"
    return text


class SweepCallback(Callback):
    """Hydra callback (conf/hydra/callbacks/qpp.yaml): the work done once per run or sweep, before any job.

    Creates the MLflow schema and experiment (so parallel jobs never race on them), compiles the numba
    kernels once if their cache is cold (so workers only read it), shows a progress line, and at the end prints the
    sweep summary and records it for the exit status. Stateless: Hydra pickles it to the workers.
    """

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        """Before Hydra makes the run folder: a bad config, map, name, output folder or store is one line, exit 2."""
        try:
            check_maps_dir(config, multirun=False)
            plan = prepare(_without_hydra(config))  # names first: hydra.run.dir is made of them
            experiment_id = tracking.open_experiment(plan.target)
            check_artifact_root(tracking.client(plan.uri), experiment_id)
            SWEEP.folder = check_writable(str(config.hydra.run.dir), "output folder (hydra.run.dir)")
        except USER_ERRORS as e:
            # Hydra turns a callback's Exception into a warning; SystemExit stops before the run folder is made
            _say(f"error: {_one_line(e)}")
            raise SystemExit(2) from None

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        sweep_dir = SWEEP.folder = Path(str(config.hydra.sweep.dir)).absolute()
        try:
            check_sweep_names(config)  # before any folder is made of them
            check_maps_dir(config, multirun=True)
            target = self._target(config)
            uri, name = target.uri, target.experiment
            if target.db is not None and target.db.exists():
                tracking.check_store(uri)  # corrupt, half-created or another MLflow's: refused once, here
            known = tracking.known_experiment(uri, name)  # ~ms; MLflow's imports cost ~1.6 s before any job
            if known is not None:
                experiment_id, location = known
                check_artifact_root(None, experiment_id, location)
                warning = tracking.foreign_artifacts(uri, name, location)
                if warning:
                    _say(f"warning: {warning}")
            else:
                experiment_id = tracking.open_experiment(target)
                check_artifact_root(tracking.client(uri), experiment_id)
            shutil.rmtree(_marker_dir(sweep_dir), ignore_errors=True)
            check_writable(_marker_dir(sweep_dir), "sweep folder (hydra.sweep.dir)")
        except USER_ERRORS as e:
            # Hydra turns a callback's Exception into a warning; SystemExit stops the sweep before any job
            _say(f"error: {_one_line(e)}")
            raise SystemExit(2) from None
        from qpp.learn import kernels_cached

        if not kernels_cached():
            warm_kernels()  # compile here once, so that parallel workers only load the cache
        SWEEP.config = config
        warning = variant.sweep_warning(name, list(config.hydra.overrides.task), config.hydra.sweeper.get("params"))
        if warning:
            _say(warning)
        total = count_jobs(config)
        _say(f"qpp sweep: {total if total is not None else '?'} jobs into MLflow experiment '{name}' "
             f"(id {experiment_id}) at {uri}; sweep dir {sweep_dir}")
        SWEEP.start(sweep_dir, total, _progress_enabled())

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        _scrub_files(Path(str(config.hydra.sweep.dir)), ("multirun.yaml",))
        summarize_sweep(config)

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        """In the job's process, after Hydra saved the job's config: user info of URIs out of Hydra's files."""
        if config.hydra.output_subdir is not None:
            _scrub_files(Path(str(config.hydra.runtime.output_dir)) / str(config.hydra.output_subdir),
                         ("config.yaml", "hydra.yaml", "overrides.yaml"))
        if config.hydra.mode == RunMode.MULTIRUN:
            _scrub_files(Path(str(config.hydra.sweep.dir)), ("multirun.yaml",))

    @staticmethod
    def _target(config: DictConfig) -> tracking.Target:
        """Where the runs of `config` go (`qpp.tracking.target`)."""
        try:
            return tracking.target(config)
        except OmegaConfBaseException as e:
            raise ConfigError(_one_line(e)) from None


def _reap_sweep(config: DictConfig, patience: float = 10.0) -> None:
    """After an interrupted sweep: its runs left RUNNING by workers that died with it (joblib kills its workers
    on Ctrl-C) end KILLED; waits up to `patience` seconds for this process's workers to go."""
    import time

    try:
        target = SweepCallback._target(config)
        uri, name = target.uri, target.experiment
        known = tracking.known_experiment(uri, name)
        c = tracking.client(uri)
        experiment_id = known[0] if known else c.get_experiment_by_name(name).experiment_id
        deadline = time.monotonic() + patience
        while True:
            running = c.search_runs([experiment_id], filter_string="attributes.status = 'RUNNING'", max_results=1000)
            _, alive = lease.reap(c, running, "interrupted (the sweep was interrupted and its worker ended)", False)
            mine = [r for r in alive if lease.child_of(r.data.tags, os.getpid())]
            if not mine or time.monotonic() > deadline:
                return
            time.sleep(0.2)
    except Exception as e:  # noqa: BLE001 - never mask the interruption; the next start marks them
        log.warning("could not mark the interrupted sweep's runs KILLED: %s", _one_line(e))


def _scrub_files(folder: Path, names: Sequence[str]) -> None:
    """Rewrite the files `names` of `folder` that hold a URI's user info without it (`tracking.scrub`)."""
    for name in names:
        path = folder / name
        try:
            text = path.read_text()
            clean = tracking.scrub(text)
            if clean != text:
                path.write_text(clean)
        except OSError:
            continue  # absent, or a full folder: Hydra itself reports that one


def _without_hydra(config: DictConfig) -> DictConfig:
    """The job's config as the task function gets it (a callback's config also holds the hydra node)."""
    from omegaconf import open_dict, read_write

    cfg = config.copy()
    with read_write(cfg), open_dict(cfg):
        cfg.pop("hydra", None)
    return cfg


def summarize_sweep(config: DictConfig, head: str = "qpp sweep done") -> None:
    """The sweep summary from the jobs' markers (stderr), recorded in SWEEP.result for the exit status."""
    SWEEP.stop()
    SWEEP.config = None
    sweep_dir = Path(str(config.hydra.sweep.dir))
    outcomes = read_markers(sweep_dir)
    c = count_outcomes(outcomes)
    total = count_jobs(config)
    missing = (total - len(outcomes)) if total is not None and total > len(outcomes) else 0
    c["MISSING"] = missing
    SWEEP.result = c
    failed = c["FAILED"] + c["INVALID"] + c["KILLED"] + missing
    text = (f"{head}: {len(outcomes)} jobs: {c['FINISHED']} run, {c['SKIPPED']} skipped "
            f"(a FINISHED run with the same run key exists; rerun=true forces), {failed} failed")
    if missing:
        text += f" ({missing} never reported)"
    _say(text + f"; sweep dir {sweep_dir}")
    bad = [o for o in outcomes if o.get("status") in ("FAILED", "INVALID", "KILLED")]
    for o in bad[:20]:
        _say(f"  {o.get('status', '?').lower()}: job {o.get('job')} ({' '.join(o.get('overrides') or [])}): "
             f"{o.get('error', '')}")
    if len(bad) > 20:
        _say(f"  ... and {len(bad) - 20} more (see {_marker_dir(sweep_dir)})")


# --------------------------------------------------------------------------------------------------
# Hydra entry


CONF_DIR = Path(__file__).resolve().parent.parent / "conf"
"""The project's conf/ folder (absolute: a module-relative "../conf" would be looked up as a Python package
when the task function is imported as pipelines.train, and the editable install only maps qpp and pipelines)."""


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="config")
def main(cfg: DictConfig) -> dict[str, Any]:
    """Hydra task function: one job = one `run_job`. In a multirun a failing job never stops the sweep."""
    from pipelines import configure

    configure()  # a worker process's own (what cli set in the launching one)
    hc = HydraConfig.get()
    overrides = list(hc.overrides.task)
    declared = variant.declared_values(hc.sweeper.get("params"))
    output_dir = hc.runtime.output_dir
    in_process = "BasicLauncher" in str(hc.launcher.get("_target_", ""))
    if hc.mode != RunMode.MULTIRUN:
        try:
            outcome = run_job(cfg, output_dir=output_dir, overrides=overrides, declared=declared)
        except USER_ERRORS as e:
            _say(f"error: {_one_line(e)}")
            sys.exit(2)
        _report(outcome)
        return outcome

    num, sweep_dir = hc.job.num, hc.sweep.dir
    show = _progress_enabled() and in_process  # parallel workers: the sweep line only
    try:
        outcome = run_job(cfg, output_dir=output_dir, overrides=overrides, show_progress=show, progress_position=1,
                          watch_parent=not in_process, declared=declared)
    except USER_ERRORS as e:
        # refused before any run (INVALID), or a folder found full during the run (its run ended FAILED)
        outcome = {"status": "FAILED" if getattr(e, "run_id", None) else "INVALID", "error": _one_line(e)}
        _say(f"error: job {num} ({' '.join(overrides)}): {_one_line(e)}")
    except KeyboardInterrupt:
        _write_marker(sweep_dir, num, {"status": "KILLED", "job": num, "overrides": overrides,
                                       "error": "interrupted"})
        raise
    except Exception as e:  # noqa: BLE001 - marked FAILED in MLflow by run_job; the sweep goes on
        outcome = {"status": "FAILED", "error": f"{type(e).__name__}: {_one_line(e)}"}
        log.error("job %s (%s) failed", num, " ".join(overrides), exc_info=True)
    outcome.update(job=num, overrides=overrides)
    _write_marker(sweep_dir, num, outcome)
    _report(outcome)
    return outcome


def _report(outcome: dict[str, Any]) -> None:
    status = outcome.get("status")
    name = outcome.get("run_name")
    if status == "SKIPPED":
        log.info("%s: skipped, FINISHED run %s has the same run key (rerun=true forces)", name, outcome["run_id"])
    elif status == "FINISHED":
        e = outcome.get("episodes_to_convergence")
        conv = f"converged at episode {e}" if e is not None else f"censored at {outcome.get('n_episodes')} episodes"
        log.info("%s: %s, path %s (optimal %s), trained in %.3g s; MLflow run %s", name, conv,
                 outcome.get("path_length"), outcome.get("optimal_length"), outcome.get("train_seconds") or 0.0,
                 outcome.get("run_id"))


def _hydra_message(e: BaseException) -> str:
    """One line for a Hydra composition or override error (unknown preset or map, wrong type, ...)."""
    from hydra.errors import MissingConfigException

    lines = [line.strip() for line in str(e).strip().splitlines() if line.strip()]
    typo = re.match(r"Could not override '([^']+)'", lines[0]) if lines else None
    if typo is not None:  # Hydra suggests +key=..., which would add the typo: name the schema's key instead
        message = unknown_key_message(typo.group(1))
        if message is not None:
            return message
    if isinstance(e, MissingConfigException):
        first = lines[0] if lines else type(e).__name__  # the rest lists options and the search path
        if e.options:
            first += "; available: " + ", ".join(sorted(o for o in e.options if not o.endswith("_schema")))
    else:
        first = " ".join(lines) or type(e).__name__
    cause = e.__cause__
    if isinstance(cause, OmegaConfBaseException):
        first += ": " + str(cause).strip().splitlines()[0]
    return _one_line(first)


def yaml_message(e: Exception) -> str:
    """One line ``FILE:LINE:COL: invalid YAML: problem (context at LINE:COL)`` for a YAML error (1-based)."""
    mark = getattr(e, "problem_mark", None) or getattr(e, "context_mark", None)
    problem = getattr(e, "problem", None) or str(e)
    where = f"{mark.name}:{mark.line + 1}:{mark.column + 1}" if mark is not None else "config file"
    text = f"{where}: invalid YAML: {problem}"
    context, cmark = getattr(e, "context", None), getattr(e, "context_mark", None)
    if context and cmark is not None and cmark is not mark:
        text += f" ({context} at {cmark.line + 1}:{cmark.column + 1}; check the indentation)"
    return _one_line(text)


def _register_sweeper() -> None:
    """Register hydra/sweeper=qpp's class with Hydra (an editable install hides it from Hydra's plugin scan).

    The scan runs first (`Plugins.instance`): it re-executes the plugin modules, and the sweeper must
    subclass the `BasicSweeper` that results."""
    from hydra.core.plugins import Plugins

    plugins = Plugins.instance()
    from hydra_plugins.qpp_sweeper import QppSweeper

    plugins.register(QppSweeper)


LAUNCHER_LOGGERS = ("hydra._internal.core_plugins.basic_launcher", "hydra_plugins.hydra_joblib_launcher._core",
                    "hydra_plugins.hydra_joblib_launcher.joblib_launcher",
                    "hydra_plugins.hydra_submitit_launcher.submitit_launcher")
"""Hydra's launchers: "Launching N jobs locally", one "#k : overrides" line per job, joblib's
"Joblib.Parallel(n_jobs=...) is launching N jobs" (INFO lines, hidden unless ``-v``; qpp's sweep line and
per-job result lines say the same)."""


class _Quiet(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno > logging.INFO


_QUIET = _Quiet()


def _quiet_launchers(quiet: bool) -> None:
    """Hide (or show again) the INFO lines of `LAUNCHER_LOGGERS`; their warnings and errors always show."""
    for name in LAUNCHER_LOGGERS:
        logger = logging.getLogger(name)
        logger.removeFilter(_QUIET)
        if quiet:
            logger.addFilter(_QUIET)


def cli() -> int:
    """``python -m pipelines.train``: run Hydra's main and turn user mistakes into one line and exit 2.

    ``-v`` (or ``--verbose``) anywhere on the command line shows Hydra's launcher lines (`LAUNCHER_LOGGERS`).
    Exit status: 0 on success (a multirun: every job FINISHED or SKIPPED), 1 when a multirun job failed
    (or a single run raised), 2 for a user mistake (bad config, map, override or tracking store; an output,
    sweep or artifact folder that is read-only or full), 130 on Ctrl-C, 143 on SIGTERM during a run.
    """
    from hydra.errors import ConfigCompositionException, OverrideParseException

    from pipelines import configure

    configure()  # before MLflow is imported: telemetry off, the project's mlflow.db as the default store
    sys.argv[1:] = tracking.take_credentials(sys.argv[1:])  # a password never reaches Hydra's config or files
    os.environ.setdefault("QPP_ARGV", shlex.join(command_argv()))
    verbose = any(a in ("-v", "--verbose") for a in sys.argv[1:])
    sys.argv[1:] = [a for a in sys.argv[1:] if a not in ("-v", "--verbose")]
    _quiet_launchers(not verbose)
    logging.raiseExceptions = False  # a log file on a full disk: no "--- Logging error ---" tracebacks
    user_full_error = os.environ.get("HYDRA_FULL_ERROR")
    if user_full_error is None:
        os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra re-raises, and this function prints one line
    SWEEP.result = SWEEP.config = SWEEP.folder = None
    _register_sweeper()
    try:
        main()
    except SystemExit as e:
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except KeyboardInterrupt as e:
        SWEEP.stop()
        if SWEEP.config is not None:
            _reap_sweep(SWEEP.config)
        _say(f"error: interrupted ({'SIGTERM' if isinstance(e, Terminated) else 'Ctrl-C'})")
        return 143 if isinstance(e, Terminated) else 130
    except USER_ERRORS as e:
        _say(f"error: {_one_line(e)}")
        return 2
    except (ConfigCompositionException, OverrideParseException, OmegaConfBaseException) as e:
        if user_full_error is not None:
            raise
        _say(f"error: {_hydra_message(e)}")
        return 2
    except yaml.YAMLError as e:  # a config file Hydra loads (a user's conf/map/mine.yaml) is not valid YAML
        if user_full_error is not None:
            raise
        _say(f"error: {yaml_message(e)}")
        return 2
    except OSError as e:
        # Hydra's own files (a job folder's .hydra/) when a folder fills up or turns read-only half-way
        if e.errno not in FOLDER_ERRNOS or user_full_error is not None:
            raise
        where = e.filename or (f"the Hydra folder {SWEEP.folder}" if SWEEP.folder else "Hydra's job files")
        _say(f"error: cannot write {where}: {e.strerror or e}")
        if SWEEP.config is not None:
            summarize_sweep(SWEEP.config, head="qpp sweep stopped")
        return 2
    finally:
        SWEEP.stop()
        if user_full_error is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
    result = SWEEP.result
    if result:
        if result.get("INVALID"):
            return 2
        if result.get("FAILED") or result.get("KILLED") or result.get("MISSING"):
            return 1
    return 0


if __name__ == "__main__":
    # Re-import under the package name, so that the task function and the callback that joblib and
    # submitit pickle are `pipelines.train.*` (importable in the workers), not `__main__.*`.
    from pipelines.train import cli as _cli

    code = _cli()
    import gc

    gc.freeze()  # exiting: the interpreter's shutdown then skips a cyclic-GC walk over every library (~0.5 s)
    sys.exit(code)
