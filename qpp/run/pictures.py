"""A logged run's pictures drawn afterwards from its artifacts (``python -m pipelines.show RUN_ID``).

A run draws ``path.png`` and ``q_values.png`` itself when it is the first seed of its variant and map
(`qpp.run.artifacts.draws_figures`); for any other run, `show` reads its ``config.yaml`` and ``q_table.npy``,
follows the greedy path of the Q table from the start (as the run's final greedy path was found), draws both
pictures as the run would have (`qpp.run.artifacts.save_figures`; no sub-target marks: they are not stored) and
logs them to that run. A transfer run's source map picture needs the source phase's Q table, which is not stored:
only the target's pictures are drawn.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from qpp.errors import QppError
from qpp.tracking import schema

__all__ = ["ShowError", "show"]


class ShowError(QppError):
    """A run that cannot be drawn: no such run, no Q table, no store or server (one line, exit status 2)."""


def _run(client: Any, run_id: str, uri: str) -> Any:
    from mlflow.exceptions import MlflowException

    from qpp.tracking.store import store_message

    try:
        return client.get_run(run_id)
    except MlflowException as e:
        if e.error_code in ("RESOURCE_DOES_NOT_EXIST", "INVALID_PARAMETER_VALUE"):
            raise ShowError(f"no run {run_id} in {uri}") from None
        raise ShowError(f"tracking store {uri} did not answer: {store_message(e)}") from None
    except OSError as e:
        raise ShowError(f"tracking store {uri} did not answer: {e}") from None


def _download(client: Any, run: Any, name: str, folder: Path) -> Path:
    try:
        path = Path(client.download_artifacts(run.info.run_id, name, str(folder)))
    except Exception:  # noqa: BLE001 - MLflow raises several kinds for a missing artifact
        path = folder / name
    if not path.is_file():
        raise ShowError(f"run {run.info.run_id} ({run.info.run_name}, {run.info.status}) has no {name} artifact: "
                        "only a run that finished training has one")
    return path


def greedy_cells(grid: Any, algorithm: Any, q: Any, max_steps: int | None = None) -> tuple[list, bool]:
    """The greedy path of the Q table `q` on `grid` from its start (cells, start first), and whether it reaches the
    goal: argmax Q, lowest action on ties, stopping at the goal or a revisit (the run's final greedy path)."""
    import numpy as np

    from qpp.env import build_env
    from qpp.learn.core import greedy_path

    tables = build_env(grid, algorithm)
    steps = int(max_steps) if max_steps else 10 * grid.n_free
    out = np.empty(steps + 2, dtype=np.int64)
    n, ok = greedy_path(np.ascontiguousarray(q, dtype=np.float64), tables.next_state, tables.start, tables.goal,
                        steps, out)
    return [grid.cell(int(s)) for s in out[:n]], bool(ok)


def show(run_id: str, uri: str | None = None) -> tuple[Any, list[str]]:
    """Draw `run_id`'s ``path.png`` and ``q_values.png`` from its artifacts and log them to it: (the run, the
    names logged). `uri`: the tracking store (None: the default). A ShowError names what is missing."""
    import numpy as np
    from omegaconf import OmegaConf

    from qpp import tracking
    from qpp.run.artifacts import save_figures
    from qpp.run.checks import load_maps
    from qpp.tracking.uri import check_server, is_server, resolve_uri, sqlite_path

    uri = resolve_uri(uri)
    db = sqlite_path(uri)
    if db is not None and not db.is_file():
        raise ShowError(f"no tracking store at {db} (train a run first, or give --store)")
    if is_server(uri):
        check_server(uri)  # a TrackingError within seconds, not MLflow's minutes of retries
    client = tracking.client(uri)
    run = _run(client, run_id, uri)
    with tempfile.TemporaryDirectory(prefix="qpp-show-") as tmp:
        folder = Path(tmp)
        q = np.load(_download(client, run, schema.Q_TABLE_ARTIFACT, folder), allow_pickle=False)
        cfg = OmegaConf.load(_download(client, run, schema.CONFIG_ARTIFACT, folder))
        grid, _ = load_maps(cfg)
        if q.shape[0] != grid.H * grid.W:
            raise ShowError(f"run {run_id}: its q_table.npy ({q.shape[0]} states) does not fit its map "
                            f"{grid.name} ({grid.H * grid.W} states)")
        cells, reached = greedy_cells(grid, cfg.algorithm, q, cfg.train.get("max_steps"))
        metrics = run.data.metrics
        e = metrics.get(schema.EPISODES_TO_CONVERGENCE)
        result = SimpleNamespace(path=cells, reached_goal=reached, q_table=q, subtargets=[],
                                 episodes_to_convergence=int(e) if e is not None and math.isfinite(e) else None,
                                 n_episodes=int(metrics.get(schema.N_EPISODES, 0)))
        plan = SimpleNamespace(grid=grid, source=None, run_name=run.info.run_name)
        out = folder / "pictures"
        out.mkdir()
        save_figures(out, plan, result, None)
        names = sorted(p.name for p in out.iterdir())
        client.log_artifacts(run_id, str(out))
    return run, names
