"""`make mlflow-ui` (pipelines/ui.py, qpp/tracking/ui.py): every experiment opens on its runs table, grouped, with its
description.

These tests check what the entry writes into a store, its links and its errors; tests/test_ui_browser.py starts
the real MLflow UI server through the entry and opens its pages in headless Chromium.
"""

from __future__ import annotations

import json
import re
import socket
from pathlib import Path

import numpy as np
import pytest

from pipelines import ui as ui_cli
from qpp import tracking
from qpp.tracking import ui
from qpp.paper import PAPER_TABLES

ROOT = Path(__file__).resolve().parent.parent


def _fake_runs(uri: str, experiment: str, presets=("q", "sspfq"), seeds=(0, 1, 2), variant: bool = False) -> str:
    """Runs with the tags, params and metrics a training run logs (no training: the UI reads only these)."""
    from mlflow.entities import Metric, Param

    eid = tracking.ensure_experiment(uri, experiment)
    c = tracking.client(uri)
    for preset in presets:
        for seed in seeds:
            tags = {"qpp.preset": preset, "qpp.map": "env1", "qpp.seed": str(seed)}
            if variant:
                tags["qpp.variant"] = "abc123"
            run = c.create_run(eid, run_name=f"{preset}-env1-s{seed}", tags=tags)
            c.log_batch(run.info.run_id, params=[Param("seed", str(seed)), Param("algorithm.alpha", "0.3")],
                        metrics=[Metric("episodes_to_convergence", 100.0 + seed, 0, 0), Metric("converged", 1.0, 0, 0),
                                 Metric("train_seconds", 0.1, 0, 0)])
            c.set_terminated(run.info.run_id, "FINISHED")
    return eid


def _view(exp) -> dict:
    envelope = json.loads(exp.tags[ui.VIEW_TAG])
    assert envelope["name"] == ui.VIEW_NAME and isinstance(envelope["createdAt"], int)
    return json.loads(envelope["state"])  # MLflow's saved-view envelope holds the state as a JSON string


def test_prepare_store_sets_kind_view_and_description(tmp_store):
    eid = _fake_runs(tmp_store, "table2")
    prepared = ui.prepare_store(tmp_store, "http://127.0.0.1:5999")
    assert [(p.name, p.runs) for p in prepared] == [("table2", 6)]
    assert prepared[0].url == (f"http://127.0.0.1:5999/#/experiments/{eid}/runs"
                               "?viewStateShareKey=qpp&workflowType=machine_learning")
    exp = tracking.client(tmp_store).get_experiment(eid)
    assert exp.tags[ui.KIND_TAG] == "custom_model_development"
    state = _view(exp)
    # columns only of what the runs hold (no path_over_optimal metric here); the seed is the tag, not the param
    assert state["selectedColumns"] == ["tags.`qpp.variant_label`", "tags.`qpp.map`", "tags.`qpp.seed`",
                                        "metrics.`episodes_to_convergence`", "metrics.`converged`",
                                        "metrics.`train_seconds`"]
    assert state["groupBy"] == {"aggregateFunction": "average",
                                "groupByKeys": [{"mode": "tag", "groupByData": "qpp.variant_label"}]}
    assert state["runsHiddenMode"] == "SHOW_ALL"  # charts over every group, not the first 10
    note = exp.tags[ui.NOTE_TAG]
    spec = PAPER_TABLES["table2"]
    first = note.splitlines()[0]
    assert first.startswith("Table 2: q vs sspfq on env1, 50 seeds")
    assert f"{spec.paper('q').mean:.2f} (q)" in first and f"{spec.paper('sspfq').mean:.2f} (sspfq)" in first
    assert "6 runs (6 FINISHED): presets q, sspfq; maps env1; seeds 0..2; variants q, sspfq." in note


