"""The files a run writes: its artifacts (`qpp.tracking.schema` names them), the Hydra job folder's
``summary.json`` and ``episodes.csv``, and the series it logs.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from qpp import tracking
from qpp.console import error_text
from qpp.maps import Grid
from qpp.tracking.schema import (ALWAYS_LOGGED, GREEDY_PATH_LENGTH, INT_RECORD_FIELDS, PATH_FIGURE, Q_FIGURE, SERIES,
                                 STEPS)

log = logging.getLogger("qpp.train")

SUMMARY_FILE = "summary.json"
"""The Hydra job folder's outcome of the job (status, run_id, run_key, summary metrics)."""
EPISODES_FILE = "episodes.csv"
"""The Hydra job folder's per-episode records (the run's artifact `EPISODES_ARTIFACT`, uncompressed)."""
SOURCE_PATH_FIGURE = "source_" + PATH_FIGURE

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


def _column(field: str, values: Any) -> list[str]:
    """One episodes.csv column as text: an int field as an int, any other as repr of the float; NaN empty."""
    import numpy as np

    arr = np.asarray(values, dtype=np.float64)
    nan = np.isnan(arr)
    if field in INT_RECORD_FIELDS:
        out = [str(v) for v in np.where(nan, 0.0, arr).astype(np.int64).tolist()]
    else:
        out = [repr(v) for v in arr.tolist()]
    for i in np.flatnonzero(nan).tolist():
        out[i] = ""
    return out


def episodes_csv(episodes: dict[str, Any]) -> str:
    """episodes.csv's text: one row per episode, columns = qpp.learn.RECORD_FIELDS (NaN written empty)."""
    from qpp.learn import RECORD_FIELDS

    cols = [_column(f, episodes[f]) for f in RECORD_FIELDS]
    return "\n".join([",".join(RECORD_FIELDS), *(",".join(row) for row in zip(*cols))]) + "\n"


def write_episodes_csv(path: Path, episodes: dict[str, Any], text: str | None = None) -> Path:
    """episodes.csv (`episodes_csv`, or its `text` made already) at `path`; a `path` ending in ``.gz`` is
    gzip-compressed (no time stamp in the header: the same records, the same bytes)."""
    import gzip

    text = episodes_csv(episodes) if text is None else text
    if path.suffix == ".gz":
        path.write_bytes(gzip.compress(text.encode(), compresslevel=6, mtime=0))
    else:
        path.write_text(text)
    return path


def jsonable(value: Any) -> Any:
    """`value` as JSON takes it: NaN and infinities None, numpy scalars plain."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item"):
        return jsonable(value.item())
    return value


def write_summary_json(output_dir: Path | None, outcome: dict[str, Any]) -> None:
    """summary.json in the Hydra job folder (NaN and infinities as null)."""
    if output_dir is None:
        return
    output_dir.mkdir(parents=True, exist_ok=True)
    data = {k: jsonable(v) for k, v in outcome.items()}
    text = tracking.scrub(json.dumps(data, indent=2, sort_keys=False))
    (output_dir / SUMMARY_FILE).write_text(text + "\n")


def write_summary_quietly(out: Path | None, outcome: dict[str, Any]) -> None:
    """summary.json of a failed or killed run; a folder that cannot take it is logged, never masks the error."""
    try:
        write_summary_json(out, outcome)
    except OSError as e:
        log.error("could not write %s: %s", (out or Path(".")) / SUMMARY_FILE, error_text(e))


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


def logged_series(result: Any, every: bool = False) -> dict[str, Any]:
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
    greedy = np.asarray(result.episodes[GREEDY_PATH_LENGTH], dtype=float)
    return {STEPS: result.episodes[STEPS], GREEDY_PATH_LENGTH: np.where(run_ends(greedy), greedy, np.nan)}


def draws_figures(cfg: Any, hydra: Any = None) -> bool:
    """Whether the run draws its pictures (`save_figures`): ``tracking.figures`` all, none, or first (the default):
    a job of a multirun when the sweep recorded it as the lowest seed of its variant and map
    (`qpp.sweep.first_seeds`), and every run outside a multirun. `hydra` is the job's Hydra config (None: Hydra's,
    if any)."""
    figures = cfg.tracking.get("figures", "first")
    if figures in ("all", "none"):
        return figures == "all"
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode

    if hydra is None:
        hydra = HydraConfig.get() if HydraConfig.initialized() else None
    try:
        multirun = hydra is not None and hydra.mode == RunMode.MULTIRUN
        sweep_dir, num = (hydra.sweep.dir, hydra.job.num) if multirun else (None, None)
    except Exception:  # noqa: BLE001 - a Hydra config without mode or job number: a run by itself
        return True
    if not multirun:
        return True
    from qpp.sweep.first_seeds import is_first

    return is_first(sweep_dir, num)


def save_figures(art: Path, plan: Any, result: Any, source: Any) -> None:
    """``path.png`` (and ``source_path.png`` for a transfer run): the learned greedy path against the optimal one;
    ``q_values.png``: max_a Q per cell with the greedy path. Drawn when `draws_figures`, or later by
    ``python -m pipelines.show RUN_ID``; the report draws the figures it shows from ``q_table.npy``."""
    from qpp.planning import scored_plan
    from qpp.plots import save_path_png, save_q_heatmap_png

    def optimal(grid: Grid) -> list | None:
        found = scored_plan(grid)  # off the default path: only runs that draw figures plan here
        return list(found.path) if found else None

    subs = {"sub-targets": result.subtargets} if result.subtargets else None
    save_path_png(art / PATH_FIGURE, plan.grid, result.path if result.reached_goal else None,
                  optimal(plan.grid), markers=subs, title=_png_title(plan.run_name, result))
    save_q_heatmap_png(art / Q_FIGURE, plan.grid, result.q_table,
                       result.path if result.reached_goal else None, title=f"{plan.run_name}: max_a Q per cell")
    if source is not None:
        save_path_png(art / SOURCE_PATH_FIGURE, plan.source, source.path if source.reached_goal else None,
                      optimal(plan.source), title=_png_title(f"{plan.run_name} [source]", source))


def _png_title(name: str, result: Any) -> str:
    e = result.episodes_to_convergence
    conv = f"converged at episode {e}" if e is not None else f"not converged in {result.n_episodes} episodes"
    return f"{name}: {conv}"
