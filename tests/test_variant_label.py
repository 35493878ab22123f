"""Readable variant labels (qpp/variant_label.py): the rule, its agreement with Hydra's composition, and the tag and
run name every run gets."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import pytest  # noqa: E402
from hypothesis import given, settings, strategies as st  # noqa: E402

from conftest import CONF_DIR, compose_config  # noqa: E402
from qpp import tracking, variant  # noqa: E402
from qpp.variant_label import format_label, readable_label, reference_params  # noqa: E402


def _params(*overrides: str) -> dict[str, str]:
    return tracking.flatten_params(compose_config(list(overrides)))


@pytest.mark.parametrize("overrides, label", [
    (["experiment=table1", "algorithm=q"], "q"),
    (["experiment=table1", "algorithm=q_pathnum"], "q_pathnum"),
    (["experiment=table1", "algorithm=q", "algorithm.alpha=0.25"], "q[alpha=0.25]"),
    (["experiment=readings", "algorithm=sspfq", "reading=mid_inverse"], "sspfq[reading=mid_inverse]"),
    (["experiment=readings", "algorithm=dyna_sspfq", "reading=dyna_5x20"], "dyna_sspfq[reading=dyna_5x20]"),
    (["experiment=ablation_ladder", "ablation=ladder_03_LC"], "ladder_03_LC"),
    (["experiment=ablation_loo", "ablation=loo_no_C"], "loo_no_C"),
    (["experiment=beyond", "algorithm=sspfq_geo"], "sspfq_geo"),
    (["experiment=table4", "algorithm=dyna_q", "seed=3"], "dyna_q"),
    (["algorithm=sspfq", "train.max_episodes=500", "convergence.criterion=optimal"],
     "sspfq[convergence.criterion=optimal,train.max_episodes=500]"),
    (["algorithm=q", "algorithm.name=mine", "algorithm.alpha=0.2"], "mine[alpha=0.2]"),
    (["algorithm=dyna_sspfq", "ablation=loo_no_C"], "loo_no_C"),
    (["experiment=table1", "algorithm=q", "map=env2"], "q"),
])
def test_label_names_the_preset_the_reading_and_the_keys_that_differ(overrides, label):
    """Hand-worked labels: the declared config is its preset, a reading is named, other keys listed, maps left out."""
    assert readable_label(_params(*overrides)) == label


def test_a_key_set_to_its_presets_value_is_the_declared_variant():
    """``algorithm.alpha=0.3`` on q (its own value) changes neither the variant id nor the label."""
    params = _params("experiment=table1", "algorithm=q", "algorithm.alpha=0.3")
    assert readable_label(params) == "q"
    assert variant.variant_id(params) == variant.variant_id(_params("experiment=table1", "algorithm=q"))


def test_the_experiments_own_settings_are_part_of_the_reference():
    """beyond sets train.max_total_steps: its runs do not list it; the same preset outside it does."""
    assert readable_label(_params("experiment=beyond", "algorithm=q")) == "q"
    assert readable_label(_params("algorithm=q", "train.max_total_steps=2000000")) == "q[train.max_total_steps=2000000]"


def test_a_long_label_is_cut_and_carries_the_variant_id():
    params = _params("algorithm=q", "algorithm.alpha=0.2", "algorithm.gamma=0.9", "algorithm.epsilon.initial=0.5",
                     "train.max_episodes=100")
    vid = variant.variant_id(params)
    assert readable_label(params) == f"q[alpha=0.2,epsilon.initial=0.5,+2 more #{vid[:6]}]"


def test_params_without_a_config_get_their_preset_and_an_unknown_config_its_id():
    assert readable_label({"seed": "0", "algorithm.alpha": "0.3"}, preset="q") == "q"
    assert readable_label({"seed": "0"}) == "unknown"
    params = _params("algorithm=q", "algorithm.alpha=0.25")
    assert readable_label(params, conf_dir="/nonexistent") == f"q[#{variant.variant_id(params)[:6]}]"


values = st.text(alphabet="abcdefghij0123456789._", min_size=1, max_size=40)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from([f"algorithm.k{i}" for i in range(8)] + ["train.max_episodes"]), values,
                       max_size=7), st.lists(st.sampled_from(["reading=mid_inverse"]), max_size=1))
def test_format_label_is_short_and_tells_cut_labels_apart(diff, named):
    """Property: at most MOST_PARTS parts and about MOST_CHARS characters in brackets; a cut label carries the id;
    an uncut one lists every key with its value."""
    from qpp.variant_label import MOST_CHARS, MOST_PARTS

    label = format_label("q", named, diff, "0123456789ab")
    if not diff and not named:
        assert label == "q"
        return
    inner = label[2:-1]
    assert label.startswith("q[") and label.endswith("]")
    if "#012345" in inner:
        assert len(inner) <= MOST_CHARS + 8 or inner.count(",") == 0
    else:
        parts = inner.split(",")
        assert len(parts) <= MOST_PARTS and len(inner) <= MOST_CHARS
        assert parts == named + [f"{k.removeprefix('algorithm.')}={v}" for k, v in sorted(diff.items())]


def _hydra_reference(overrides: list[str]) -> dict[str, str]:
    return {k: v for k, v in variant.variant_params(_params(*overrides)).items()
            if not k.startswith(("map.", "experiment.transfer."))}


def _mine(preset: str, experiment: str | None = None, **kw) -> dict[str, str]:
    ref = reference_params(preset, experiment, CONF_DIR, **kw)
    return {k: v for k, v in ref.items() if not k.startswith(("map.", "experiment.transfer."))}


@pytest.mark.parametrize("preset", sorted(p.stem for p in (CONF_DIR / "algorithm").glob("*.yaml")))
def test_every_presets_reference_is_what_hydra_composes(preset):
    """The label's own reading of conf/algorithm/ (a preset's chain of files) equals Hydra's compose."""
    assert _mine(preset) == _hydra_reference([f"algorithm={preset}"])


