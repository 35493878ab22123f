"""The shared training loop: episodes of the numba kernel, then the between-episode pieces, then convergence.

`train` runs a variant: its limits (`limits`), its initial Q table (`initial_q`: zeros, P's potential field or a
given table), the kernels' groups (``qpp.learn.episode``), the between-episode pieces' hooks (C, S, T, PT, E:
``qpp.learn.between``), then its episodes, and returns its `RunResult` (`result`).

Convergence, docs/readings.md §2 (``qpp.learn.convergence``): after each episode the greedy path (lowest action
index on ties) is taken from the start, and three criteria are scored, each with its own streak of K =
``convergence.patience`` episodes: ``length`` (goal-reaching paths of equal cost), ``identical`` (the same
path) and ``optimal`` (cost equal to the planner's optimum; an oracle score). ``convergence.criterion``
names the headline one (`RunResult.episodes_to_convergence`, `converged`); every run reports all three.
Training stops once ``length`` and ``identical`` have both converged (or trains on with
``convergence.stop: false``), or at ``train.max_episodes``: a criterion not met by then is censored
(converged = false, e* = None), never counted as max_episodes.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import namedtuple
from typing import Callable

import numpy as np

from qpp.config import ConvergenceConfig, TrainConfig
from qpp.env import EnvTables, build_env
from qpp.learn import between, cache, convergence, episode as ep
from qpp.learn.core import alloc_update, greedy_path
from qpp.learn.pieces import potential_field
from qpp.learn.result import RECORD_FIELDS, RunResult
from qpp.limits import MAX_EPISODES, MAX_TOTAL_STEPS
from qpp.maps import Grid, Route
from qpp.planning import octile_scored, scored_plan
from qpp.tracking import schema as S

_TRAIN, _CONVERGENCE = TrainConfig(), ConvergenceConfig()
"""The schema's defaults: a run given no train or convergence config (or a key of them) takes these."""

_WARM = False


