"""Maps through the training pipeline: content-keyed runs, a user's map config mistakes and copies
, and what a perturbed or generated map logs."""

from __future__ import annotations

import shutil

from conftest import CONF_DIR, all_runs, compose_config, run_pipeline
from qpp.maps import PACKAGED_MAPS


def _file_map(path, store, *extra):
    return compose_config(["map=movingai", f"map.file={path}", "map.start=[0,0]", "map.goal=[7,7]",
                           "train.max_episodes=20", f"tracking.uri={store}", *extra])


def test_an_edited_map_file_is_a_new_run_and_a_moved_one_is_not(tmp_store, tmp_path):
    """Edit a .map file and rerun: a new FINISHED run, not a skip. The same contents under
    another path are the same run (skipped): the key holds the contents, not the path."""
    from qpp.run import run_job

    text = (PACKAGED_MAPS / "empty-8-8.map").read_text()
    path = tmp_path / "mine.map"
    path.write_text(text)
    first = run_job(_file_map(path, tmp_store), show_progress=False)
    path.write_text(text.replace("........\n", "..@.....\n", 2))  # two rows get an obstacle
    second = run_job(_file_map(path, tmp_store), show_progress=False)
    assert first["status"] == second["status"] == "FINISHED" and second["run_key"] != first["run_key"]
    (tmp_path / "moved").mkdir()
    moved = shutil.copyfile(path, tmp_path / "moved" / "mine.map")
    third = run_job(_file_map(moved, tmp_store), show_progress=False)
    assert third["status"] == "SKIPPED" and third["run_id"] == second["run_id"]
    assert len(all_runs(tmp_store)) == 2


def test_an_edited_scenario_line_is_a_new_run(tmp_store, tmp_path):
    """The scenario line is part of the key: the same start and goal with another stated length is a new run,
    scored (octile, diagonal cost sqrt 2) against the planner's length in both."""
    from qpp.run import run_job

    shutil.copyfile(PACKAGED_MAPS / "empty-8-8.map", tmp_path / "e.map")
    scen = tmp_path / "e.map.scen"
    keys = []
    for stated in ("9.89949494", "3.0"):
        scen.write_text(f"version 1\n0\te.map\t8\t8\t0\t0\t7\t7\t{stated}\n")
        cfg = compose_config(["map=movingai_dir", f"map.file={tmp_path / 'e.map'}", "map.moves=8",
                              "map.diagonal_cost=sqrt2", "train.max_episodes=20", f"tracking.uri={tmp_store}"])
        out = run_job(cfg, show_progress=False)
        assert out["status"] == "FINISHED" and abs(out["optimal_length"] - 9.899494936611665) < 1e-9
        keys.append(out["run_key"])
    assert keys[0] != keys[1]


def test_a_copied_map_config_runs_under_its_own_name(tmp_path):
    """conf/map/env1.yaml copied to mine.yaml without editing ``name: env1`` runs as 'mine' (tag qpp.map), and
    env1 itself is still env1."""
    from hydra.core.hydra_config import HydraConfig

    from qpp.run import prepare
    from qpp.sweep import without_hydra

    (tmp_path / "map").mkdir()
    shutil.copyfile(CONF_DIR / "map" / "env1.yaml", tmp_path / "map" / "mine.yaml")
    search = f"hydra.searchpath=[file://{tmp_path}]"

    def plan(name):  # as in a job: Hydra's config set, the task function's config without the hydra node
        full = compose_config([f"map={name}", search], return_hydra_config=True)
        HydraConfig.instance().set_config(full)
        try:
            return prepare(without_hydra(full))
        finally:
            HydraConfig.instance().cfg = None

    mine, env1 = plan("mine"), plan("env1")
    assert (mine.grid.name, mine.tags["qpp.map"], env1.grid.name) == ("mine", "mine", "env1")
    assert mine.key == env1.key  # the same cells, start and goal: the same computation, as before


def test_yaml_mistake_in_a_map_config_is_one_line_exit_2(tmp_path):
    """A badly indented map config: ``error: FILE:LINE:COL: invalid YAML ...``, exit 2, no traceback, no store."""
    (tmp_path / "map").mkdir()
    bad = tmp_path / "map" / "mine.yaml"
    bad.write_text("name: mine\nlayout: |\n  S..\n  ..G\n file: null\n")
    proc = run_pipeline(["map=mine", f"hydra.searchpath=[file://{tmp_path}]",
                         f"tracking.uri=sqlite:///{tmp_path}/store.db"], cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr[-2000:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {bad}:5:2: invalid YAML:"), proc.stderr
    assert not (tmp_path / "store.db").exists()


def test_perturbed_and_generated_maps_log_their_metadata(tmp_store):
    """A perturbed map's run logs which cells changed and whether env1's route is blocked (params map.perturb.*,
    tag qpp.map.perturb.blocks_route); a generated map's run logs its family (tag qpp.map_family)."""
    from qpp.maps import load_map, perturb
    from qpp.run import run_job

    base = ["train.max_episodes=20", f"tracking.uri={tmp_store}"]
    run_job(compose_config(["map=env1_perturbed", "map.perturb.seed=2", *base]), show_progress=False)
    run_job(compose_config(["map=generated", "map.kind=rooms", "map.size=16", "map.pair=1", *base]),
            show_progress=False)
    runs = {r.data.tags["qpp.map"]: r for r in all_runs(tmp_store)}
    ref = perturb(load_map(compose_config(["map=env1"]).map), 2, 2)
    p = runs["env1_perturbed-c2-s2"].data
    assert p.params["map.perturb.changed"] == ref.meta["perturb.changed"]
    assert p.params["map.perturb.blocks_route"] == str(ref.meta["perturb.blocks_route"]).lower()
    assert p.tags["qpp.map.perturb.blocks_route"] == p.params["map.perturb.blocks_route"]
    assert runs["rooms3-16-s0-p1"].data.tags["qpp.map_family"] == "rooms3-16-s0"
