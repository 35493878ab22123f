"""One job: train one config and record it as one MLflow run (`run_job`), and the run's body (`train_and_log`).

`run_job` is not a pure function: it writes to the tracking store and the job folder, holds the run key's
lock, traps SIGTERM for the run's duration, and freezes the garbage collector's view of the heap after the
first run of the process. Tests and benchmarks call it directly; the Hydra task function calls it once a job.
"""

from __future__ import annotations

import os
import shlex
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from qpp import tracking, variant
from qpp.tracking import lease
from qpp.console import say
from qpp.run.artifacts import (EPISODES_FILE, command_text, draws_figures, episodes_csv, logged_series,
                               save_figures, write_episodes_csv, write_summary_json)
from qpp.run.checks import check_q_finite, check_writable, local_folder, writing
from qpp.run.lifecycle import TrackedRun, claim_run, held_key, tracked_run
from qpp.run.plan import RunPlan, open_experiment, prepare, run_description
from qpp.tracking import schema as S

COMPILING = "compiling kernels (first run only, ~20 s)"
"""Said on stderr before numba compiles the kernels (their cache is cold: a fresh clone, or edited kernels)."""


def run_job(
    cfg: DictConfig,
    output_dir: str | Path | None = None,
    overrides: Sequence[str] | None = None,
    show_progress: bool | None = None,
    progress_position: int = 0,
    watch_parent: bool = False,
    declared: dict[str, set[str]] | None = None,
    plan: RunPlan | None = None,
    checked: bool = False,
) -> dict[str, Any]:
    """Check `cfg`, train, and record exactly one MLflow run; return the outcome (summary.json's content).

    `plan`: the run already prepared (`prepare`, and `open_experiment` if its experiment id is set), else it is
    prepared here (its values checked unless `checked`: the caller did). One job per run key at a time
    (`qpp.tracking.lease`): a second job of the same key waits for the first. With `watch_parent` (a job in a worker
    process) the run ends KILLED when the launching process dies. `overrides` (the job's, as typed) and
    `declared` (the experiment's declared sweep values, `qpp.variant.declared_values`) give tag
    ``qpp.overrides``: the overrides that are not declared.

    Raises a QppError (before any run exists) for a bad config, map or tracking store, or an output or
    artifact folder that cannot be written (read-only, full). If a FINISHED run with the same run key exists in
    the experiment and ``rerun`` is false, nothing is logged and the outcome has status SKIPPED (with that
    run's id and summary metrics). RUNNING runs of the same key whose owner is gone are marked KILLED first; a
    run another process ended meanwhile is never set FINISHED. An exception during the run ends it FAILED
    (Ctrl-C or SIGTERM: KILLED), tagged ``qpp.error``, and is re-raised; a full or read-only folder found
    during the run is re-raised as an OutputError naming it (with the FAILED run's id). summary.json is
    written before the run is FINISHED.
    """
    if plan is None:
        plan = prepare(cfg, checked=checked)
    out = check_writable(output_dir, "output folder") if output_dir is not None else None
    experiment_id = plan.experiment_id or open_experiment(plan)
    client = tracking.client(plan.uri)
    outcome: dict[str, Any] = {
        "status": None, "run_id": None, "run_name": plan.run_name, "run_key": plan.key,
        "experiment": plan.experiment, "experiment_id": experiment_id, "tracking_uri": plan.uri,
        "output_dir": str(out) if out else None,
    }
    with held_key(plan.uri, plan.key):
        return _claimed(client, experiment_id, plan, cfg, out, outcome, overrides, declared,
                        progress_enabled() if show_progress is None else show_progress, progress_position,
                        watch_parent)


def _claimed(client: Any, experiment_id: str, plan: RunPlan, cfg: DictConfig, out: Path | None,
             outcome: dict[str, Any], overrides: Sequence[str] | None, declared: dict[str, set[str]] | None,
             show: bool, position: int, watch_parent: bool) -> dict[str, Any]:
    """`run_job` once the run key is held: skip, or run (and, with ``rerun``, supersede the older runs)."""
    tags = {**plan.tags, **lease.owner_tags()}
    tags[S.NOTE] = run_description(cfg, plan)
    if out is not None:
        tags[S.OUTPUT_DIR] = str(out)
    if overrides is not None:
        tags[S.OVERRIDES] = shlex.join(variant.typed_overrides(overrides, declared or {}))
    rerun = bool(cfg.get("rerun", False))
    done, run = claim_run(client, experiment_id, plan, tags, rerun, before_create=warm_kernels)
    if done is not None:
        outcome.update(status="SKIPPED", run_id=done.info.run_id)
        outcome.update({k: v for k, v in done.data.metrics.items() if "/" not in k})
        write_summary_json(out, outcome)
        return outcome
    with tracked_run(client, run, out, outcome, plan.uri, watch_parent) as tracked:
        tracked.summary = train_and_log(tracked, cfg, plan, overrides, show, position)
    if outcome["status"] != "FINISHED":  # another process ended the run meanwhile
        return outcome
    if rerun:
        for older in tracking.find_runs(client, experiment_id, plan.key, ("FINISHED",)):
            if older.info.run_id != tracked.run_id:
                client.set_tag(older.info.run_id, S.SUPERSEDED_BY, tracked.run_id)
    freeze_heap_once()
    return outcome