def warmup() -> None:
    """Compile (or load from cache) every kernel on a tiny map, so that train_seconds times learning only: a few
    runs that together switch every switch on (`qpp.switches.warmup_overrides`)."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    cache.refresh()
    from qpp.config import algorithm_config
    from qpp.maps import parse_layout
    from qpp.switches import warmup_overrides

    grid = parse_layout("S.#\n...\n#.G", name="warmup")
    tiny = {"max_episodes": 3, "max_steps": 50}
    conv = {"patience": 1, "stop": True}
    for overrides in warmup_overrides():
        train(algorithm_config(overrides), grid, seed=0, train_cfg=tiny, convergence_cfg=conv)
    cache.mark_warm()


def plain(cfg):
    """A plain, fast read-only view of a config (DictConfig, dataclass or dict) with attribute access."""
    from types import SimpleNamespace

    from omegaconf import DictConfig, OmegaConf

    if isinstance(cfg, DictConfig):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    elif dataclasses.is_dataclass(cfg):
        cfg = dataclasses.asdict(cfg)
    if isinstance(cfg, dict):
        return SimpleNamespace(**{k: plain(v) for k, v in cfg.items()})
    return cfg


def _get(cfg, key, default=None):
    if cfg is None:
        return default
    value = cfg.get(key, default) if hasattr(cfg, "get") else getattr(cfg, key, default)
    return default if value is None else value


_SEARCH = object()
"""The default `plan` of `scoring`, `limits` and `scaled_budget`: search for it."""


def scoring(grid: Grid, plan: Route | None | object = _SEARCH) -> tuple[int, float]:
    """The path-cost metric of `grid` and its optimal cost (docs/readings.md §8, `qpp.planning.scored_plan`):
    moves, against BFS (4 moves) or the fewest-moves BFS (8 moves, ``map.diagonal_cost: "1"``); or with ``sqrt2``
    the octile length, against the scenario's own optimum when the map came from a .scen line, else octile A*'s.
    `plan`: `scored_plan(grid)` when the caller has it (by default it is computed here)."""
    plan = scored_plan(grid) if plan is _SEARCH else plan
    if octile_scored(grid):
        optimal = float(grid.optimal_length) if grid.optimal_length else float(plan.length)
        return convergence.METRIC_OCTILE, optimal
    return convergence.METRIC_STEPS, float(plan.steps)


Limits = namedtuple("Limits", "max_episodes max_steps budget updates patience stop criterion scaled")
"""A run's limits and stop rule (``train`` and ``convergence`` configs, or the schema's defaults); `scaled` maps
`S.EPISODE_CAP` / `S.STEP_BUDGET` to the limits the map scaled (empty when none)."""


def limits(grid: Grid, train_cfg=None, convergence_cfg=None, plan: Route | None | object = _SEARCH) -> Limits:
    """The run's `Limits` on `grid` (``train.max_steps`` null: 10 x its free cells; ``train.episodes_per_cell`` and
    ``train.steps_per_cell_length``, when set, scale the episode cap and the step budget with the map; `plan` as
    `scoring` takes it)."""
    criterion = str(_get(convergence_cfg, "criterion", _CONVERGENCE.criterion))
    if criterion not in convergence.CRITERIA:
        raise ValueError(f"convergence.criterion={criterion!r}: must be one of {', '.join(convergence.CRITERIA)}")
    max_episodes = episode_cap(grid, train_cfg)
    budget = int(_get(train_cfg, "max_total_steps", 0))
    scaled = {S.EPISODE_CAP: max_episodes} if _get(train_cfg, "episodes_per_cell") is not None else {}
    per_cell_length = _get(train_cfg, "steps_per_cell_length")
    if per_cell_length is not None:
        budget = scaled[S.STEP_BUDGET] = scaled_budget(float(per_cell_length), grid, plan)
    return Limits(max_episodes, int(_get(train_cfg, "max_steps", 10 * grid.n_free)), budget,
                  int(_get(train_cfg, "max_total_updates", 0)),
                  int(_get(convergence_cfg, "patience", _CONVERGENCE.patience)),
                  bool(_get(convergence_cfg, "stop", _CONVERGENCE.stop)), criterion, scaled)


def episode_cap(grid: Grid, train_cfg=None) -> int:
    """The run's episode cap on `grid`: ``train.max_episodes``, or with ``train.episodes_per_cell`` set
    ceil(episodes_per_cell x free cells), within [1, MAX_EPISODES]."""
    per_cell = _get(train_cfg, "episodes_per_cell")
    if per_cell is None:
        return int(_get(train_cfg, "max_episodes", _TRAIN.max_episodes))
    return max(1, min(MAX_EPISODES, math.ceil(float(per_cell) * grid.n_free)))


def scaled_budget(per_cell_length: float, grid: Grid, plan: Route | None | object = _SEARCH) -> int:
    """``train.steps_per_cell_length``'s step budget on `grid`: ceil(k x free cells x the optimal path's moves)
    (the scored plan's moves; 1 when the goal is unreachable), within [1, MAX_TOTAL_STEPS]; `plan` as `scoring`
    takes it."""
    plan = scored_plan(grid) if plan is _SEARCH else plan
    moves = max(1, int(plan.steps)) if plan is not None else 1
    return max(1, min(MAX_TOTAL_STEPS, math.ceil(per_cell_length * grid.n_free * moves)))


def initial_q(algo, tables: EnvTables, init_q: np.ndarray | None) -> np.ndarray:
    """The Q table a run starts from: a copy of `init_q` (the transfer experiment), P's potential field, or zeros."""
    shape = (tables.n_states, tables.n_actions)
    if init_q is not None:
        if init_q.shape != shape:
            raise ValueError(f"init_q has shape {init_q.shape}, expected {shape}")
        return np.array(init_q, dtype=np.float64, copy=True)
    return potential_field.initial_q(algo.apf, tables) if algo.apf.enabled else np.zeros(shape, dtype=np.float64)


def train(
    algo,
    grid: Grid,
    seed: int,
    train_cfg=None,
    convergence_cfg=None,
    init_q: np.ndarray | None = None,
    progress: Callable[[int, dict], None] | None = None,
    tables: EnvTables | None = None,
) -> RunResult:
    """One training run of the variant `algo` (an AlgorithmConfig) on `grid` with its own generator.

    `init_q` starts from a given Q table (the transfer experiment) instead of zeros or the potential
    field; every schedule restarts at episode 1. The same config and seed give the identical result.
    """
    cache.refresh()
    algo = plain(algo)  # attribute access on OmegaConf nodes costs microseconds: read them once
    tables = tables if tables is not None else build_env(grid, algo)
    plan = scored_plan(grid)  # one search scores the run and sizes its step budget
    lim = limits(grid, train_cfg, convergence_cfg, plan)
    metric, optimal = scoring(grid, plan)
    rng = np.random.default_rng(seed)
    Q = initial_q(algo, tables, init_q)
    env, update = ep.alloc_env(tables, lim.max_steps, lim.budget, lim.updates), alloc_update(tables, algo)
    pieces = ep.alloc_pieces(tables, algo, lim.max_steps)
    mem = ep.alloc_memory(tables, lim.max_steps, lim.max_episodes)
    cv = convergence.alloc(lim.patience, lim.stop, grid.W, metric, optimal, min(lim.max_steps, tables.n_states) + 2)
    run = between.Run(Q, tables, algo, pieces, mem, update)
    hooks = between.alloc(run, lim.max_steps)
    rec, stats = mem.rec, mem.stats

    t0 = time.perf_counter()
    if not hooks and progress is None:  # nothing happens between episodes in Python: the run is one kernel call
        n_done = ep.run_block(1, lim.max_episodes, True, 0, Q, rng, env, update, pieces, mem, cv)
    else:
        n_done = total_steps = total_updates = 0
        for n_done in range(1, lim.max_episodes + 1):
            ep.run_block(n_done, n_done, not hooks, total_steps, Q, rng, env, update, pieces, mem, cv)
            if hooks:
                rec[ep.R_Q_UPDATES, n_done - 1] += between.after_episode(hooks, run, n_done)
                rec[ep.R_GREEDY, n_done - 1] = convergence.judge(cv, Q, tables.next_state, tables.start, tables.goal,
                                                                 lim.max_steps, n_done)
            if progress is not None:
                progress(n_done, {S.STEPS: int(stats[ep.STEPS]), S.EPSILON: float(rec[ep.R_EPSILON, n_done - 1])})
            total_steps += int(stats[ep.STEPS])
            total_updates += int(rec[ep.R_Q_UPDATES, n_done - 1] + rec[ep.R_PLANNING, n_done - 1])
            if (lim.stop and convergence.stopped(cv.state) or 0 < lim.budget <= total_steps
                    or 0 < lim.updates <= total_updates):
                break
    return result(grid, tables, Q, lim, cv, run, n_done, time.perf_counter() - t0)


def result(grid: Grid, tables: EnvTables, Q: np.ndarray, lim: Limits, cv, run, n_done: int,
           train_seconds: float) -> RunResult:
    """The `RunResult` of a run that trained `n_done` episodes: the three criteria's e*, the final greedy path
    (its cost in the map's metric, as `cv` judged them), the records and totals, the share-set and the sub-targets."""
    metric, optimal = cv.metric, cv.optimal
    e_stars = {c: convergence.e_star(cv.state, i) for i, c in enumerate(convergence.CRITERIA)}
    episodes = {k: run.mem.rec[j, :n_done].copy() for j, k in enumerate(RECORD_FIELDS)}
    path_buf = cv.path_buf
    n, ok = greedy_path(Q, tables.next_state, tables.start, tables.goal, lim.max_steps, path_buf)
    length = convergence.path_cost(*convergence.path_moves(path_buf, n, grid.W), metric) if ok else math.nan
    store = run.share.store if run.share is not None else None
    return RunResult(
        episodes_to_convergence=e_stars[lim.criterion],
        converged=e_stars[lim.criterion] is not None,
        criterion=lim.criterion,
        e_star=e_stars,
        path=[grid.cell(int(s)) for s in path_buf[:n]],
        path_steps=n - 1,
        path_length=length,
        reached_goal=bool(ok),
        optimal_length=optimal,
        path_optimal=bool(ok) and abs(length - optimal) <= convergence.OPTIMAL_TOL,
        train_seconds=train_seconds,
        env_steps=int(episodes[S.STEPS].sum()),
        q_updates=int(episodes[S.Q_UPDATES].sum()),
        planning_updates=int(episodes[S.PLANNING_UPDATES].sum()),
        n_episodes=n_done,
        episodes=episodes,
        q_table=Q,
        share_set_size=len(store) if store is not None else 0,
        share_set_length=store.total_length if store is not None else 0,
        subtargets=[grid.cell(int(s)) for s in np.flatnonzero(run.subtargets)],
        free_cells=grid.n_free,
        scaled_limits=dict(lim.scaled),
    )
