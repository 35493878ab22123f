"""The README's second worked example (section "Your own update"): switch Y, expected SARSA's target in every Q
update (qpp/learn/core.py), worked by hand, against a plain-Python expected SARSA loop and, off, against q; and
the README's code blocks checked to be the repository's code."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf
from test_formulas import episodes_python

from qpp.config import algorithm_config
from qpp.env import build_env
from qpp.learn import train
from qpp.learn.core import alloc_update, for_episode, td_target
from qpp.learn.loop import plain
from qpp.maps import load_map, parse_layout

ROOT = Path(__file__).resolve().parents[1]
ENV1 = OmegaConf.load(ROOT / "conf" / "map" / "env1.yaml")
ROOM = "S....#..\n.##..#..\n....##.G\n..#....."
ON = {"expected_sarsa": {"enabled": True}}


def readme_snippets() -> list[tuple[str, str]]:
    """(file, code) of every code block of the README's "Your own update" section whose fence names a file."""
    readme = (ROOT / "README.md").read_text()
    section = readme.split("### Your own update\n", 1)[1].split("\n### ", 1)[0]
    return re.findall(r"^```python (\S+)\n(.*?)^```$", section, flags=re.M | re.S)


def test_the_readme_snippets_are_the_code_in_the_named_files():
    """Each code block of the section that names a file occurs verbatim in that file: the switch is its config
    field, its branch of the update in core and its descriptor, and nothing else."""
    snippets = readme_snippets()
    assert {f for f, _ in snippets} == {"qpp/config/algorithm.py", "qpp/learn/core.py", "qpp/switches.py"}
    for file, code in snippets:
        assert code in (ROOT / file).read_text(), f"README snippet not in {file}:\n{code}"


def test_the_expected_target_worked_by_hand():
    """Y on S..G from s' = 1 with Q(1, .) = (2, 2, 0, -4) and epsilon 0.5: the policy explores with probability 0.5
    (1/8 an action) and splits the greedy 0.5 between the two tied actions, so sum_a pi(a|s') Q(s', a) =
    0.375 * 2 + 0.375 * 2 + 0.125 * 0 + 0.125 * (-4) = 1, and the target of reward -1 is -1 + 0.95 * 1 = -0.05
    (Q-learning's: -1 + 0.95 * 2 = 0.9); into the goal it is the reward alone."""
    t = build_env(parse_layout("S..G", name="corridor4"), algorithm_config())
    Q = np.zeros((t.n_states, t.n_actions))
    Q[1] = [2.0, 2.0, 0.0, -4.0]
    Q[t.goal] = 7.0
    u = for_episode(alloc_update(t, plain(algorithm_config(ON))), 0.5, 0.5)
    assert td_target(Q, u, 1, -1.0) == pytest.approx(-0.05)
    assert td_target(Q, u, t.goal, 10.0) == 10.0
    q = for_episode(alloc_update(t, plain(algorithm_config())), 0.5, 0.5)
    assert td_target(Q, q, 1, -1.0) == pytest.approx(0.9)


def expected_sarsa_python(tables, seed: int, episodes: int, max_steps: int, alpha: float):
    """Expected SARSA, Sutton & Barto (2nd ed.) 6.6, in plain Python: the target is r + gamma sum_a pi(a|s')
    Q(s', a), pi the epsilon-greedy policy the agent acts by (epsilon = 1 / episode; r alone into the goal), and
    actions are drawn as the kernels draw them (`epsilon_greedy_python`). Returns (Q, steps per episode)."""
    gamma, goal, n_actions = tables.gamma.tolist(), tables.goal, tables.n_actions

    def learn(Q, s, a, s2, r, eps, rand):
        if s2 == goal:
            target = r
        else:
            q2 = Q[s2]
            target = r + gamma[s2] * (eps * sum(q2) / n_actions + (1.0 - eps) * max(q2))
        Q[s][a] += alpha * (target - Q[s][a])

    return episodes_python(tables, seed, episodes, max_steps, learn)


def test_the_kernel_equals_a_plain_python_expected_sarsa():
    """Y on a small room map: the kernels' run is bit for bit (Q table and steps) the plain-Python expected SARSA
    loop on the same seed."""
    grid = parse_layout(ROOM, name="room")
    algo = algorithm_config(ON)
    res = train(algo, grid, seed=5, train_cfg={"max_episodes": 30, "max_steps": 400}, convergence_cfg={"stop": False})
    q_ref, steps_ref = expected_sarsa_python(build_env(grid, algo), seed=5, episodes=30, max_steps=400, alpha=0.3)
    assert res.episodes["steps"].astype(int).tolist() == steps_ref
    assert np.array_equal(res.q_table, q_ref)


def test_expected_sarsa_off_is_q_and_greedy_expected_sarsa_is_q_learning():
    """Y off gives exactly q's run on env1; on, with epsilon 0 (the policy greedy, so its expectation is the max)
    it gives exactly Q-learning's run with epsilon 0."""
    grid = load_map(ENV1)
    base = train(algorithm_config(), grid, seed=3)
    off = train(algorithm_config({"expected_sarsa": {"enabled": False}}), grid, seed=3)
    assert np.array_equal(off.q_table, base.q_table) and off.episodes["steps"].tolist() == base.episodes["steps"].tolist()
    greedy = {"epsilon": {"schedule": "constant", "initial": 0.0}}
    short = {"max_episodes": 30}
    q0 = train(algorithm_config(greedy), grid, seed=3, train_cfg=short)
    y0 = train(algorithm_config({**greedy, **ON}), grid, seed=3, train_cfg=short)
    assert np.array_equal(y0.q_table, q0.q_table) and y0.episodes["steps"].tolist() == q0.episodes["steps"].tolist()


def test_expected_sarsa_on_changes_the_run():
    """Y on (epsilon = 1 / episode) learns other values than q on env1 on the same seed."""
    grid = load_map(ENV1)
    base = train(algorithm_config(), grid, seed=3)
    res = train(algorithm_config(ON), grid, seed=3)
    assert not np.array_equal(res.q_table, base.q_table)