def test_mlflows_empty_default_experiment_is_deleted_and_one_with_runs_kept(tmp_store):
    """The store's empty ``Default`` (MLflow's own, id 0) is deleted, so the UI lists one default experiment."""
    from mlflow.entities import ViewType

    _fake_runs(tmp_store, "default", presets=("q",), seeds=(0,))
    ui.prepare_store(tmp_store, "http://h:1")
    c = tracking.client(tmp_store)
    assert [e.name for e in c.search_experiments(view_type=ViewType.ACTIVE_ONLY)] == ["default"]
    assert c.get_experiment("0").lifecycle_stage == "deleted"
    c.restore_experiment("0")
    c.create_run("0", run_name="mine")
    ui.prepare_store(tmp_store, "http://h:1")
    assert c.get_experiment("0").lifecycle_stage == "active"  # a Default that a user filled is left alone


def test_prepare_store_is_idempotent_and_keeps_an_edited_description(tmp_store):
    eid = _fake_runs(tmp_store, "ablation_ladder", presets=("ladder_00_q",), seeds=(0,))
    ui.prepare_store(tmp_store, "http://h:1")
    c = tracking.client(tmp_store)
    first = c.get_experiment(eid).tags
    ui.prepare_store(tmp_store, "http://h:1")
    assert c.get_experiment(eid).tags == first  # nothing rewritten (the saved view's times included)
    c.set_experiment_tag(eid, ui.NOTE_TAG, "my own notes")
    c.set_experiment_tag(eid, ui.KIND_TAG, "genai_development")
    _fake_runs(tmp_store, "ablation_ladder", presets=("ladder_01_L",), seeds=(0,))
    ui.prepare_store(tmp_store, "http://h:1")
    tags = c.get_experiment(eid).tags
    assert tags[ui.NOTE_TAG] == "my own notes" and tags[ui.KIND_TAG] == "genai_development"  # a user's choice
    assert json.loads(tags[ui.VIEW_TAG])["createdAt"] == json.loads(first[ui.VIEW_TAG])["createdAt"]


def test_an_unedited_description_follows_the_runs(tmp_store):
    eid = _fake_runs(tmp_store, "mine", presets=("q",), seeds=(0,))
    ui.prepare_store(tmp_store, "http://h:1")
    c = tracking.client(tmp_store)
    assert "1 runs (1 FINISHED): presets q" in c.get_experiment(eid).tags[ui.NOTE_TAG]
    assert c.get_experiment(eid).tags[ui.NOTE_TAG].startswith("qpp experiment `mine`.")
    _fake_runs(tmp_store, "mine", presets=("sspfq",), seeds=(4, 9))
    ui.prepare_store(tmp_store, "http://h:1")
    assert "3 runs (3 FINISHED): presets q, sspfq; maps env1; seeds 0, 4, 9;" in c.get_experiment(eid).tags[ui.NOTE_TAG]


def test_older_runs_get_their_variant_label_tag_from_their_params(tmp_store):
    """A run logged before labels existed (no qpp.variant_label tag) is tagged with the label of its params, and the
    table groups it by that label."""
    from mlflow.entities import Param

    from conftest import compose_config

    eid = tracking.ensure_experiment(tmp_store, "table1")
    c = tracking.client(tmp_store)
    params = tracking.flatten_params(compose_config(["experiment=table1", "algorithm=q", "algorithm.alpha=0.25"]))
    run = c.create_run(eid, run_name="q-env1-s0", tags={"qpp.preset": "q", "qpp.map": "env1", "qpp.seed": "0"})
    c.log_batch(run.info.run_id, params=[Param(k, v) for k, v in params.items()])
    prepared = ui.prepare_store(tmp_store, "http://h:1")
    assert c.get_run(run.info.run_id).data.tags["qpp.variant_label"] == "q[alpha=0.25]"
    assert prepared[0].labelled == 1 and "got their qpp.variant_label tag" in ui.listing(tmp_store, "http://h:1",
                                                                                         prepared)
    assert ui.prepare_store(tmp_store, "http://h:1")[0].labelled == 0


