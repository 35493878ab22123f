"""The report's layout: one module per section in one build order, names from the tracking schema, maps from the
runs (never from the app's conf/), and nothing done at import."""

from __future__ import annotations

import ast
import os
from pathlib import Path
from types import SimpleNamespace

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import pandas as pd  # noqa: E402
import pytest  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from conftest import compose_config  # noqa: E402

REPORT = Path(__file__).resolve().parent.parent / "qpp" / "report"

SUBSECTIONS = {"effects"}
"""Section modules that are a part of another section (the Ablations section ends with the effects table)."""

FOUND_BY_THE_BUILD = {"tuning"}
"""Section modules the build adds for what it finds in the store, with no declaration: the tuning studies (the
experiments whose every run is an Optuna trial, tag qpp.tune.protocol), which no comparison may read as training
runs."""


def _runs(name: str, **params: str) -> pd.DataFrame:
    return pd.DataFrame([{"run_id": "r1", "used": True, "map": name, "outcome": "converged", "experiment": "table2",
                          "preset": "sspfq", "seed": 0, **{f"params.{k}": v for k, v in params.items()}}])


def test_every_section_module_is_one_renderer_that_a_declaration_names():
    """Each module of qpp/report/sections/ defines one public ``*_section`` renderer, registered in RENDERERS and
    named by a comparison of conf/report/comparisons/ (or, for a section the build adds for what it finds, called
    by the build and in no declaration); every module is under 300 lines."""
    import importlib

    from qpp.report.compare import read_declarations
    from qpp.report.sections import RENDERERS

    named = {c.renderer for c in read_declarations(REPORT.parent.parent / "conf")}
    for path in sorted((REPORT / "sections").glob("*.py")):
        if path.stem == "__init__":
            continue
        module = importlib.import_module(f"qpp.report.sections.{path.stem}")
        entries = [n for n in module.__all__ if n.endswith("_section") or n == "ablation_effects"]
        assert len(entries) == 1, (path.stem, entries)
        if path.stem in FOUND_BY_THE_BUILD:  # no declaration names it: the build itself calls it
            assert entries[0] in (REPORT / "build.py").read_text() and entries[0] not in RENDERERS, path.stem
        elif path.stem not in SUBSECTIONS:
            name = next(k for k, fn in RENDERERS.items() if fn is getattr(module, entries[0]))
            assert name in named, path.stem
    for path in sorted(REPORT.rglob("*.py")):
        assert len(path.read_text().splitlines()) <= 300, path


def test_the_report_never_locates_the_apps_conf_and_sets_nothing_at_import():
    """No module of qpp/report/ calls project_root or sets an environment variable at module level."""
    for path in sorted(REPORT.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)} | {
            n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
        assert "project_root" not in names and "CONF_DIR" not in names, path
        top = [n for n in tree.body if not isinstance(n, (ast.FunctionDef, ast.ClassDef))]
        assert not [n for t in top for n in ast.walk(t) if isinstance(n, ast.Attribute) and n.attr == "environ"], path


def test_a_metric_the_schema_does_not_name_is_refused():
    """Summary metrics are read by their schema names (also under source/); a typo is an error, not a NaN column."""
    from qpp.report.runs import metric, metric_column

    assert metric_column("source/converged") == "metrics.source/converged"
    assert metric(pd.DataFrame({"metrics.converged": [1.0]}), "converged").tolist() == [1.0]
    with pytest.raises(ValueError, match="convergd"):
        metric(pd.DataFrame({"metrics.converged": [1.0]}), "convergd")


def test_figure_one_draws_the_map_of_a_runs_config_artifact_without_a_q_table(tmp_path):
    """No readable q_table.npy: the map comes from the run's config.yaml artifact; a map without runs is not drawn."""
    from qpp.report.sections.maps import maps_section

    cfg_path = tmp_path / "config.yaml"
    OmegaConf.save(compose_config(["map=env1"]), cfg_path)
    files = {"config.yaml": cfg_path}
    from qpp.report.compare import Comparison

    ctx = SimpleNamespace(runs=_runs("env1"), store=SimpleNamespace(artifact=lambda run_id, name: files.get(name)),
                          unselected=lambda *args: None)
    section = maps_section(ctx, Comparison(key="maps", title="Figure 1", experiments=("table2",)))
    assert "- env1: no readable q\\_table.npy artifact; the map from the config.yaml of sspfq seed 0 (table2), " \
           "without a learned path." in section.markdown
    assert "- env2: no run on this map in the store, and no run's config rebuilds the map; not drawn." \
           in section.markdown
    assert list(section.figures) == ["fig1_env1_env2.png"]


def test_a_runs_map_params_rebuild_its_map_unless_they_hold_only_a_layout_hash():
    """A Moving AI map's params rebuild it (load_map); an ASCII layout's params hold its hash, so None."""
    from qpp.maps import load_map
    from qpp.report.runs import map_params
    from qpp.tracking import flatten_params

    cfg = compose_config(["map=empty-8-8"])
    row = pd.Series({f"params.{k}": v for k, v in flatten_params(cfg).items()})
    grid, ref = load_map(map_params(row)), load_map(cfg.map)
    assert (grid.H, grid.W, grid.start, grid.goal, grid.n_free) == (ref.H, ref.W, ref.start, ref.goal, ref.n_free)
    env1 = pd.Series({f"params.{k}": v for k, v in flatten_params(compose_config(["map=env1"])).items()})
    assert map_params(env1) is None
