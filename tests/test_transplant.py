"""The transplant experiment: each of the paper's improvements added alone to prioritized sweeping and to Dyna-Q,
on maps where Eq. 9-10's optimum reaches the goal; a switch that does not compose with a base is refused."""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from conftest import CONF_DIR, compose_config, run_pipeline
from qpp.config import ConfigError, check_ranges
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
REFUSED = {("ps", "B")}
"""(base, switch) pairs that today's kernels cannot compose (the config check refuses them)."""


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
    """The sweep: both bases and each switch on each, but the refused pairs; env1, room, maze line 36; 50 seeds."""
    from qpp.sweep import count_jobs

    expected = [f"transplant_{b}" + s for b in BASES for s in ["", *(f"_{k}" for k in SWITCHES if (b, k) not in REFUSED)]]
    assert sorted(members()) == sorted(expected) and len(expected) == 19
    cfg = compose_config(["experiment=transplant"], return_hydra_config=True)
    assert str(cfg.hydra.sweeper.params.map) == "env1,room-32-32-4,maze-32-32-2-scen36"
    assert count_jobs(cfg) == 19 * 3 * 50


def test_backtracking_after_every_step_with_prioritized_sweeping_is_refused_naming_why():
    """B (when=step) with model.kind=prioritized is a ConfigError naming the key and the update it lacks."""
    cfg = compose_config(["algorithm=q", "ablation=transplant_ps_B"])
    with pytest.raises(ConfigError, match=r"algorithm\.backtrack\.enabled=True: .*prioritized sweeping replaces"):
        check_ranges(cfg.algorithm)


def test_backtracking_at_the_episode_end_composes_with_prioritized_sweeping():
    """B's end-of-episode sweep runs outside the update branch: with prioritized sweeping it passes the check."""
    cfg = compose_config(["algorithm=q", "ablation=transplant_ps_B", "algorithm.backtrack.when=episode"])
    check_ranges(cfg.algorithm)
    assert cfg.algorithm.backtrack.enabled and cfg.algorithm.model.kind == "prioritized"


def test_a_refused_member_stops_the_sweep_before_any_job_with_one_line(tmp_path, tmp_store):
    """The refused member in a sweep: exit 2, one error line naming the key, no run created."""
    from conftest import all_runs

    proc = run_pipeline(["-m", "experiment=transplant", "ablation=transplant_ps,transplant_ps_B", "map=env1",
                         "seed=0", f"tracking.uri={tmp_store}", f"hydra.sweep.dir={tmp_path / 'sweep'}"],
                        cwd=CONF_DIR.parent)
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert proc.returncode == 2 and len(errors) == 1 and "algorithm.backtrack.enabled" in errors[0], proc.stderr
    assert "Traceback" not in proc.stderr and all_runs(tmp_store) == []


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