def _labelled_runs(uri: str, experiment: str, groups) -> str:
    """Runs tagged (preset, label, map) with the given counts, FINISHED, one metric each (no training)."""
    from mlflow.entities import Metric

    eid = tracking.ensure_experiment(uri, experiment)
    c = tracking.client(uri)
    for (preset, label, where), n in groups.items():
        for seed in range(n):
            tags = {"qpp.preset": preset, "qpp.variant_label": label, "qpp.map": where, "qpp.seed": str(seed)}
            run = c.create_run(eid, run_name=f"{label}-{where}-s{seed}", tags=tags)
            c.log_batch(run.info.run_id, metrics=[Metric("episodes_to_convergence", float(seed), 0, 0)])
            c.set_terminated(run.info.run_id, "FINISHED")
    return eid


def test_an_experiment_of_more_runs_than_the_ui_loads_gets_links_that_each_hold_whole_groups(tmp_store):
    """Over 100 runs: one saved view per link, each filter selects at most 100 runs made of whole (label, map)
    groups, together every run once; a preset of at most 100 runs is one link, a bigger one one per label, and a
    label bigger still one per map."""
    groups = {("q", "q", "env1"): 60, ("q", "q[alpha=0.25]", "env1"): 30,
              ("sspfq", "sspfq", "env1"): 70, ("sspfq", "sspfq[reading=mid_inverse]", "env1"): 50,
              ("dyna_q", "dyna_q", "env1"): 70, ("dyna_q", "dyna_q", "env2"): 60}
    eid = _labelled_runs(tmp_store, "big", groups)
    prepared = ui.prepare_store(tmp_store, "http://h:1")[0]
    c = tracking.client(tmp_store)
    tags = c.get_experiment(eid).tags
    assert [link.what for link, _ in prepared.links] == ["dyna_q on env1", "dyna_q on env2", "q", "sspfq",
                                                         "sspfq[reading=mid_inverse]"]
    seen = []
    for link, url in prepared.links:
        assert url.endswith(f"viewStateShareKey={link.key}&workflowType=machine_learning")
        state = json.loads(json.loads(tags[link.tag])["state"])
        runs = c.search_runs([eid], filter_string=state["searchFilter"], max_results=1000)
        assert len(runs) == link.runs <= ui.PAGE
        found = {}
        for r in runs:
            key = (r.data.tags["qpp.preset"], r.data.tags["qpp.variant_label"], r.data.tags["qpp.map"])
            found[key] = found.get(key, 0) + 1
        assert all(groups[k] == n for k, n in found.items())  # whole groups only
        seen += [r.info.run_id for r in runs]
    assert len(seen) == len(set(seen)) == sum(groups.values())
    assert ui.VIEW_TAG not in tags  # no view of every run: its averages would cover part of the groups
    text = ui.listing(tmp_store, "http://h:1", [prepared])
    assert "big    340 runs, more than the 100 the UI loads at once" in text and "qpp-5" in text


def test_a_view_of_an_earlier_split_is_removed_when_the_runs_fit_again(tmp_store):
    eid = _labelled_runs(tmp_store, "big", {("q", "q", "env1"): 60, ("sspfq", "sspfq", "env1"): 50})
    ui.prepare_store(tmp_store, "http://h:1")
    c = tracking.client(tmp_store)
    assert {k for k in c.get_experiment(eid).tags if ui.is_qpp_view(k)} == {ui.VIEW_TAG + "-1", ui.VIEW_TAG + "-2"}
    for run in c.search_runs([eid], filter_string="tags.`qpp.preset` = 'sspfq'", max_results=100):
        c.delete_run(run.info.run_id)
    ui.prepare_store(tmp_store, "http://h:1")
    assert {k for k in c.get_experiment(eid).tags if ui.is_qpp_view(k)} == {ui.VIEW_TAG}


