"""A run's variant holds its maps' contents: runs on an edited map file are never pooled into one table row,
and a table whose runs disagree on the map's contents or its optimal length is refused as a mixed table is; runs
logged before the digest tags are still reported."""

from __future__ import annotations

import pandas as pd
import pytest

from conftest import compose_config
from qpp import variant
from qpp.report import build_report
from qpp.report.runs import normalize
from test_report import synthetic

OPEN = "type octile\nheight 6\nwidth 6\nmap\n" + "......\n" * 6
"""A 6 x 6 Moving AI map without walls."""
WALLED = "type octile\nheight 6\nwidth 6\nmap\n......\n......\n@@@@@.\n......\n......\n......\n"
"""The same map with a wall across row 2 but its last cell: the route from [0,0] to [5,0] is longer."""


def _cfg(path, *extra):
    return compose_config(["experiment=table1", "map=movingai", f"map.file={path}", "map.start=[0,0]",
                           "map.goal=[5,0]", *extra])


def test_every_run_is_tagged_with_its_maps_contents_and_its_variant_holds_them(tmp_path):
    """Tag qpp.map_digest (and a transfer run's qpp.source_map_digest) is the map's Grid.digest, as the run key
    holds it; the variant tag changes with the map file's contents, not with its path."""
    from qpp.run import prepare

    path = tmp_path / "m.map"
    path.write_text(OPEN)
    plan = prepare(_cfg(path))
    assert plan.tags["qpp.map_digest"] == plan.grid.digest()
    assert plan.tags["qpp.variant"] == variant.variant_id(plan.params, plan.grid.digest())
    moved = tmp_path / "elsewhere" / "m.map"
    moved.parent.mkdir()
    moved.write_text(OPEN)
    assert prepare(_cfg(moved)).tags["qpp.map_digest"] == plan.tags["qpp.map_digest"]
    path.write_text(WALLED)
    edited = prepare(_cfg(path))
    assert edited.params == plan.params and edited.tags["qpp.variant"] != plan.tags["qpp.variant"]
    transfer = prepare(compose_config(["experiment=table4", "algorithm=q"]))
    assert transfer.tags["qpp.source_map_digest"] == transfer.source.digest()
    assert transfer.tags["qpp.variant"] == variant.variant_id(
        transfer.params, variant.maps_digest(transfer.grid.digest(), transfer.source.digest()))


def test_a_table_of_runs_before_and_after_a_map_file_was_edited_is_refused(tmp_store, tmp_path):
    """Table 1 on a map file, seeds 0-1, then the file edited (a wall: another optimum), seeds 2-3: the same params,
    so the report must tell the runs apart by the map's contents; the table is refused in one line."""
    from qpp.run import run_job

    path = tmp_path / "m.map"
    for text, seeds in ((OPEN, (0, 1)), (WALLED, (2, 3))):
        path.write_text(text)
        for preset in ("q", "q_pathnum"):
            for seed in seeds:
                cfg = _cfg(path, f"algorithm={preset}", f"seed={seed}", "train.max_episodes=30",
                           f"tracking.uri={tmp_store}")
                assert run_job(cfg, show_progress=False)["status"] == "FINISHED"
    other = compose_config(["experiment=table2", "algorithm=q", "seed=0", "train.max_episodes=30",
                            f"tracking.uri={tmp_store}"])
    assert run_job(other, show_progress=False)["status"] == "FINISHED"  # so that the report has a table
    report = build_report(tmp_store, tmp_path / "rep", bootstrap=20)
    line = next(r for r in report.refusals if r.startswith("Table 1"))
    assert "map.digest" in line and "2 runs" in line and "\n" not in line


def _movingai(optima: list[float], digests: list[str | None]) -> pd.DataFrame:
    frame = synthetic("movingai", {"q": [5] * len(optima)})
    frame["tags.qpp.map"] = "maze-32-32-2-scen3"
    frame["params.map.scen_index"] = "3"
    frame["params.map.moves"] = "4"
    frame["metrics.optimal_length"] = optima
    frame["tags.qpp.map_digest"] = digests
    return frame


@pytest.mark.parametrize("optima,digests", [([8.0, 8.0, 14.0, 14.0], ["a" * 64] * 2 + ["b" * 64] * 2),
                                            ([8.0, 8.0, 14.0, 14.0], [None] * 4),
                                            ([14.0] * 4, ["a" * 64] * 2 + ["b" * 64] * 2)])
def test_a_moving_ai_row_over_two_contents_or_optima_of_its_map_is_refused(tmp_path, optima, digests):
    """A row pooling runs of optimum 8 and 14 (with or without digests), or of two map digests: refused, no row."""
    report = build_report(_movingai(optima, digests), tmp_path / "rep", bootstrap=20)
    line = next(r for r in report.refusals if r.startswith("Moving AI benchmark maps"))
    two = len({d for d in digests if d}) > 1
    assert ("map digest" in line and "2 runs" in line) if two else ("optimal length" in line and "8.0: 2 runs" in line)
    assert "| maze-32-32-2-scen3 |" not in (tmp_path / "rep" / "REPORT.md").read_text()


def test_runs_logged_before_the_digest_take_the_one_digest_of_their_cell(tmp_path):
    """Old runs (no digest tag) beside new ones of the same config and one digest: one variant, every run used, no
    refusal; beside new ones of two digests they stay unknown (their params' variant) and the table is refused."""
    frame = synthetic("table1", {"q": [10, 12, 14, 16], "q_pathnum": [8, 9, 11, 12]})
    frame["params.algorithm.name"] = frame["tags.qpp.preset"]
    frame["tags.qpp.map_digest"] = [None, None, "a" * 64, "a" * 64] * 2
    runs = normalize(frame)
    assert runs["map_digest"].tolist() == ["a" * 64] * 8
    assert runs.groupby("preset")["variant"].nunique().tolist() == [1, 1]
    report = build_report(frame, tmp_path / "one", bootstrap=20)
    assert not [r for r in report.refusals if r.startswith("Table 1")]
    frame["tags.qpp.map_digest"] = [None, None, "a" * 64, "b" * 64] * 2
    runs = normalize(frame)
    assert runs["map_digest"].isna().sum() == 4 and runs.groupby("preset")["variant"].nunique().tolist() == [3, 3]
    frame = pd.concat([frame, synthetic("table2", {"q": [10, 12], "sspfq": [3, 4]})], ignore_index=True)
    report = build_report(frame, tmp_path / "two", bootstrap=20)
    assert [r for r in report.refusals if r.startswith("Table 1")]


def test_a_table_whose_presets_disagree_on_the_optimum_is_refused(tmp_path):
    """Old runs without digests: q scored against an optimum of 38, q_pathnum of 40 (an edited env1): refused."""
    frame = synthetic("table1", {"q": [10, 12], "q_pathnum": [8, 9]},
                      optimal_length=lambda preset, seed: 38.0 if preset == "q" else 40.0)
    report = build_report(frame, tmp_path / "rep", bootstrap=20)
    line = next(r for r in report.refusals if r.startswith("Table 1"))
    assert "optimal length (38.0: 2 runs, 40.0: 2 runs)" in line
