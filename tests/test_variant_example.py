"""The README's worked example of adding a switch (section "Your own variant"): switch X, the count-based
exploration bonus of qpp/learn/pieces/count_bonus.py, built and checked by hand, and the README's snippets
checked to be the repository's code."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from qpp.config import algorithm_config
from qpp.learn import train
from qpp.maps import load_map, parse_layout

ROOT = Path(__file__).resolve().parents[1]
ENV1 = OmegaConf.load(ROOT / "conf" / "map" / "env1.yaml")


def readme_snippets() -> list[tuple[str, str]]:
    """(file, code) of every code block of the README's "Your own variant" section whose fence names a file."""
    readme = (ROOT / "README.md").read_text()
    section = readme.split("### Your own variant\n", 1)[1].split("\n### ", 1)[0]
    return re.findall(r"^```python (\S+)\n(.*?)^```$", section, flags=re.M | re.S)


def test_the_readme_snippets_are_the_code_in_the_named_files():
    """Each code block of the section that names a file occurs verbatim in that file (config, descriptor, module,
    call)."""
    snippets = readme_snippets()
    assert {f for f, _ in snippets} == {"qpp/config/algorithm.py", "qpp/switches.py", "qpp/learn/pieces/count_bonus.py",
                                         "qpp/learn/episode.py"}
    for file, code in snippets:
        assert code in (ROOT / file).read_text(), f"README snippet not in {file}:\n{code}"


def test_count_bonus_two_episodes_by_hand():
    """X on S.G, greedy right (Q(0, right) = Q(1, right) = 1, epsilon 0), alpha 0.5, beta 1: episode 1 learns from
    -1 + 1/sqrt(1) = 0 and 10 + 1: Q(0, right) = 1 + 0.5 (0 + 0.95 * 1 - 1) = 0.975, Q(1, right) = 1 + 0.5 (11 - 1)
    = 6; episode 2 from -1 + 1/sqrt(2) and 10 + 1/sqrt(2), the second visit of each pair."""
    grid = parse_layout("S.G", name="corridor3")
    algo = algorithm_config({"alpha": 0.5, "epsilon": {"schedule": "constant", "initial": 0.0},
                             "count_bonus": {"enabled": True, "beta": 1.0}})
    init = np.zeros((3, 4))
    init[0, 1] = init[1, 1] = 1.0
    res = train(algo, grid, seed=0, train_cfg={"max_episodes": 2}, convergence_cfg={"stop": False}, init_q=init)
    b2 = 1.0 / math.sqrt(2.0)
    q0 = 0.975 + 0.5 * ((-1.0 + b2) + 0.95 * 6.0 - 0.975)
    q1 = 6.0 + 0.5 * ((10.0 + b2) - 6.0)
    assert res.q_table[0, 1] == pytest.approx(q0) and res.q_table[1, 1] == pytest.approx(q1)
    assert res.episodes["return"].tolist() == pytest.approx([11.0, 9.0 + 2.0 * b2])
    assert np.count_nonzero(res.q_table) == 2


def test_count_bonus_off_or_zero_is_the_baseline():
    """Switch X off (whatever beta), or on with beta 0, gives exactly q's run on env1 on the same seed."""
    grid = load_map(ENV1)
    base = train(algorithm_config(), grid, seed=3)
    for cb in ({"enabled": False, "beta": 5.0}, {"enabled": True, "beta": 0.0}):
        res = train(algorithm_config({"count_bonus": cb}), grid, seed=3)
        assert np.array_equal(res.q_table, base.q_table)
        assert res.episodes["steps"].tolist() == base.episodes["steps"].tolist()


def test_count_bonus_on_changes_the_run():
    """Switch X on with beta 1 explores differently: env1's run differs from q's on the same seed."""
    grid = load_map(ENV1)
    base = train(algorithm_config(), grid, seed=3)
    res = train(algorithm_config({"count_bonus": {"enabled": True, "beta": 1.0}}), grid, seed=3)
    assert not np.array_equal(res.q_table, base.q_table)