def test_the_opener_page_stores_the_model_training_navigation_and_goes_on():
    """``/qpp/`` on the UI server: stores MLflow's model-training choice in the browser, then opens its own ``#``."""
    from qpp.tracking import ui_app

    app = ui_app.create_app()
    from mlflow.server import app as flask_app

    assert ui_app.create_app() is app  # idempotent: the route is added once
    page = flask_app.test_client().get(ui_app.OPEN_PATH)
    assert page.status_code == 200 and page.mimetype == "text/html"
    text = page.get_data(as_text=True)
    assert '"mlflow.workflowType_v1": "machine_learning"' in text
    assert 'window.location.replace("../" + (window.location.hash' in text
    assert ui_app.available()  # the installed qpp declares the entry point mlflow server --app-name finds


def test_busy_port_is_one_line_and_exit_2(tmp_store, capsys):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        code = ui_cli.main(["--store", tmp_store, "--port", str(port)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.splitlines() == [f"error: port {port} on 127.0.0.1 is already in use (another MLflow UI?); stop it or "
                                f"choose another port: make mlflow-ui PORT={port + 1}"]


@pytest.mark.parametrize("args, message", [
    (["--port", "0"], "error: --port 0: must be 1..65535"),
    (["--store", "http://127.0.0.1:1"], "error: --store http://127.0.0.1:1: a tracking server has its own UI"),
    (["--store", "/tmp/some/folder"], "error: tracking.uri=/tmp/some/folder: MLflow's file store is not supported"),
])
def test_bad_arguments_are_one_line_and_exit_2(args, message, capsys):
    assert ui_cli.main(args) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith(message), err


def test_default_host_is_localhost_and_the_makefile_passes_host_and_port():
    assert ui_cli.parse_args([]).host == "127.0.0.1" and ui_cli.parse_args([]).port == 5000
    make = (ROOT / "Makefile").read_text()
    assert re.search(r"^HOST \?= 127\.0\.0\.1$", make, re.M) and re.search(r"^PORT \?= 5000$", make, re.M)
    assert "-m pipelines.ui --host $(HOST) --port $(PORT)" in make
    command = ui.server_command("sqlite:////x.db", "127.0.0.1", 5000)
    assert command[1:] == ["server", "--app-name", "qpp-ui", "--host", "127.0.0.1", "--port", "5000",
                           "--backend-store-uri", "sqlite:////x.db", "--workers", "1"]


# ------------------------------------------------------------------------------------------------
# artifacts that preview in the UI


def test_q_values_are_the_max_over_actions_per_cell_with_blocked_cells_nan():
    from qpp.maps import parse_layout
    from qpp.plots import q_values

    grid = parse_layout("S.#\n...\n#.G", name="tiny")
    q = np.arange(36, dtype=float).reshape(9, 4)  # state r * 3 + c: max_a Q = 4 * state + 3
    q[4] = [-1.0, -5.0, -2.0, -3.0]
    v = q_values(grid, q)
    expected = np.array([[3.0, 7.0, np.nan], [15.0, -1.0, 23.0], [np.nan, 31.0, 35.0]])
    assert np.array_equal(np.isnan(v), np.isnan(expected))
    assert np.allclose(v[~np.isnan(v)], expected[~np.isnan(expected)])


def test_q_heatmap_png_colours_cells_by_value(tmp_path):
    """The PNG shows the values: the cell with the highest max_a Q is drawn in the colour map's top colour."""
    from matplotlib import colormaps
    from matplotlib.image import imread

    from qpp.maps import parse_layout
    from qpp.plots import save_q_heatmap_png

    grid = parse_layout("S....\n.....\n..#..\n.....\n....G", name="tiny")
    q = np.zeros((25, 4))
    q[:, 0] = np.arange(25)  # rising towards the goal
    out = save_q_heatmap_png(tmp_path / "q_values.png", grid, q, [(0, 0), (0, 1)], dpi=60)
    img = imread(out)[:, :, :3]
    top = np.array(colormaps["viridis"](1.0)[:3])
    bottom = np.array(colormaps["viridis"](0.0)[:3])
    assert (np.abs(img - top).sum(axis=2) < 0.05).sum() > 50  # the high cells next to the goal
    assert (np.abs(img - bottom).sum(axis=2) < 0.05).sum() > 50  # the low ones next to the start
