"""The shared training loop: episodes of the numba kernel, then the episode-level pieces, then convergence.

SPEC 2 convergence (``qpp.learn.convergence``): after each episode the greedy path (lowest action index on
ties) is taken from the start, and three criteria are scored, each with its own streak of K =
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
from typing import Callable

import numpy as np

from qpp.config import ConvergenceConfig, TrainConfig
from qpp.env import EnvTables, build_env
from qpp.learn import cache, convergence, episode as ep
from qpp.learn.core import alloc_update, for_episode, greedy_path
from qpp.learn.pieces import subtargets
from qpp.learn.pieces.pathnum import path_number_update
from qpp.learn.pieces.potential_field import initial_q
from qpp.learn.chains import episode_chains
from qpp.learn.pieces.share_set import ChainStore, sq_update
from qpp.learn.pieces.subtargets import find_subtargets, subtarget_field
from qpp.learn.result import RECORD_FIELDS, RunResult
from qpp.maps import Grid
from qpp.planning import octile_scored, scored_plan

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


def scoring(grid: Grid) -> tuple[int, float]:
    """The path-cost metric of `grid` and its optimal cost (SPEC 8, `qpp.planning.scored_plan`): moves, against
    BFS (4 moves) or the fewest-moves BFS (8 moves, ``map.diagonal_cost: "1"``); or with ``sqrt2`` the octile
    length, against the scenario's own optimum when the map came from a .scen line, else octile A*'s."""
    plan = scored_plan(grid)
    if octile_scored(grid):
        optimal = float(grid.optimal_length) if grid.optimal_length else float(plan.length)
        return convergence.METRIC_OCTILE, optimal
    return convergence.METRIC_STEPS, float(plan.steps)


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
    max_episodes = int(_get(train_cfg, "max_episodes", _TRAIN.max_episodes))
    max_steps = int(_get(train_cfg, "max_steps", 10 * grid.n_free))
    budget = int(_get(train_cfg, "max_total_steps", 0))
    patience = int(_get(convergence_cfg, "patience", _CONVERGENCE.patience))
    stop = bool(_get(convergence_cfg, "stop", _CONVERGENCE.stop))
    criterion = str(_get(convergence_cfg, "criterion", _CONVERGENCE.criterion))
    if criterion not in convergence.CRITERIA:
        raise ValueError(f"convergence.criterion={criterion!r}: must be one of {', '.join(convergence.CRITERIA)}")
    metric, optimal = scoring(grid)
    rng = np.random.default_rng(seed)

    S, A = tables.n_states, tables.n_actions
    if init_q is not None:
        if init_q.shape != (S, A):
            raise ValueError(f"init_q has shape {init_q.shape}, expected {(S, A)}")
        Q = np.array(init_q, dtype=np.float64, copy=True)
    elif algo.apf.enabled:
        Q = initial_q(algo.apf, tables)
    else:
        Q = np.zeros((S, A), dtype=np.float64)

    eps_cfg = algo.epsilon
    uses_chains = bool(algo.chains.enabled)
    sub_cfg = algo.subtargets
    need_library = uses_chains or sub_cfg.enabled or eps_cfg.schedule == "pathnum"
    library = ChainStore(tables.next_state, tables.start) if need_library else None

    env = ep.alloc_env(tables, max_steps, budget)
    update = alloc_update(tables, algo)
    pieces = ep.alloc_pieces(tables, algo, max_steps)
    mem = ep.alloc_memory(tables, max_steps, max_episodes)
    cv = convergence.alloc(patience, stop, grid.W, metric, optimal, min(max_steps, S) + 2)
    rec, stats = mem.rec, mem.stats
    ever_sub = np.zeros(S, dtype=np.bool_)

    def block(e_first: int, e_last: int, judging: bool, steps_before: int = 0) -> int:
        return ep.run_block(e_first, e_last, judging, steps_before, Q, rng, env, update, pieces, mem, cv)

    t0 = time.perf_counter()
    if library is None and progress is None:
        # nothing happens between episodes in Python: the whole run is one kernel call
        n_done = block(1, max_episodes, True)
    else:
        n_done = 0
        total_steps = 0
        contributing = 0  # goal-reaching episodes that added a start-goal chain (epsilon.count: episodes)
        for e in range(1, max_episodes + 1):
            if library is not None and e > 1 and eps_cfg.schedule == "pathnum":
                n_paths = library.n_joining if eps_cfg.count == "chains" else contributing
                pieces.pathnum.current[0] = path_number_update(eps_cfg, pieces.pathnum.current[0], n_paths, e - 1)
            if library is None:
                block(e, e, True, total_steps)
            else:
                block(e, e, False, total_steps)
                steps = int(stats[ep.STEPS])
                q_up = 0
                if stats[ep.REACHED]:
                    flat, offsets = episode_chains(mem.traj_s, steps + 1)
                    joining = library.n_joining
                    library.add_flat(flat, offsets)
                    contributing += library.n_joining > joining
                    if uses_chains:
                        store = library if algo.chains.share else ChainStore(tables.next_state, tables.start)
                        if store is not library:
                            store.add_flat(flat, offsets)
                        states, actions, offsets = store.arrays()
                        u = for_episode(update, float(rec[ep.R_LR, e - 1]), float(rec[ep.R_EPSILON, e - 1]))
                        q_up += sq_update(Q, u, states, actions, offsets, 0, len(store), mem.obs_reward)
                if sub_cfg.enabled and e >= sub_cfg.start_episode:
                    mask = find_subtargets(sub_cfg, library.holding, len(library), tables.start, tables.goal,
                                           tables.free)
                    subtargets.set_bonus(pieces.subtargets, sub_cfg, mask, tables.dist_goal)
                    if sub_cfg.potential:
                        for sub in np.flatnonzero(mask & ~ever_sub):
                            q_up += subtarget_field(Q, tables, int(sub), float(algo.apf.C_sc), algo.apf.metric)
                    ever_sub |= mask
                    rec[ep.R_SUBTARGETS, e - 1] = np.count_nonzero(mask)
                rec[ep.R_Q_UPDATES, e - 1] += q_up
                rec[ep.R_SHARE_SIZE, e - 1] = len(library)
                rec[ep.R_SHARE_LENGTH, e - 1] = library.total_length
                rec[ep.R_GREEDY, e - 1] = convergence.judge(cv, Q, tables.next_state, tables.start, tables.goal,
                                                            max_steps, e)
            n_done = e
            if progress is not None:
                progress(e, {"steps": int(stats[ep.STEPS]), "epsilon": float(rec[ep.R_EPSILON, e - 1])})
            if stop and convergence.stopped(cv.state):
                break
            total_steps += int(stats[ep.STEPS])
            if budget > 0 and total_steps >= budget:
                break
    train_seconds = time.perf_counter() - t0
    e_stars = {c: convergence.e_star(cv.state, i) for i, c in enumerate(convergence.CRITERIA)}
    episodes = {k: rec[j, :n_done].copy() for j, k in enumerate(RECORD_FIELDS)}
    env_steps = int(episodes["steps"].sum())
    q_total = int(episodes["q_updates"].sum())
    plan_total = int(episodes["planning_updates"].sum())

    path_buf = cv.path_buf
    n, ok = greedy_path(Q, tables.next_state, tables.start, tables.goal, max_steps, path_buf)
    cells = [grid.cell(int(s)) for s in path_buf[:n]]
    length = convergence.path_cost(*convergence.path_moves(path_buf, n, grid.W), metric) if ok else math.nan
    return RunResult(
        episodes_to_convergence=e_stars[criterion],
        converged=e_stars[criterion] is not None,
        criterion=criterion,
        e_star=e_stars,
        path=cells,
        path_steps=n - 1,
        path_length=length,
        reached_goal=bool(ok),
        optimal_length=optimal,
        path_optimal=bool(ok) and abs(length - optimal) <= convergence.OPTIMAL_TOL,
        train_seconds=train_seconds,
        env_steps=env_steps,
        q_updates=q_total,
        planning_updates=plan_total,
        n_episodes=n_done,
        episodes=episodes,
        q_table=Q,
        share_set_size=len(library) if library is not None else 0,
        share_set_length=library.total_length if library is not None else 0,
        subtargets=[grid.cell(int(s)) for s in np.flatnonzero(ever_sub)],
        free_cells=grid.n_free,
    )
