"""One descriptor per switch (qpp/switches.py): what each preset switches on and is told, the ablation configs
agreeing with the descriptors' members, the range checks and the golden test reading them, and a switch added
through its descriptor only."""

from __future__ import annotations

import re
from pathlib import Path

import golden
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from qpp import switches
from qpp.config import ConfigError, algorithm_config, register_configs
from qpp.config.checks import check_ranges
from qpp.report.paper import LADDER, LOO
from qpp.tracking import flatten_params

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"

PRESETS = {  # preset: (switches on, information class), from the presets' YAML deltas and docs/readings.md §9
    "q": ([], "none"),
    "q_pathnum": (["E"], "none"),
    "scbq": (["L", "B"], "none"),
    "sq": (["L", "C"], "none"),
    "ssq": (["L", "C", "S"], "none"),
    "ssq_sub": (["L", "C", "S", "T"], "geometry"),
    "sspfq": (["L", "C", "S", "T", "P", "PT", "E", "R"], "geometry"),
    "dyna_q": (["D"], "geometry"),
    "dyna_sspfq": (["L", "C", "S", "T", "P", "PT", "E", "R", "D"], "geometry"),
    "sspfq_geo": (["L", "C", "S", "T", "P", "PT", "R"], "oracle"),
    "dyna_sspfq_geo": (["L", "C", "S", "T", "P", "PT", "R", "D"], "oracle"),
    "dynaq_classic": (["model=dynaq"], "none"),
    "prioritized_sweeping": (["model=prioritized"], "none"),
    "watkins_q_lambda": (["traces"], "none"),
    "memoriser_geo": (["R"], "oracle"),
}
PRESETS.update({f"tuned_{base}": PRESETS[base] for base in  # the tuning's twins (pipelines.tune): the same switches
                ("q", "q_pathnum", "sspfq", "dyna_sspfq", "dynaq_classic", "prioritized_sweeping")})


def composed(*overrides: str):
    """The full config composed by Hydra with command-line style overrides."""
    register_configs()
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose("config", overrides=list(overrides))


def test_every_preset_of_conf_is_described():
    """The table of this test covers every preset of conf/algorithm/."""
    assert sorted(PRESETS) == sorted(p.stem for p in (CONF / "algorithm").glob("*.yaml"))


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_each_preset_switches_on_its_switches_and_has_its_information_class(name):
    """switches_on and information_class of each preset, from its config and from its run's flattened params
    (with and without the runs table's ``params.`` prefix): the same answers."""
    cfg = composed(f"algorithm={name}")
    letters, told = PRESETS[name]
    params = flatten_params(cfg)
    for source in (cfg, cfg.algorithm, params, {f"params.{k}": v for k, v in params.items()}):
        assert switches.switches_on(source) == letters
        assert switches.information_class(source) == told


def test_a_run_of_an_older_schema_has_the_missing_switches_off():
    """Params lacking a switch's keys (a run from before the switch existed) read as its default: off."""
    assert switches.switches_on({"algorithm.apf.enabled": "true", "algorithm.name": "x"}) == ["P"]
    assert switches.information_class({"algorithm.name": "q"}) == "none"


def test_a_geodesic_metric_makes_a_switch_oracle_only_when_the_switch_is_on():
    """R with the geodesic metric is oracle; the metric alone, R off, tells nothing; P euclidean is geometry."""
    geo = {"distance_reward": {"metric": "geodesic"}}
    assert switches.information_class(algorithm_config(geo)) == "none"
    assert switches.information_class(algorithm_config({"distance_reward": {"enabled": True, "metric": "geodesic"}})) \
        == "oracle"
    assert switches.information_class(algorithm_config({"apf": {"enabled": True}})) == "geometry"


@pytest.mark.parametrize("rung", LADDER, ids=lambda r: r.preset)
def test_each_ladder_config_switches_on_its_parents_switches_and_its_own(rung):
    """conf/ablation/<rung>.yaml on q turns on exactly its parent's switches plus the rung's own letter."""
    parents = {r.preset: r for r in LADDER}
    expected: list[str] = []
    r = rung
    while r.parent is not None:
        expected.insert(0, r.label.split("+", 1)[1])
        r = parents[r.parent]
    got = switches.switches_on(composed("algorithm=q", f"ablation={rung.preset}").algorithm)
    assert got == [s.letter for s in switches.SWITCHES if s.letter in expected]


@pytest.mark.parametrize("member", LOO, ids=lambda r: r.preset)
def test_each_leave_one_out_config_turns_off_its_switch_and_what_needs_it(member):
    """conf/ablation/loo_no_<X>.yaml on dyna_sspfq turns off exactly X and the switches that require X."""
    full = switches.switches_on(composed("algorithm=dyna_sspfq").algorithm)
    got = switches.switches_on(composed("algorithm=dyna_sspfq", f"ablation={member.preset}").algorithm)
    gone = member.label.removeprefix("-") if member.label.startswith("-") else None
    dropped = {gone} | {s.letter for s in switches.SWITCHES if gone in s.requires} if gone else set()
    assert got == [x for x in full if x not in dropped]


