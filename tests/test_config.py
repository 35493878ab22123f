"""Config schemas and range checks: every bad value is refused with one line naming its key."""

from __future__ import annotations

from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf.errors import ValidationError

from qpp.config import ConfigError, check_ranges, register_configs

CONF = str(Path(__file__).resolve().parents[1] / "conf")


def composed(*overrides: str):
    register_configs()
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose("config", overrides=list(overrides))


def check(cfg) -> None:
    check_ranges(cfg.algorithm, cfg.train, cfg.convergence, cfg.map, cfg.tracking)


@pytest.mark.parametrize(
    "override, key",
    [
        ("algorithm.alpha=0", "algorithm.alpha"),
        ("algorithm.alpha=1.5", "algorithm.alpha"),
        ("algorithm.learning_rate.lambda_a=0", "algorithm.learning_rate.lambda_a"),
        ("algorithm.learning_rate.lambda_a=1.01", "algorithm.learning_rate.lambda_a"),
        ("algorithm.gamma=-0.1", "algorithm.gamma"),
        ("algorithm.gamma=1.2", "algorithm.gamma"),
        ("train.max_episodes=0", "train.max_episodes"),
        ("train.max_steps=-5", "train.max_steps"),
        ("convergence.patience=0", "convergence.patience"),
        ("convergence.criterion=shortest", "convergence.criterion"),
        ("algorithm.epsilon.schedule=sometimes", "algorithm.epsilon.schedule"),
        ("algorithm.backtrack.when=never", "algorithm.backtrack.when"),
        ("algorithm.apf.per=cell", "algorithm.apf.per"),
        ("algorithm.model.kind=mcts", "algorithm.model.kind"),
        ("algorithm.dyna2.rollouts=-1", "algorithm.dyna2.rollouts"),
        ("algorithm.epsilon.initial=2", "algorithm.epsilon.initial"),
        ("algorithm.traces.lam=1.5", "algorithm.traces.lam"),
        ("tracking.figures=some", "tracking.figures"),
        ("tracking.series=every", "tracking.series"),
    ],
)
def test_out_of_range_values_name_their_key(override, key):
    """A value outside its range raises ConfigError whose single line names the key and the rule."""
    with pytest.raises(ConfigError) as err:
        check(composed(override))
    message = str(err.value)
    assert key in message and "must be" in message and "\n" not in message


@pytest.mark.parametrize("override", ["algorithm.alpha=1", "algorithm.gamma=0", "algorithm.gamma=1",
                                      "train.max_steps=1", "algorithm.learning_rate.lambda_a=1",
                                      "convergence.criterion=identical", "convergence.criterion=optimal",
                                      "tracking.figures=all", "tracking.series=all"])
def test_boundary_values_are_accepted(override):
    """The closed ends of each range are valid: alpha and lambda_a 1, gamma 0 and 1, max_steps 1."""
    check(composed(override))


@pytest.mark.parametrize("override", ["algorithm.backtrack.enabled=maybe", "algorithm.alpha=fast",
                                      "train.max_episodes=many", "seed=abc"])
def test_wrong_types_are_rejected_by_the_schema(override):
    """The structured schema refuses a switch or number given a value of the wrong type."""
    with pytest.raises((ValidationError, ConfigCompositionException)):
        composed(override)


@pytest.mark.parametrize("override", ["algorithm=nonexistent", "map=nowhere", "ablation=ladder_99"])
def test_unknown_preset_or_map_is_rejected(override):
    """An unknown preset, map or ablation member is a composition error, before any run."""
    with pytest.raises(ConfigCompositionException):
        composed(override)


def test_unknown_key_is_rejected():
    """A misspelt key does not silently create a new setting."""
    with pytest.raises(ConfigCompositionException):
        composed("algorithm.alpah=0.2")


@pytest.mark.parametrize("name", ["q", "q_pathnum", "scbq", "sq", "ssq", "ssq_sub", "sspfq", "dyna_q", "dyna_sspfq",
                                  "dynaq_classic", "prioritized_sweeping", "watkins_q_lambda"])
def test_every_preset_composes_and_validates(name):
    """Every preset composes against the schema, passes the range checks and names itself."""
    cfg = composed(f"algorithm={name}")
    check(cfg)
    assert cfg.algorithm.name == name