def train_and_log(run: TrackedRun, cfg: DictConfig, plan: RunPlan, overrides: Sequence[str] | None,
                  show: bool = False, position: int = 0) -> dict[str, Any]:
    """The body of a run: params and config first, then training, series, summary metrics and artifacts; the
    summary metrics. A full or read-only output or artifact folder raises OutputError naming it (`writing`)."""
    import numpy as np

    from qpp.learn import train
    from qpp.learn.loop import episode_cap

    client, run_id, out = run.client, run.run_id, run.out
    artifacts = local_folder(run.artifact_uri) or run.artifact_uri
    tracking.log_params(client, run_id, plan.params)
    with writing(artifacts, "run's artifacts"), tempfile.TemporaryDirectory(prefix="qpp-run-") as tmp:
        (Path(tmp) / S.CONFIG_ARTIFACT).write_text(tracking.scrub(OmegaConf.to_yaml(cfg, resolve=True)))
        (Path(tmp) / S.COMMAND_ARTIFACT).write_text(command_text(overrides))
        client.log_artifacts(run_id, tmp)

    seed = int(cfg.seed)
    source = None
    if plan.source is not None:
        # docs/readings.md §6, Table 4: phase 1 trains on the source map until convergence, always under §2's stop rule
        # (length and identical both converged, whatever convergence.criterion heads), so the source Q table
        # handed to env2 is the same for every criterion; source/episodes_to_convergence is the configured one's
        conv = {"patience": int(cfg.convergence.patience), "stop": True,
                "criterion": str(cfg.convergence.criterion)}
        update, close = episode_bar(f"{plan.run_name} [source {plan.source.name}]",
                                    episode_cap(plan.source, cfg.train), show, position)
        try:
            source = train(cfg.algorithm, plan.source, seed, cfg.train, conv, progress=update)
        finally:
            close()
        check_q_finite(source.q_table, "source phase")
    update, close = episode_bar(plan.run_name, episode_cap(plan.grid, cfg.train), show,
                                position)  # the cap the map may scale (train.episodes_per_cell)
    try:
        result = train(cfg.algorithm, plan.grid, seed, cfg.train, cfg.convergence,
                       init_q=source.q_table if source is not None else None, progress=update)
    finally:
        close()
    check_q_finite(result.q_table)  # a diverged run ends FAILED with the reason, never FINISHED with NaN values

    all_series = cfg.tracking.get("series", "charted") == "all"
    metrics = dict(result.summary())
    rows = tracking.series_rows(logged_series(result, all_series), result.episodes[S.EPISODE], prefix=S.TRAIN_PREFIX)
    if source is not None:
        rows += tracking.series_rows(logged_series(source, all_series), source.episodes[S.EPISODE],
                                     prefix=S.SOURCE_PREFIX + S.TRAIN_PREFIX)
        metrics.update({f"{S.SOURCE_PREFIX}{k}": v for k, v in source.summary().items()})
    tracking.log_rows(client, run_id, rows + tracking.metric_rows(metrics))
    client.set_tag(run_id, S.NOTE, run_description(cfg, plan, metrics))

    with tempfile.TemporaryDirectory(prefix="qpp-run-") as tmp:
        art = Path(tmp)
        text = episodes_csv(result.episodes)
        with writing(out, "episode records"):
            if out is not None:
                write_episodes_csv(out / EPISODES_FILE, result.episodes, text)
        write_episodes_csv(art / S.EPISODES_ARTIFACT, result.episodes, text)
        np.save(art / S.Q_TABLE_ARTIFACT, np.ascontiguousarray(result.q_table, dtype=np.float64), allow_pickle=False)
        if source is not None:
            write_episodes_csv(art / S.SOURCE_EPISODES_ARTIFACT, source.episodes)
        if draws_figures(cfg):
            save_figures(art, plan, result, source)
        with writing(artifacts, "run's artifacts"):
            client.log_artifacts(run_id, str(art))
    return metrics


def warm_kernels() -> None:
    """`qpp.learn.warmup`, first saying `COMPILING` when it will compile rather than load the kernels' cache."""
    from qpp.learn import kernels_cached, loop, warmup

    if not getattr(loop, "_WARM", False) and not kernels_cached():
        say(COMPILING)
    warmup()


def warm_worker() -> None:
    """What a worker process's first job would import, imported now (a pool's workers call it as they start,
    `qpp.sweep.pool`): the training entry point, MLflow's client and SQL store, and the numba kernels from their
    cache (never compiled here: a cold cache is the launching process's to fill, once). matplotlib is not: only
    the jobs that draw pictures import it."""
    import importlib

    from qpp.tracking import CLIENT_MODULES

    for name in ("pipelines.train", "qpp.sweep.task", *CLIENT_MODULES):
        try:
            importlib.import_module(name)
        except ImportError:  # an installed qpp without pipelines, or an MLflow that moved: the job imports it
            continue
    from qpp.learn import kernels_cached, warmup

    if kernels_cached():
        warmup()


def progress_enabled() -> bool:
    """tqdm bars: on when stderr is a terminal; QPP_PROGRESS=0/1 forces."""
    forced = os.environ.get("QPP_PROGRESS")
    if forced is not None:
        return forced.strip().lower() not in ("0", "false", "no", "")
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def episode_bar(desc: str, total: int, enabled: bool, position: int) -> tuple[Callable | None, Callable]:
    """(per-episode callback, close) of a tqdm bar of `total` episodes; (None, no-op) when not `enabled`."""
    if not enabled:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="ep", leave=False, position=position, dynamic_ncols=True,
               mininterval=0.2)

    def update(e: int, info: dict) -> None:
        bar.update(1)

    return update, bar.close


_heap_frozen = False


def freeze_heap_once() -> None:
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
