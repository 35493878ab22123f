"""Variants: the id, the overrides as typed, the sweep warning, and the
report that groups runs by variant and never mixes them."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import pytest  # noqa: E402

from conftest import CONF_DIR, compose_config  # noqa: E402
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
    # each declared variant under its id with today's maps' contents and its id without (runs of unknown digest)
    assert sorted(p["algorithm.name"] for p in found.values()) == ["q", "q", "q_pathnum", "q_pathnum"]
    q = next(p for p in found.values() if p["algorithm.name"] == "q")
    assert variant.variant_id(q) == variant.variant_id(_params("experiment=table1", "algorithm=q", "seed=5"))
    cfg = compose_config(["experiment=table1", "algorithm=q"])
    from omegaconf import OmegaConf

    today = variant.config_maps_digest(OmegaConf.to_container(cfg, resolve=True))
    assert today and variant.variant_id(q, today) in found and variant.variant_id(q) in found
    assert variant.declared_variants("no_such_experiment", str(compose_config.__globals__["CONF_DIR"])) is None


def test_every_run_is_tagged_with_its_variant(tmp_store):
    from qpp.run import run_job

    out = run_job(compose_config(["experiment=table1", "algorithm=q", "seed=0", "train.max_episodes=20",
                                  f"tracking.uri={tmp_store}"]), show_progress=False,
                  overrides=["experiment=table1", "algorithm=q", "seed=0", "train.max_episodes=20"],
                  declared=variant.declared_values({"algorithm": "q,q_pathnum", "map": "env1", "seed": "range(0,50)"}))
    tags = tracking.client(tmp_store).get_run(out["run_id"]).data.tags
    assert tags["qpp.variant"] == variant.variant_id(_params("experiment=table1", "algorithm=q",
                                                              "train.max_episodes=20"), tags["qpp.map_digest"])
    assert tags["qpp.overrides"] == "train.max_episodes=20"


# --------------------------------------------------------------------------------------------------
# The report: one variant per table and preset, the others apart (the contamination cases)

import re  # noqa: E402

import pandas as pd  # noqa: E402

from test_report import md_tables, section  # noqa: E402

TABLE1 = {"algorithm": "q,q_pathnum", "map": "env1", "seed": "range(0,50)"}
"""conf/experiment/table1.yaml's declared sweep (hydra.sweeper.params)."""


def _job(uri: str, *overrides: str) -> dict:
    """One job as a sweep of experiment=table1 runs it: the overrides as typed, the experiment's declaration."""
    from qpp.run import run_job

    typed = ["experiment=table1", *overrides]
    out = run_job(compose_config([*typed, f"tracking.uri={uri}"]), show_progress=False, overrides=typed,
                  declared=variant.declared_values(TABLE1))
    assert out["status"] == "FINISHED"
    return out


def _table1(report) -> tuple[str, list]:
    text = section(report.markdown, "## Table 1")
    return text, md_tables(text)


@pytest.fixture(scope="module")
def contaminated(tmp_path_factory):
    """Table 1 (q, q_pathnum, seeds 0-1) and its report; then alpha=0.25 runs into table1, a max_episodes=50 smoke
    run of seed 0, and alpha=0.9 runs written elsewhere (tracking.experiment=mine); and the report again."""
    from qpp.report import build_report

    root = tmp_path_factory.mktemp("variants")
    uri = f"sqlite:///{root}/mlflow.db"
    for preset in ("q", "q_pathnum"):
        for seed in (0, 1):
            _job(uri, f"algorithm={preset}", "map=env1", f"seed={seed}")
    before = build_report(uri, root / "before", experiments=["table1"], bootstrap=200, conf_dir=CONF_DIR)
    for preset in ("q", "q_pathnum"):
        for seed in (0, 1):
            _job(uri, f"algorithm={preset}", "map=env1", f"seed={seed}", "algorithm.alpha=0.25")
    _job(uri, "algorithm=q", "map=env1", "seed=0", "train.max_episodes=50")
    for seed in (0, 1):
        _job(uri, "algorithm=q", "map=env1", f"seed={seed}", "algorithm.alpha=0.9", "tracking.experiment=mine")
    after = build_report(uri, root / "after", experiments=["table1"], bootstrap=200, conf_dir=CONF_DIR)
    return before, after


def test_other_variants_leave_table1_unchanged(contaminated):
    """alpha=0.25 runs into table1, a 50-episode smoke run of seed 0 and alpha=0.9 runs elsewhere: Table 1's
    numbers (both tables: the paper's columns and the details) are exactly those of the declared runs alone."""
    before, after = contaminated
    text_before, tables_before = _table1(before)
    text_after, tables_after = _table1(after)
    assert tables_after[:2] == tables_before[:2]
    rows = {r["preset"]: r for r in tables_after[1]}
    assert rows["q"]["runs"] == "2" and rows["q_pathnum"]["runs"] == "2"
    assert "Refused" not in text_after
    counts = {r["experiment"]: r for r in md_tables(after.markdown)[0]}
    assert counts["table1"]["superseded"] == "0" and counts["table1"]["other variants"] == "5"


def test_the_new_variants_are_shown_apart_by_name(contaminated):
    _, after = contaminated
    text, tables = _table1(after)
    assert "Other variants in experiment table1" in text
    others = {r["variant"]: r for r in tables[-1]}
    assert set(others) == {"q (alpha=0.25)", "q_pathnum (alpha=0.25)", "q (train.max_episodes=50)"}
    assert others["q (alpha=0.25)"]["runs"] == "2" and others["q (train.max_episodes=50)"]["runs"] == "1"
    assert "alpha=0.9" not in text  # written to another experiment: not part of table1