def test_presets_switch_exactly_what_spec_section_5_says():
    """The presets compose the switches of docs/readings.md §5."""
    def switches(name):
        a = composed(f"algorithm={name}").algorithm
        on = set()
        on |= {"L"} if a.learning_rate.schedule == "paper" else set()
        on |= {"B"} if a.backtrack.enabled else set()
        on |= {"C"} if a.chains.enabled else set()
        on |= {"S"} if a.chains.share else set()
        on |= {"T"} if a.subtargets.enabled else set()
        on |= {"P"} if a.apf.enabled else set()
        on |= {"PT"} if a.subtargets.potential else set()
        on |= {"E"} if a.epsilon.schedule == "pathnum" else set()
        on |= {"R"} if a.distance_reward.enabled else set()
        on |= {"D"} if a.dyna2.enabled else set()
        return on

    sspfq = {"L", "C", "S", "T", "P", "PT", "E", "R"}
    expected = {"q": set(), "q_pathnum": {"E"}, "scbq": {"L", "B"}, "sq": {"L", "C"}, "ssq": {"L", "C", "S"},
                "ssq_sub": {"L", "C", "S", "T"}, "sspfq": sspfq, "dyna_q": {"D"}, "dyna_sspfq": sspfq | {"D"}}
    for name, on in expected.items():
        assert switches(name) == on, name


def test_ablation_members_have_readable_names_and_deltas():
    """Ladder rungs add one switch each on q; leave-one-out members remove one switch from dyna_sspfq."""
    ladder = sorted(p.stem for p in (Path(CONF) / "ablation").glob("ladder_*.yaml"))
    loo = sorted(p.stem for p in (Path(CONF) / "ablation").glob("loo_*.yaml"))
    assert len(ladder) == 11 and len(loo) == 10
    top = composed("algorithm=q", f"ablation={ladder[-1]}").algorithm
    full = composed("algorithm=dyna_sspfq").algorithm
    for key in ("learning_rate", "chains", "subtargets", "apf", "epsilon", "distance_reward", "dyna2"):
        assert top[key] == full[key], key
    assert composed("algorithm=q", f"ablation={ladder[-1]}").algorithm.name == ladder[-1]
    no_d = composed("algorithm=dyna_sspfq", "ablation=loo_no_D").algorithm
    assert not no_d.dyna2.enabled and no_d.chains.share and no_d.name == "loo_no_D"


@pytest.mark.parametrize("override, key", [
    ("map.kind=cave", "map.kind"), ("map.size=3", "map.size"), ("map.pair=5", "map.pair"), ("map.pair=-1", "map.pair"),
    ("map.corridor=3", "map.corridor"), ("map.density=0.6", "map.density"), ("map.room=0", "map.room"),
    ("map.seed=-2", "map.seed")])
def test_check_ranges_refuses_bad_generated_map_keys(override, key):
    """A generated map's keys out of range are a ConfigError naming the key; the defaults pass."""
    from conftest import compose_config

    base = compose_config(["map=generated"])
    check_ranges(base.algorithm, base.train, base.convergence, base.map)
    cfg = compose_config(["map=generated", override])
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        check_ranges(cfg.algorithm, cfg.train, cfg.convergence, cfg.map)


@pytest.mark.parametrize("override, key", [("map.perturb.cells=0", "map.perturb.cells"),
                                           ("map.perturb.seed=-1", "map.perturb.seed")])
def test_check_ranges_refuses_bad_perturbation(override, key):
    """A perturbation's cells < 1 or seed < 0 is a ConfigError naming the key."""
    from conftest import compose_config

    cfg = compose_config(["map=env1_perturbed", override])
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        check_ranges(cfg.algorithm, cfg.train, cfg.convergence, cfg.map)


def test_defaults_live_in_the_schema_alone():
    """conf/config.yaml sets no default the schema has (seed, train, convergence, rerun); the composed config still
    has them, from the dataclasses: max_episodes 2000 and patience 10."""
    import yaml

    from qpp.config import Config

    primary = yaml.safe_load((Path(CONF) / "config.yaml").read_text())
    assert not {"seed", "train", "convergence", "rerun"} & set(primary)
    cfg = composed()
    schema = Config()
    assert cfg.train.max_episodes == schema.train.max_episodes
    assert cfg.convergence.patience == schema.convergence.patience
    assert (cfg.train.max_episodes, cfg.convergence.patience, cfg.seed, cfg.rerun) == (2000, 10, 0, False)


def test_importing_qpp_config_registers_nothing():
    """Registration is explicit: a fresh interpreter that imports qpp.config has no qpp schema in Hydra's store."""
    import subprocess
    import sys

    code = ("import qpp.config\nfrom hydra.core.config_store import ConfigStore\n"
            "print(sorted(k for k in ConfigStore.instance().repo if k not in ('hydra', '_dummy_empty_config_.yaml')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True).stdout
    assert out.strip() == "[]"
