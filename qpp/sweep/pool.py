"""The worker processes of parallel sweeps: one pool a process, kept from one sweep to the next.

A worker's first job pays for its imports (MLflow and SQLAlchemy, numba's kernel cache, Hydra): seconds, against a
tenth of a second a job. One pool a sweep paid them again in every sweep; here the pool outlives its sweep, so
the sweeps of one process (``make study``: `pipelines.reproduce` runs all its sweeps in its one process) pay them
once. A pool starts its workers at once, each running `warm` (the imports) while the launching process still
checks the sweep's jobs, so a single sweep's workers are ready, or nearly, when its first job is sent.

What every job of a sweep shares (`run`'s `shared`: Hydra's context and config, the task function, the launching
process's environment) is pickled once a sweep and unpickled once a worker and sweep (`shared_state`), not once a
job. The environment goes with it, because a worker's own environment is the one of the sweep that started it.

A pool is loky's process pool (the one joblib uses): workers are fresh interpreters, never forks, and limit
their thread pools to cores / workers as joblib's do. A pool is never shared with joblib's own executor. If the
launching process is interrupted while it waits (Ctrl-C, SIGTERM), its workers are killed at once, as joblib
kills them; a worker whose launching process dies ends its run KILLED and exits, and an idle one exits
(`qpp.tracking.watch`).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["IDLE_SECONDS", "THREAD_VARS", "pool_size", "run", "shared_state", "shutdown", "start"]

IDLE_SECONDS = 300.0
"""A worker left idle this long exits (joblib's default); the next sweep starts new ones."""

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMBA_NUM_THREADS", "NUMEXPR_NUM_THREADS")
"""Thread-pool sizes set in every worker to max(cores // workers, 1), unless set already (what joblib's loky
backend does, so that workers do not oversubscribe the cores)."""

_POOL: dict[str, Any] = {}
"""This process's pool: ``size``, ``executor`` and the ``warm`` callable it was started with."""

_SHARED: dict[str, Any] = {"token": None, "value": None, "env": {}}
"""In a worker: the current sweep's shared state (token, unpickled value) and the environment it applied."""

_TOKENS = itertools.count()


def _thread_env(n: int) -> dict[str, str]:
    cores = os.cpu_count() or 1
    return {var: os.environ.get(var, str(max(cores // n, 1))) for var in THREAD_VARS}


def _started(warm: Callable[[], None] | None) -> None:
    """A worker's initializer: from now on the worker exits once its launching process is gone while no job runs
    in it (`qpp.tracking.watch.watch_launcher`: a worker still warming, or idle between sweeps, is never left
    behind), then `warm`, whose failure never stops the worker (its first job then fails loudly)."""
    from qpp.tracking.watch import watch_launcher

    watch_launcher(os.getppid())
    if warm is not None:
        try:
            warm()
        except Exception:  # noqa: BLE001 - the job that needs what failed to import reports it
            pass


def pool_size() -> int | None:
    """The number of workers of this process's pool, None when there is none."""
    executor = _POOL.get("executor")
    return _POOL["size"] if executor is not None and not _broken(executor) else None


def _broken(executor: Any) -> bool:
    flags = getattr(executor, "_flags", None)
    return bool(getattr(flags, "broken", None) or getattr(flags, "shutdown", False))


def start(n: int, warm: Callable[[], None] | None = None) -> Any:
    """This process's pool of `n` workers: the running one if it has `n` workers, else a new one (an older pool of
    another size is shut down first). A new pool's workers start at once, each calling `warm` first."""
    from joblib.externals.loky import ProcessPoolExecutor

    executor = _POOL.get("executor")
    if executor is not None and _POOL["size"] == n and not _broken(executor):
        return executor
    shutdown()
    executor = ProcessPoolExecutor(max_workers=n, timeout=IDLE_SECONDS, initializer=_started, initargs=(warm,),
                                   env=_thread_env(n))
    _POOL.update(size=n, executor=executor, warm=warm)
    for _ in range(n):
        executor.submit(int)  # starts every worker now (loky starts them on the first submit)
    return executor


def shutdown(kill: bool = False) -> None:
    """End this process's pool, if any: its idle workers exit; with `kill`, running ones are killed too."""
    executor = _POOL.pop("executor", None)
    _POOL.clear()
    if executor is not None:
        executor.shutdown(wait=not kill, kill_workers=kill)


def run(n: int, fn: Callable[..., Any], shared: bytes, jobs: Sequence[tuple], load: Callable[[Any], None],
        warm: Callable[[], None] | None = None) -> list[Any]:
    """``fn(shared value, *job)`` for every job on this process's pool of `n` workers (`start`), results in the
    jobs' order. `shared` is the pickled value every job shares (unpickled once a worker, then ``load(value)``);
    an exception a job raises is raised here. An interrupt while waiting (Ctrl-C, SIGTERM) kills the workers."""
    executor = start(n, _POOL.get("warm") if warm is None else warm)
    token = f"{os.getpid()}-{next(_TOKENS)}"
    futures = [executor.submit(_call, fn, token, shared, load, job) for job in jobs]
    try:
        return [f.result() for f in futures]
    except BaseException:
        for f in futures:
            f.cancel()
        shutdown(kill=True)
        raise


def _call(fn: Callable[..., Any], token: str, shared: bytes, load: Callable[[Any], None], job: tuple) -> Any:
    return fn(shared_state(token, shared, load), *job)


def shared_state(token: str, shared: bytes, load: Callable[[Any], None]) -> Any:
    """In a worker: the unpickled `shared` of the sweep `token` (unpickled, and ``load``-ed, on the first of its jobs
    here). `shared` holds ``{"env": ..., "value": ...}``: the launching process's environment is applied first."""
    if _SHARED["token"] != token:
        import cloudpickle

        state = cloudpickle.loads(shared)
        apply_env(state["env"])
        load(state["value"])
        _SHARED.update(token=token, value=state["value"])
    return _SHARED["value"]


def apply_env(env: dict[str, str]) -> None:
    """This worker's environment as the launching process's `env`, but for the thread-pool sizes (`THREAD_VARS`):
    variables it set are set, variables an earlier sweep's environment set and this one lacks are removed."""
    for key in set(_SHARED["env"]) - set(env):
        os.environ.pop(key, None)
    kept = {k: v for k, v in env.items() if k not in THREAD_VARS}
    os.environ.update(kept)
    _SHARED["env"] = kept


def pack(value: Any) -> bytes:
    """`value` and this process's environment, pickled for `run`'s `shared` (cloudpickle: Hydra's resolvers are
    closures)."""
    import cloudpickle

    return cloudpickle.dumps({"env": dict(os.environ), "value": value})