@pytest.mark.parametrize("experiment, extra", [
    ("beyond", ["algorithm=sspfq"]), ("scaling", ["algorithm=q"]), ("generalisation", ["algorithm=dyna_sspfq_geo"]),
    ("ablation_loo", ["ablation=loo_no_PT"]), ("table4", ["algorithm=q"]),
])
def test_an_experiments_reference_is_what_hydra_composes(experiment, extra):
    preset = extra[0].partition("=")[2] if extra[0].startswith("algorithm=") else None
    ablation = extra[0].partition("=")[2] if extra[0].startswith("ablation=") else None
    base = preset or compose_config([f"experiment={experiment}"]).algorithm.name
    mine = _mine(base if preset else "dyna_sspfq", experiment, ablation=ablation)
    assert mine == _hydra_reference([f"experiment={experiment}", *extra])


@pytest.mark.slow
def test_every_experiment_and_preset_reference_is_what_hydra_composes():
    """Every experiment of conf/ with every preset, against Hydra's compose."""
    for path in sorted((CONF_DIR / "experiment").glob("*.yaml")):
        for preset in sorted(p.stem for p in (CONF_DIR / "algorithm").glob("*.yaml")):
            overrides = [f"experiment={path.stem}", f"algorithm={preset}"]
            assert _mine(preset, path.stem) == _hydra_reference(overrides), overrides


def test_a_run_is_tagged_with_its_label_and_named_after_it(tmp_store, tmp_path):
    """A run of another variant is tagged ``q[alpha=0.25]`` and named ``q[alpha=0.25]-env1-s0``; the declared
    one ``q`` and ``q-env1-s1``."""
    from qpp.run import run_job

    names = {}
    for seed, extra in ((0, ["algorithm.alpha=0.25"]), (1, [])):
        cfg = compose_config(["experiment=table1", "algorithm=q", f"seed={seed}",
                              f"tracking.uri={tmp_store}", *extra])
        outcome = run_job(cfg, output_dir=tmp_path / str(seed))
        run = tracking.client(tmp_store).get_run(outcome["run_id"])
        names[seed] = (run.data.tags["qpp.variant_label"], run.info.run_name)
    assert names == {0: ("q[alpha=0.25]", "q[alpha=0.25]-env1-s0"), 1: ("q", "q-env1-s1")}
