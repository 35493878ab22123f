"""The shared training loop: kernel against the pure-Python loop, closed-form values, determinism, convergence."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from omegaconf import OmegaConf

from qpp.config import algorithm_config
from qpp.env import build_env
from qpp.learn import train
from qpp.learn.reference import q_learning_python
from qpp.maps import load_map, parse_layout

ENV1 = OmegaConf.load("conf/map/env1.yaml")


def corridor(n: int):
    return parse_layout("S" + "." * (n - 2) + "G", name=f"corridor{n}")


def test_kernel_equals_pure_python_loop():
    """The numba episode kernel gives bit-identical Q tables and steps to the plain Python loop on the same seed."""
    grid = load_map(ENV1)
    algo = algorithm_config()
    tables = build_env(grid, algo)
    res = train(algo, grid, seed=7, train_cfg={"max_episodes": 40, "max_steps": 3140},
                convergence_cfg={"stop": False})
    q_ref, steps_ref = q_learning_python(tables, seed=7, episodes=40, max_steps=3140, alpha=0.3)
    assert res.episodes["steps"].astype(int).tolist() == steps_ref
    assert np.array_equal(res.q_table, q_ref)


def test_corridor_converges_to_closed_form_q():
    """On a 1 x N corridor Q(s, right) converges to -sum_{i<d-1} gamma^i + 10 gamma^(d-1), d = distance to goal."""
    n, gamma = 6, 0.95
    grid = corridor(n)
    algo = algorithm_config({"epsilon": {"schedule": "constant", "initial": 0.5}})
    res = train(algo, grid, seed=0, train_cfg={"max_episodes": 3000}, convergence_cfg={"stop": False})
    right = 1
    for col in range(n - 1):
        d = n - 1 - col
        expected = -sum(gamma**i for i in range(d - 1)) + 10 * gamma ** (d - 1)
        assert res.q_table[col, right] == pytest.approx(expected, abs=1e-6)
    # a collision at the left end: -2 + gamma * V(start)
    v0 = res.q_table[0].max()
    assert res.q_table[0, 3] == pytest.approx(-2 + gamma * v0, abs=1e-6)


def test_same_seed_same_result_and_seeds_differ():
    """The same config and seed give identical results; another seed gives another run."""
    grid = load_map(ENV1)
    algo = algorithm_config({"chains": {"enabled": True, "share": True}, "learning_rate": {"schedule": "paper"}})
    a = train(algo, grid, seed=3)
    b = train(algo, grid, seed=3)
    c = train(algo, grid, seed=4)
    assert np.array_equal(a.q_table, b.q_table)
    for key in a.episodes:
        assert np.array_equal(a.episodes[key], b.episodes[key], equal_nan=True)
    assert a.episodes_to_convergence == b.episodes_to_convergence
    assert not np.array_equal(a.episodes["steps"][:20], c.episodes["steps"][:20])


def test_baseline_converges_on_optimal_path_env1():
    """Baseline Q-learning converges on env1 and reports an episodes count, path length and optimal length."""
    grid = load_map(ENV1)
    res = train(algorithm_config(), grid, seed=0, convergence_cfg={"criterion": "identical"})
    assert res.converged and res.episodes_to_convergence is not None
    assert res.n_episodes == res.episodes_to_convergence + 10 - 1  # the stop rule waits for identical
    assert res.reached_goal and res.path[0] == grid.start and res.path[-1] == grid.goal
    assert res.path_length >= res.optimal_length
    assert res.env_steps == int(res.episodes["steps"].sum())
    assert res.q_updates == res.env_steps  # one update per real step for the baseline


def test_censored_run_is_not_counted_as_converged():
    """A run that hits max_episodes before convergence is censored: converged false, no episode count."""
    grid = load_map(ENV1)
    res = train(algorithm_config(), grid, seed=0, train_cfg={"max_episodes": 5})
    assert not res.converged and res.episodes_to_convergence is None and res.n_episodes == 5


def test_convergence_stop_false_trains_all_episodes_and_reports_e_star():
    """convergence.stop=false trains all max_episodes but still reports the same e*."""
    grid = corridor(5)
    algo = algorithm_config()
    stopped = train(algo, grid, seed=1, train_cfg={"max_episodes": 300})
    full = train(algo, grid, seed=1, train_cfg={"max_episodes": 300}, convergence_cfg={"stop": False})
    assert full.n_episodes == 300
    assert full.episodes_to_convergence == stopped.episodes_to_convergence is not None
    assert full.e_star == stopped.e_star


def test_patience_counts_identical_goal_reaching_paths():
    """e* is the first episode of K identical goal-reaching greedy paths: larger K never converges earlier."""
    grid = load_map(ENV1)
    algo = algorithm_config()
    e = [train(algo, grid, seed=2, convergence_cfg={"patience": k, "criterion": "identical"}).episodes_to_convergence
         for k in (1, 10, 40)]
    assert e[0] <= e[1] <= e[2]
    res = train(algo, grid, seed=2, convergence_cfg={"patience": 10, "criterion": "identical"})
    lengths = res.episodes["greedy_path_length"][res.episodes_to_convergence - 1:]
    assert len(lengths) == 10 and np.all(lengths == lengths[0]) and not math.isnan(lengths[0])


def test_records_have_one_row_per_episode():
    """Every per-episode record has n_episodes entries, epsilon follows 1/episode for the baseline."""
    grid = load_map(ENV1)
    res = train(algorithm_config(), grid, seed=0, train_cfg={"max_episodes": 30}, convergence_cfg={"stop": False})
    for key, values in res.episodes.items():
        assert len(values) == 30, key
    assert np.allclose(res.episodes["epsilon"], 1.0 / np.arange(1, 31))
    assert np.all(res.episodes["learning_rate"] == 0.3)


@pytest.mark.parametrize("overrides", [{}, {"chains": {"enabled": True}, "learning_rate": {"schedule": "paper"}}])
def test_step_budget_stops_a_run_censored(overrides):
    """train.max_total_steps ends the run after the episode that reaches the budget; it is censored."""
    grid = load_map(ENV1)
    res = train(algorithm_config(overrides), grid, seed=0, train_cfg={"max_total_steps": 5000})
    steps = res.episodes["steps"]
    assert steps.sum() >= 5000 and steps[:-1].sum() < 5000
    assert not res.converged and res.episodes_to_convergence is None


@pytest.mark.parametrize("preset", ["q", "sspfq", "dynaq_classic"])
def test_update_budget_stops_a_run_after_the_episode_that_crosses_it(preset):
    """train.max_total_updates counts real, planning and chain (SQ) updates together: the run ends after the
    episode whose updates reach it, censored (q and dynaq_classic: in the one kernel call; sspfq: episode by episode,
    its chain updates counted)."""
    from conftest import compose_config

    algo = compose_config([f"algorithm={preset}"]).algorithm
    grid = load_map(ENV1)
    res = train(algo, grid, seed=0, train_cfg={"max_total_updates": 20_000})
    spent = np.cumsum(res.episodes["q_updates"] + res.episodes["planning_updates"])
    assert spent[-1] >= 20_000 and (len(spent) == 1 or spent[-2] < 20_000)
    assert not res.converged and res.q_updates + res.planning_updates == spent[-1]
    free = train(algo, grid, seed=0, train_cfg={"max_episodes": res.n_episodes})
    assert np.array_equal(free.q_table, res.q_table)  # the budget only stops the run: the same episodes


def test_limits_scaled_with_the_map_by_hand():
    """train.episodes_per_cell and train.steps_per_cell_length replace the cap and the budget by ceil(k x free
    cells) and ceil(k x free cells x optimal moves), worked by hand on a 3 x 3 map with one wall: 8 free cells,
    an optimal path of 4 moves."""
    from qpp.learn.loop import limits
    from qpp.tracking import schema as S

    grid = parse_layout("S..\n.#.\n..G", name="ring")
    lim = limits(grid, {"max_episodes": 7, "max_total_steps": 99, "episodes_per_cell": 2.5,
                        "steps_per_cell_length": 0.3})
    assert (lim.max_episodes, lim.budget) == (20, 10)  # ceil(2.5 x 8) = 20, ceil(0.3 x 8 x 4) = ceil(9.6) = 10
    assert lim.scaled == {S.EPISODE_CAP: 20, S.STEP_BUDGET: 10}
    plain_lim = limits(grid, {"max_episodes": 7, "max_total_steps": 99})
    assert (plain_lim.max_episodes, plain_lim.budget, plain_lim.scaled) == (7, 99, {})
    assert limits(grid, {"episodes_per_cell": 1e-9}).max_episodes == 1  # never below one episode


def test_a_run_with_a_map_scaled_budget_searches_the_map_once(monkeypatch):
    """The optimal path that scores a run also sizes its step budget: one search a run (a BFS of a 256 x 256 map is
    not free), with the budget and the score those of two separate searches."""
    from qpp.learn import loop
    from qpp.tracking import schema as S

    grid = load_map(ENV1)
    calls = []
    real = loop.scored_plan
    monkeypatch.setattr(loop, "scored_plan", lambda g: calls.append(g) or real(g))
    res = train(algorithm_config(), grid, seed=0, train_cfg={"steps_per_cell_length": 0.1, "max_episodes": 3})
    assert len(calls) == 1
    assert res.optimal_length == loop.scoring(grid)[1] == 38
    assert res.summary()[S.STEP_BUDGET] == loop.scaled_budget(0.1, grid) == math.ceil(0.1 * grid.n_free * 38)


def test_scaled_limits_stop_the_run_and_are_logged_in_its_summary():
    """A run under a map-scaled budget stops after the episode that crosses it, and its summary carries the
    cap and budget it was given (metrics episode_cap and step_budget); a run without them logs neither."""
    from qpp.tracking import schema as S

    grid = load_map(ENV1)
    n_free, moves = grid.n_free, 38  # env1: 314 free cells, a BFS optimum of 38 moves
    res = train(algorithm_config(), grid, seed=0, train_cfg={"steps_per_cell_length": 0.1, "episodes_per_cell": 2})
    budget = math.ceil(0.1 * n_free * moves)
    steps = res.episodes["steps"]
    assert steps.sum() >= budget and steps[:-1].sum() < budget and not res.converged
    assert res.summary()[S.STEP_BUDGET] == budget and res.summary()[S.EPISODE_CAP] == 2 * n_free
    assert not set(S.SCALED_LIMITS) & set(train(algorithm_config(), grid, seed=0,
                                                train_cfg={"max_episodes": 3}).summary())


def test_kernel_cache_is_marked_warm_only_for_these_sources(tmp_path, monkeypatch):
    """warmup marks the cache warm for these sources; an edit of any source, one in a subfolder too, unmarks
    it, and refreshing for the new sources drops the compiled kernels of every folder and the mark."""
    import qpp.learn.loop as loop
    from qpp.learn import cache

    (tmp_path / "pieces").mkdir()
    (tmp_path / "core.py").write_text("x = 1\n")
    (tmp_path / "pieces" / "dyna2.py").write_text("y = 1\n")
    monkeypatch.setattr(cache, "HERE", tmp_path)
    monkeypatch.setattr(cache, "_REFRESHED", False)
    assert not cache.kernels_cached()
    monkeypatch.setattr(loop, "_WARM", False)
    loop.warmup()
    assert cache.kernels_cached()
    for folder in (tmp_path, tmp_path / "pieces"):
        (folder / "__pycache__").mkdir(exist_ok=True)
        (folder / "__pycache__" / "kernel.nbi").write_text("compiled")
    (tmp_path / "pieces" / "dyna2.py").write_text("y = 2\n")
    assert not cache.kernels_cached()
    monkeypatch.setattr(cache, "_REFRESHED", False)
    cache.refresh()
    assert [p.name for p in tmp_path.rglob("__pycache__/*")] == [cache.STAMP]
    assert (tmp_path / "__pycache__" / cache.STAMP).read_text() == cache.digest()


def test_importing_qpp_learn_changes_no_file():
    """Importing qpp.learn and every module under it hashes, deletes and writes nothing: with numba's cache
    stamp made stale, a fresh interpreter's imports leave every file under qpp/learn/ as it was."""
    from qpp.learn import cache

    stamp = cache.HERE / "__pycache__" / cache.STAMP
    original = stamp.read_bytes() if stamp.exists() else None

    def files():
        return {p: (p.stat().st_mtime_ns, p.stat().st_size) for p in cache.HERE.rglob("*") if p.is_file()}

    stamp.parent.mkdir(exist_ok=True)
    stamp.write_text("stale")
    try:
        before = files()
        code = ("import importlib, pkgutil, qpp.learn\n"
                "for m in pkgutil.walk_packages(qpp.learn.__path__, 'qpp.learn.'):\n"
                "    importlib.import_module(m.name)\n")
        subprocess.run([sys.executable, "-B", "-c", code], check=True, timeout=120)
        assert files() == before
    finally:
        if original is None:
            stamp.unlink()
        else:
            stamp.write_bytes(original)
