"""The transplant experiment: each of the paper's improvements added alone to prioritized sweeping and to Dyna-Q,
on maps where Eq. 9-10's optimum reaches the goal; B composes with prioritized sweeping's queue."""

from __future__ import annotations

import numpy as np
import pytest
from omegaconf import OmegaConf

from conftest import compose_config
from qpp.maps import load_map

SWITCHES = {
    "L": {"learning_rate": {"schedule": "paper"}},
    "B": {"backtrack": {"enabled": True}},
    "CS": {"chains": {"enabled": True, "share": True}},
    "T": {"subtargets": {"enabled": True}},
    "P": {"apf": {"enabled": True}},
    "PT": {"subtargets": {"enabled": True, "potential": True}},
    "E": {"epsilon": {"schedule": "pathnum"}},
    "R": {"distance_reward": {"enabled": True}},
    "D": {"dyna2": {"enabled": True}},
}
"""Each transplanted switch's config delta, written out by hand from docs/readings.md §4."""
BASES = {"ps": "prioritized_sweeping", "dq": "dynaq_classic"}
REFUSED: set[tuple[str, str]] = set()
"""(base, switch) pairs that the kernels cannot compose (the config check would refuse them): none."""


def members() -> list[str]:
    """The transplant experiment's declared members (its ablation axis)."""
    cfg = compose_config(["experiment=transplant"], return_hydra_config=True)
    return str(cfg.hydra.sweeper.params.ablation).split(",")


def algorithm_of(*overrides: str) -> dict:
    return OmegaConf.to_container(compose_config(["algorithm=q", *overrides]).algorithm)


@pytest.mark.parametrize("base", sorted(BASES))
@pytest.mark.parametrize("switch", sorted(SWITCHES))
def test_each_member_is_its_base_preset_plus_exactly_its_switch(base, switch):
    """transplant_<base>_<switch> composes to the base preset with only the switch's keys changed and its name."""
    preset = BASES[base]
    expected = OmegaConf.to_container(OmegaConf.merge(compose_config([f"algorithm={preset}"]).algorithm,
                                                      SWITCHES[switch]))
    expected["name"] = f"{preset}+{'C+S' if switch == 'CS' else switch}"
    assert algorithm_of(f"ablation=transplant_{base}_{switch}") == expected


@pytest.mark.parametrize("base", sorted(BASES))
def test_a_base_member_is_the_base_preset_itself(base):
    """transplant_<base> is the base preset, name included (the same variant as in experiment baselines)."""
    assert algorithm_of(f"ablation=transplant_{base}") == algorithm_of(f"algorithm={BASES[base]}")


def test_the_experiment_declares_every_composable_member_on_three_maps_and_50_seeds():
    """The sweep: both bases and each switch on each; env1, room, maze line 36; 50 seeds."""
    from qpp.sweep import count_jobs

    expected = [f"transplant_{b}" + s for b in BASES for s in ["", *(f"_{k}" for k in SWITCHES if (b, k) not in REFUSED)]]
    assert sorted(members()) == sorted(expected) and len(expected) == 20
    cfg = compose_config(["experiment=transplant"], return_hydra_config=True)
    assert str(cfg.hydra.sweeper.params.map) == "env1,room-32-32-4,maze-32-32-2-scen36"
    assert count_jobs(cfg) == 20 * 3 * 50


def ps_with_backtracking_python(tables, seed: int, episodes: int, max_steps: int, alpha: float) -> np.ndarray:
    """Prioritized sweeping with n = 0 (its queue never updates Q) and B after every step, in plain Python: the
    kernels' random draws (`epsilon_greedy_python`), then after real step t the sweep k = t-1, ..., 0 over the
    episode's memory, Q(s_k, a_k) += alpha (r_k + gamma max Q(s_k+1) - Q(s_k, a_k)), no bootstrap past the goal."""
    from test_formulas import epsilon_greedy_python

    goal = tables.goal
    Q = np.zeros((tables.n_states, tables.n_actions))
    act = epsilon_greedy_python(Q, np.random.default_rng(seed).random, tables.n_actions)
    for e in range(1, episodes + 1):
        eps, s, memory = 1.0 / e, tables.start, []
        for _ in range(max_steps):
            a = act(s, eps)
            s2, r = int(tables.next_state[s, a]), float(tables.reward[s, a])
            for k in range(len(memory) - 1, -1, -1):
                sk, ak, rk = memory[k]
                nxt = memory[k + 1][0] if k + 1 < len(memory) else s
                target = rk if nxt == goal else rk + tables.gamma[nxt] * Q[nxt].max()
                Q[sk, ak] += alpha * (target - Q[sk, ak])
            memory.append((s, a, r))
            s = s2
            if s == goal:
                break
    return Q