def test_the_ablation_experiments_sweep_the_descriptors_members():
    """conf/experiment/ablation_ladder.yaml and ablation_loo.yaml sweep exactly the ladder's and leave-one-out's
    members (in any order), and every member has its conf/ablation file."""
    for name, members in (("ablation_ladder", LADDER), ("ablation_loo", LOO)):
        swept = OmegaConf.load(CONF / "experiment" / f"{name}.yaml").hydra.sweeper.params.ablation.split(",")
        assert sorted(swept) == sorted(r.preset for r in members)
        assert all((CONF / "ablation" / f"{r.preset}.yaml").is_file() for r in members)


@pytest.mark.parametrize("letter,key,value,rule", [
    ("X", "beta", -0.1, "in [0, 1e6]"), ("D", "rollouts", -1, "in [0, 100]"), ("L", "lambda_a", 0.0, "in (0, 1]"),
    ("B", "when", "never", "one of step, episode")])
def test_the_range_checks_come_from_the_descriptors(letter, key, value, rule):
    """A value outside a descriptor's range is refused naming the key and the descriptor's rule."""
    sw = switches.by_letter(letter)
    assert any(r.key == key for r in sw.ranges)
    with pytest.raises(ConfigError, match=rf"algorithm\.{sw.node}\.{key}=.*: must be {re.escape(rule)}$"):
        check_ranges(algorithm_config({sw.node: {key: value}}))


def test_switches_that_exclude_each_other_are_refused_together():
    """Every pair of a switch and one it excludes is refused, naming the switch's gate."""
    pairs = [(s, switches.by_letter(x)) for s in switches.SWITCHES for x in s.excludes]
    assert pairs
    for a, b in pairs:
        overrides: dict = {}
        for sw in (a, b):
            overrides.setdefault(sw.node, {})[sw.gate] = sw.on
        with pytest.raises(ConfigError, match="must be used without"):
            check_ranges(algorithm_config(overrides))


def test_the_warmup_turns_every_switch_on_in_runs_the_checks_accept():
    """The warm-up's configs pass the range checks and, together, turn every switch on."""
    seen = set()
    for overrides in switches.warmup_overrides():
        algo = algorithm_config(overrides)
        check_ranges(algo)
        seen |= set(switches.switches_on(algo))
    assert seen == {s.letter for s in switches.SWITCHES}


def test_the_golden_test_knows_the_new_switches_keys_from_their_descriptors():
    """tests/golden.py's ADDED_PARAMS is every key of the switches not in the record and every train key, each at
    its default, as a param."""
    added = {s.node for s in switches.SWITCHES if not s.recorded}
    assert added >= {"count_bonus", "expected_sarsa"}
    assert golden.ADDED_PARAMS == {k: v for k, v in flatten_params(composed()).items()
                                   if k.startswith("algorithm.") and k.split(".")[1] in added
                                   or k.startswith("train.")}
    assert golden.ADDED_PARAMS["train.steps_per_cell_length"] == "null"


OWN_FILES = {  # a switch beyond the paper: the files that build it (config, descriptor, implementation, its call)
    "count_bonus": {"qpp/config/algorithm.py", "qpp/switches.py", "qpp/learn/pieces/count_bonus.py",
                    "qpp/learn/episode.py", "qpp/learn/pieces/__init__.py", "qpp/learn/__init__.py"},
    "expected_sarsa": {"qpp/config/algorithm.py", "qpp/switches.py", "qpp/learn/core.py"},
}


@pytest.mark.parametrize("node", sorted(OWN_FILES))
def test_the_worked_examples_are_named_only_in_their_own_files(node):
    """No list elsewhere in the library, the pipelines or the golden test names the worked examples' switches:
    every other place that knows of them reads their descriptor."""
    where = {p.relative_to(ROOT).as_posix() for folder in ("qpp", "pipelines") for p in (ROOT / folder).rglob("*.py")
             if node in p.read_text()}
    assert node not in (ROOT / "tests" / "golden.py").read_text()
    assert where <= OWN_FILES[node] and "qpp/switches.py" in where


@pytest.mark.parametrize("letter", ["X", "Y"])
def test_the_worked_examples_appear_everywhere_through_their_descriptor(letter):
    """Switch X's and Y's descriptors alone put them in a run's description, its information tag, the warm-up and
    the golden test's added params."""
    sw = switches.by_letter(letter)
    algo = algorithm_config({sw.node: {sw.gate: sw.on}})
    assert switches.switches_on(algo) == [letter]
    assert switches.information_class(algo) == sw.information
    assert any(o.get(sw.node, {}).get(sw.gate) == sw.on for o in switches.warmup_overrides())
    assert sw.gate_key in golden.ADDED_PARAMS
