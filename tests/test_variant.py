"""Variants (issue 14 section 1, issue 13 point 4): the id, the overrides as typed, the sweep warning, and the
report that groups runs by variant and never mixes them."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import pytest  # noqa: E402

from conftest import compose_config  # noqa: E402
from qpp import tracking, variant  # noqa: E402


def _params(*overrides: str) -> dict[str, str]:
    return tracking.flatten_params(compose_config(list(overrides)))


def test_variant_id_ignores_seed_tracking_and_rerun_and_follows_every_variant_key():
    base = variant.variant_id(_params("experiment=table1", "algorithm=q"))
    assert variant.variant_id(_params("experiment=table1", "algorithm=q", "seed=7", "rerun=true",
                                      "tracking.experiment=elsewhere")) == base
    for change in ("algorithm.alpha=0.25", "train.max_episodes=50", "convergence.patience=5", "map=env2",
                   "algorithm=q_pathnum", "algorithm.epsilon.f_e=40"):
        assert variant.variant_id(_params("experiment=table1", "algorithm=q", change)) != base, change
    # a key written with its default value is the same variant; the experiment's name is not part of it
    assert variant.variant_id(_params("experiment=table1", "algorithm=q", "algorithm.alpha=0.3")) == base
    assert variant.variant_id(_params("experiment=table2", "algorithm=q")) == base


def test_a_config_key_missing_from_an_older_run_reads_as_its_default():
    """A run logged before a field existed (its param absent) has the id of a new run with the field's default."""
    params = _params("algorithm=sspfq")
    older = {k: v for k, v in params.items() if k not in ("algorithm.apf.per", "train.max_total_steps")}
    assert variant.variant_id(older) == variant.variant_id(params)
    assert variant.variant_id({**older, "algorithm.apf.per": "successor"}) != variant.variant_id(params)


def test_label_names_the_preset_and_the_differing_keys():
    declared = _params("experiment=table1", "algorithm=q")
    mine = _params("experiment=table1", "algorithm=q", "algorithm.alpha=0.25", "train.max_episodes=50")
    diff = variant.differing(mine, declared)
    assert diff == {"algorithm.alpha": "0.25", "train.max_episodes": "50"}
    assert variant.label("q", diff) == "q (alpha=0.25, train.max_episodes=50)"
    assert variant.label("q", {}) == "q"


def test_typed_overrides_keep_only_what_the_experiment_does_not_declare():
    declared = variant.declared_values({"algorithm": "q,q_pathnum", "map": "env1", "seed": "range(0,50)"})
    assert declared["seed"] == {str(s) for s in range(50)}
    typed = ["algorithm=q", "map=env1", "seed=3", "experiment=table1", "algorithm.alpha=0.25",
             "tracking.uri=sqlite:////x.db", "hydra/launcher=joblib", "rerun=true", "algorithm=sspfq", "map=env2"]
    assert variant.typed_overrides(typed, declared) == ["algorithm.alpha=0.25", "algorithm=sspfq", "map=env2"]


def test_sweep_warning_names_the_keys_and_says_where_else_to_write():
    params = {"algorithm": "q,q_pathnum", "map": "env1", "seed": "range(0,50)"}
    assert variant.sweep_warning("table1", ["experiment=table1", "seed=0,1", "hydra/launcher=joblib"], params) is None
    assert variant.sweep_warning("table1", ["algorithm=q_pathnum,q"], params) is None
    text = variant.sweep_warning("table1", ["experiment=table1", "seed=0,1", "algorithm.alpha=0.25"], params)
    assert text.startswith("warning: ") and "algorithm.alpha=0.25" in text and "tracking.experiment=" in text
    assert "algorithm=sspfq" in variant.sweep_warning("table1", ["algorithm=q,sspfq"], params)
    assert variant.sweep_warning("mine", ["algorithm.alpha=0.25"], params) is None  # not a paper experiment


def test_declared_variants_are_the_experiments_sweep_composed():
    found = variant.declared_variants("table1", str(compose_config.__globals__["CONF_DIR"]))
    assert sorted(p["algorithm.name"] for p in found.values()) == ["q", "q_pathnum"]
    q = next(p for p in found.values() if p["algorithm.name"] == "q")
    assert variant.variant_id(q) == variant.variant_id(_params("experiment=table1", "algorithm=q", "seed=5"))
    assert variant.declared_variants("no_such_experiment", str(compose_config.__globals__["CONF_DIR"])) is None


def test_every_run_is_tagged_with_its_variant(tmp_store):
    from pipelines.train import run_job

    out = run_job(compose_config(["experiment=table1", "algorithm=q", "seed=0", "train.max_episodes=20",
                                  f"tracking.uri={tmp_store}"]), show_progress=False,
                  overrides=["experiment=table1", "algorithm=q", "seed=0", "train.max_episodes=20"],
                  declared=variant.declared_values({"algorithm": "q,q_pathnum", "map": "env1", "seed": "range(0,50)"}))
    tags = tracking.client(tmp_store).get_run(out["run_id"]).data.tags
    assert tags["qpp.variant"] == variant.variant_id(_params("experiment=table1", "algorithm=q",
                                                              "train.max_episodes=20"))
    assert tags["qpp.overrides"] == "train.max_episodes=20"
