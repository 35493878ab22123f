"""What names a run: its run key, its params (the config flattened), the code version, and the runs of a key."""

from __future__ import annotations

import functools
import hashlib
import json
import re
import subprocess
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from qpp.tracking import schema
from qpp.tracking.uri import scrub

RUN_KEY_EXCLUDED = ("tracking", "hydra", "rerun")
"""Top-level config keys left out of the run key: where a run is logged, never what it computes."""

PARAM_MAX_CHARS = 500
"""Param values longer than this, or spanning lines (map layouts), are logged as 'sha256:<16 hex>'.

MLflow's own limit is 6000 characters; the full value is always in the run's config.yaml artifact.
"""


def _plain(cfg: Any) -> Any:
    """A resolved plain-Python copy of a config (DictConfig, dataclass or mapping)."""
    from omegaconf import DictConfig, ListConfig, OmegaConf

    if isinstance(cfg, (DictConfig, ListConfig)):
        return OmegaConf.to_container(cfg, resolve=True, throw_on_missing=False)
    if hasattr(cfg, "__dataclass_fields__"):
        return OmegaConf.to_container(OmegaConf.structured(cfg), resolve=True)
    return cfg


def run_key(cfg: Any) -> str:
    """sha256 (hex) of the resolved config without the keys in RUN_KEY_EXCLUDED.

    Two runs with the same key compute the same thing (same variant, map, seed, schedules, experiment).
    The config is serialised as canonical JSON (sorted keys, no spaces). Maps count by their contents, not
    their files' paths (`qpp.maps.content_keyed`).
    """
    from qpp.maps import content_keyed

    plain = _plain(cfg)
    kept = content_keyed({k: v for k, v in plain.items() if k not in RUN_KEY_EXCLUDED})
    text = json.dumps(kept, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def param_value(value: Any) -> str:
    """One config value as an MLflow param: None -> ``null``, booleans -> ``true``/``false`` (as typed on the
    command line), lists -> JSON; multi-line or long values -> ``sha256:<16 hex>`` of the text; user info of
    URIs removed (`scrub`)."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        text = json.dumps(value, default=str)
    else:
        text = str(value)
    if "\n" in text or len(text) > PARAM_MAX_CHARS:
        return "sha256:" + hashlib.sha256(text.encode()).hexdigest()[:16]
    return scrub(text)


def flatten_params(cfg: Any) -> dict[str, str]:
    """The resolved config flattened to MLflow params: dotted keys, `param_value` values (an empty mapping:
    ``{}``)."""
    out: dict[str, str] = {}

    def walk(node: Any, prefix: str) -> None:
        if isinstance(node, Mapping):
            if not node and prefix:
                out[prefix] = "{}"
            for k, v in node.items():
                walk(v, f"{prefix}.{k}" if prefix else str(k))
        else:
            out[prefix] = param_value(node)

    walk(_plain(cfg), "")
    return out


@functools.lru_cache(maxsize=1)
def git_commit() -> str:
    """HEAD's commit of the checkout holding the qpp package, with ``-dirty`` when tracked files changed;
    'unknown' outside a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return (head + "-dirty" if dirty else head) if head else "unknown"


# --------------------------------------------------------------------------------------------------
# The runs of a key


def find_runs(c: Any, experiment_id: str, key: str, statuses: Iterable[str] = ("FINISHED",)) -> list:
    """Runs of the experiment with tag ``qpp.run_key`` = `key` and one of `statuses`, newest first."""
    statuses = set(statuses)
    if not re.fullmatch(r"[0-9a-f]{64}", key):
        raise ValueError(f"not a run key: {key!r}")
    found = c.search_runs(
        [experiment_id], filter_string=f"tags.`{schema.RUN_KEY}` = '{key}'", max_results=1000,
        order_by=["attributes.start_time DESC"],
    )
    return [r for r in found if r.info.status in statuses]  # the filter grammar has no OR on status


def finished_keys(uri: str, experiment: str) -> tuple[str, dict[str, tuple[str, str, dict[str, float]]]] | None:
    """(experiment id, {run key: (run id, run name, latest metrics)}) of the newest FINISHED run of each run key of
    MLflow experiment `experiment` that has no RUNNING run: what a resumed sweep's jobs would find, in one query
    (`qpp.sweep.prefilter`). A SQLite store is read with sqlite3 (no MLflow import, ~ms for thousands of runs),
    anything else through the client; None when it cannot tell (no such experiment yet, a locked or foreign store,
    a server that does not answer)."""
    import sqlite3

    from qpp.tracking import _mlflow_sqlite
    from qpp.tracking.experiments import known_experiment
    from qpp.tracking.uri import resolve_uri, sqlite_path

    uri = resolve_uri(uri)
    if sqlite_path(uri) is not None:
        known = known_experiment(uri, experiment)
        if known is None:
            return None
        db = sqlite_path(uri)
        try:
            chosen = newest_finished(_mlflow_sqlite.key_runs(db, known[0], schema.RUN_KEY))
            metrics = _mlflow_sqlite.latest_metrics(db, [run_id for run_id, _ in chosen.values()])
        except sqlite3.Error:
            return None
        return known[0], {key: (run_id, name, metrics.get(run_id, {})) for key, (run_id, name) in chosen.items()}
    try:
        from qpp.tracking.store import client

        return finished_keys_of(client(uri), experiment)
    except Exception:  # noqa: BLE001 - the jobs ask the store themselves, and say what is wrong
        return None


def finished_keys_of(c: Any, experiment: str) -> tuple[str, dict[str, tuple[str, str, dict[str, float]]]] | None:
    """`finished_keys` through an MLflow client (``search_runs``, a page of 1,000 runs a call)."""
    found = c.get_experiment_by_name(experiment)
    if found is None or found.lifecycle_stage != "active":
        return None
    runs: list = []
    for status in ("FINISHED", "RUNNING"):
        token = None
        while True:
            page = c.search_runs([found.experiment_id], filter_string=f"attributes.status = '{status}'",
                                 max_results=1000, page_token=token)
            runs.extend(page)
            token = page.token
            if not token:
                break
    rows = [(r.data.tags[schema.RUN_KEY], r.info.status, r.info.start_time or 0, r) for r in runs
            if schema.RUN_KEY in r.data.tags]
    return str(found.experiment_id), {key: (r.info.run_id, r.info.run_name or "", dict(r.data.metrics))
                                      for key, r in newest_finished(rows).items()}


def newest_finished(rows: Iterable[tuple[str, str, int, Any]]) -> dict[str, Any]:
    """{run key: item} of the newest FINISHED row of each key with no RUNNING row, from rows (run key, status,
    start time, item): the run a job of that key would skip to (`qpp.tracking.lease.claim`); a key with a RUNNING
    run is left to its job, which waits for it or reaps it."""
    newest: dict[str, tuple[int, Any]] = {}
    running = set()
    for key, status, start, item in rows:
        if status == "RUNNING":
            running.add(key)
        elif key not in newest or start > newest[key][0]:
            newest[key] = (start, item)
    return {key: item for key, (_, item) in newest.items() if key not in running}


def mark_stale_running(c: Any, experiment_id: str, key: str, reason: str) -> list[str]:
    """Mark RUNNING runs with this run key KILLED (left over by a killed sweep); return their ids.

    Call it only when starting that key again: a run of the same key still alive in another process
    (the same sweep launched twice at once) would be marked too.
    """
    ids = []
    for r in find_runs(c, experiment_id, key, ("RUNNING",)):
        c.set_tag(r.info.run_id, schema.ERROR, reason)
        c.set_terminated(r.info.run_id, "KILLED")
        ids.append(r.info.run_id)
    return ids