def test_the_table_lists_the_keys_that_differ_among_its_runs(contaminated):
    _, after = contaminated
    text, _ = _table1(after)
    line = next(x for x in text.splitlines() if x.startswith("Config keys whose values differ"))
    keys = re.findall(r"(?:^|; |: )([a-z_.]+) \(", line)
    assert "algorithm.name" in keys and "algorithm.epsilon.schedule" in keys and "seed" in keys
    assert "algorithm.alpha" not in keys and "train.max_episodes" not in keys


def _synthetic(rows: list[tuple[str, int, dict]]) -> pd.DataFrame:
    """FINISHED table1 runs (preset, episodes, params) with the columns of load_runs and no qpp.overrides tag."""
    out = []
    for i, (preset, episodes, params) in enumerate(rows):
        out.append({"run_id": f"r{i}", "experiment_id": "1", "mlflow_experiment": "table1", "status": "FINISHED",
                    "start_time": pd.Timestamp("2026-01-01", tz="UTC") + pd.Timedelta(seconds=i),
                    "tags.qpp.experiment": "table1", "tags.qpp.preset": preset, "tags.qpp.map": "env1",
                    "tags.qpp.seed": str(i), "metrics.converged": 1.0, "metrics.episodes_to_convergence": float(episodes),
                    "metrics.n_episodes": float(episodes + 9), "params.seed": str(i), "params.map.name": "env1",
                    **{f"params.{k}": v for k, v in params.items()}})
    return pd.DataFrame(out)


Q = {"algorithm.name": "q"}
QP = {"algorithm.name": "q_pathnum", "algorithm.epsilon.schedule": "pathnum"}


def test_a_table_whose_runs_of_one_preset_differ_in_a_deciding_key_is_refused(tmp_path):
    """Older runs without the overrides tag, two caps, neither the declared one: one line naming key and counts."""
    from qpp.report import build_report

    frame = _synthetic([("q", 300, {**Q, "train.max_episodes": "280"}), ("q", 310, {**Q, "train.max_episodes": "280"}),
                        ("q", 320, {**Q, "train.max_episodes": "300"}), ("q_pathnum", 200, QP)])
    report = build_report(frame, tmp_path / "r", experiments=["table1"], bootstrap=100, conf_dir=CONF_DIR)
    text = section(report.markdown, "## Table 1")
    refused = [x for x in text.splitlines() if x.startswith("**Refused:**")]
    assert len(refused) == 1 and "train.max\\_episodes (280: 2 runs, 300: 1 run)" in refused[0]
    assert md_tables(text) == []  # no numbers
    assert len(report.refusals) == 1 and report.refusals[0].startswith("Table 1")


def test_a_table_whose_presets_ran_with_different_settings_is_refused(tmp_path):
    from qpp.report import build_report

    frame = _synthetic([("q", 300, {**Q, "train.max_episodes": "280"}), ("q", 310, {**Q, "train.max_episodes": "280"}),
                        ("q_pathnum", 200, {**QP, "train.max_episodes": "500"})])
    report = build_report(frame, tmp_path / "r", experiments=["table1"], bootstrap=100, conf_dir=CONF_DIR)
    text = section(report.markdown, "## Table 1")
    assert "**Refused:**" in text and "train.max\\_episodes (280: 2 runs, 500: 1 run)" in text


@pytest.mark.parametrize("key, q_value, qp_value", [("convergence.patience", "10", "20"),
                                                     ("convergence.criterion", "length", "identical")])
def test_a_table_whose_presets_ran_with_different_convergence_settings_is_refused(tmp_path, key, q_value, qp_value):
    """Table 1's two presets judged with different convergence.patience (or criterion), all else equal: the table
    is refused in one line naming the key and its run counts, and shows no numbers."""
    from qpp.report import build_report

    frame = _synthetic([("q", 300, {**Q, key: q_value}), ("q", 310, {**Q, key: q_value}),
                        ("q_pathnum", 200, {**QP, key: qp_value})])
    report = build_report(frame, tmp_path / "r", experiments=["table1"], bootstrap=100, conf_dir=CONF_DIR)
    assert len(report.refusals) == 1 and report.refusals[0].startswith("Table 1")
    counts = sorted([f"{q_value}: 2 runs", f"{qp_value}: 1 run"])
    assert f"{key} ({', '.join(counts)})" in report.refusals[0]


def test_one_variant_of_older_runs_is_used_and_the_declared_one_wins_over_the_others(tmp_path):
    """Runs without tags: a cell of one variant is used as it is; of two, the declared one (composed) is used."""
    from qpp.report import build_report

    frame = _synthetic([("q", 300, {**Q, "train.max_episodes": "280"}), ("q_pathnum", 200, {**QP, "train.max_episodes": "280"})])
    report = build_report(frame, tmp_path / "a", experiments=["table1"], bootstrap=100, conf_dir=CONF_DIR)
    text = section(report.markdown, "## Table 1")
    assert "**Refused:**" not in text
    q, qp = (_params("experiment=table1", f"algorithm={p}") for p in ("q", "q_pathnum"))  # every param, as logged
    frame = _synthetic([("q", 300, q), ("q", 301, q), ("q", 900, {**q, "algorithm.alpha": "0.9"}), ("q_pathnum", 200, qp)])
    report = build_report(frame, tmp_path / "b", experiments=["table1"], bootstrap=100, conf_dir=CONF_DIR)
    text = section(report.markdown, "## Table 1")
    rows = {r["preset"]: r for r in md_tables(text)[1]}
    assert rows["q"]["runs"] == "2" and rows["q"]["median"] == "300.5"
    assert {r["variant"] for r in md_tables(text)[-1]} == {"q (alpha=0.9)"}