def test_backtracking_after_every_step_composes_with_prioritized_sweeping():
    """With n = 0 the queue updates nothing, so prioritized sweeping + B is B's sweep after every real step: the
    kernel equals the plain-Python loop bit for bit, and every update is B's (none a planning update)."""
    from qpp.env import build_env
    from qpp.learn import train
    from qpp.maps import parse_layout

    algo = compose_config(["algorithm=q", "ablation=transplant_ps_B", "algorithm.model.n=0"]).algorithm
    grid = parse_layout("S...\n.##.\n...G", name="small")
    result = train(algo, grid, seed=3, train_cfg={"max_episodes": 6, "max_steps": 60}, convergence_cfg={"stop": False})
    expected = ps_with_backtracking_python(build_env(grid, algo), seed=3, episodes=6, max_steps=60, alpha=0.3)
    assert np.array_equal(result.q_table, expected) and np.count_nonzero(expected) > 0
    steps = result.episodes["steps"].astype(int)
    assert result.planning_updates == 0 and result.q_updates == sum(t * (t - 1) // 2 for t in steps)


def test_the_composed_variant_with_b_off_is_prioritized_sweeping_bit_for_bit():
    """transplant_ps_B with backtrack.enabled=false runs exactly prioritized_sweeping (Q table, episode records)."""
    from qpp.learn import train

    grid = load_map(compose_config(["map=env1"]).map)
    runs = [train(compose_config(["algorithm=q", *o]).algorithm, grid, seed=1)
            for o in (["ablation=transplant_ps_B", "algorithm.backtrack.enabled=false"], ["algorithm=prioritized_sweeping"])]
    assert np.array_equal(runs[0].q_table, runs[1].q_table)
    assert all(np.array_equal(runs[0].episodes[k], runs[1].episodes[k], equal_nan=True) for k in runs[1].episodes)


def test_backtracking_changes_what_prioritized_sweeping_learns():
    """B on with prioritized sweeping (n = 10): real-step updates appear (B's) and the Q table differs."""
    from qpp.learn import train

    grid = load_map(compose_config(["map=env1"]).map)
    on, off = (train(compose_config(["algorithm=q", f"ablation={m}"]).algorithm, grid, seed=1,
                     train_cfg={"max_episodes": 5}, convergence_cfg={"stop": False})
               for m in ("transplant_ps_B", "transplant_ps"))
    assert off.q_updates == 0 and on.q_updates > 0 and not np.array_equal(on.q_table, off.q_table)


@pytest.mark.parametrize("name, steps", [("env1", 38), ("room-32-32-4", 26), ("maze-32-32-2-scen36", 19)])
def test_on_each_transplant_map_the_optimum_of_eq_9_10_reaches_the_goal(name, steps):
    """Value iteration on R's MDP reaches the goal on each of the experiment's maps, in the moves its YAML states."""
    from qpp import mdp

    out = mdp.solve(compose_config([f"map={name}", "algorithm.distance_reward.enabled=true"]))
    assert out["reached"] and out["steps"] == steps


def test_the_default_maze_line_is_one_where_eq_9_10_does_not_reach_the_goal():
    """maze-32-32-2's default line 5 is not usable for R (why the experiment takes line 36)."""
    from qpp import mdp

    assert not mdp.solve(compose_config(["map=maze-32-32-2", "algorithm.distance_reward.enabled=true"]))["reached"]


def test_a_map_config_named_after_its_scenario_line_keeps_its_name():
    """maze-32-32-2-scen36 is named so once (not ...-scen36-scen36) and belongs to the family maze-32-32-2."""
    grid = load_map(compose_config(["map=maze-32-32-2-scen36"]).map)
    same = load_map(compose_config(["map=maze-32-32-2", "map.scen_index=36"]).map)
    assert grid.name == "maze-32-32-2-scen36" and grid.meta["family"] == "maze-32-32-2"
    assert grid.digest() == same.digest() and same.name == grid.name
