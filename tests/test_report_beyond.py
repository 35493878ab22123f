"""The report's section "Beyond the paper": per-problem tables, the three targets' verdicts, the figure."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import pytest  # noqa: E402
import pandas as pd  # noqa: E402

from conftest import compose_config  # noqa: E402
from qpp.report import build_report  # noqa: E402
from test_report import md_tables, row_of, section, synthetic  # noqa: E402


def beyond_frame() -> pd.DataFrame:
    """env1 (target 1 met), maze-32-32-2 with 8 moves (sspfq_geo misses an instance q converged on), random 32."""
    env1 = synthetic("beyond_env1", {"q": [100, 110, 120], "dyna_sspfq_geo": [10, 11, 12]})
    maze = synthetic("beyond", {"q": [None, 50], "sspfq_geo": [30, None], "dyna_sspfq_geo": [20, 25]}, cap=500)
    maze["tags.qpp.map"] = "maze-32-32-2"
    maze["params.map.moves"] = "8"
    maze["params.map.scen_sample"] = "0"
    maze["params.map.scen"] = "maze-32-32-2-even-1.scen"
    rnd = synthetic("beyond_random", {"sspfq_geo": [40, 41], "dyna_sspfq_geo": [30, None]},
                    free_cells=lambda p, s: 800.0)
    rnd["tags.qpp.map"] = "random-32"
    rnd["params.map.random.size"] = "32"
    rnd["params.map.random.seed"] = "0"
    frame = pd.concat([env1, maze, rnd], ignore_index=True)
    frame["run_id"] = [f"r{i}" for i in range(len(frame))]
    return frame


def test_beyond_section_tables_and_verdicts(tmp_path):
    """Means, the q / preset ratio and each target's verdict follow the runs: 10.0x met; two targets missed."""
    report = build_report(beyond_frame(), tmp_path / "r", bootstrap=50)
    text = section(report.path.read_text(), "## Beyond the paper")
    tables = md_tables(text)
    env1 = tables[0]
    assert row_of(env1, "preset", "q")["mean episodes"] == "110.00"
    assert row_of(env1, "preset", "dyna_sspfq_geo")["q / preset (means)"] == "10.0"
    assert row_of(env1, "preset", "dyna_sspfq_geo")["optimal path"] == "3/3"
    maze = tables[1]
    assert row_of(maze, "preset", "sspfq_geo")["converged"] == "1/2 converged; 1 censored at 500"
    verdicts = text[text.index("### Verdicts"):]
    one, two, three = (line for line in verdicts.splitlines() if line[:3] in ("1. ", "2. ", "3. "))
    assert "10.0x fewer" in one and "3/3 of its runs end on an optimal path" in one and one.endswith("Target **met**.")
    assert "sspfq_geo converges on 1 of the 2 instances" in two and "dyna_sspfq_geo converges on 2 of the 2" in two
    assert two.endswith("Target **missed**.")
    assert "sspfq_geo converges on 2/2 runs" in three and "dyna_sspfq_geo converges on 1/2 runs" in three
    assert three.endswith("Target **missed**.")
    assert "1 of 3 measured targets met." in text
    assert (report.out / "figures" / "beyond.png").read_bytes()[:4] == b"\x89PNG"
    assert (report.out / "tables" / "beyond.csv").is_file()


def test_beyond_section_without_runs_says_how_to_run_it(tmp_path):
    """Without any beyond run the section names the commands and is 'not run'."""
    report = build_report(synthetic("table1", {"q": [10, 12], "q_pathnum": [8, 9]}), tmp_path / "r", bootstrap=50)
    text = section(report.path.read_text(), "## Beyond the paper")
    assert "**Not run:**" in text and "experiment=beyond_env1" in text


@pytest.mark.slow
def test_beyond_section_from_a_tiny_real_store(tmp_path):
    """Real runs (env1, a Moving AI scenario, a random map) in a store give the section, its verdicts and figure."""
    from qpp.run import run_job

    uri = "sqlite:///" + str(tmp_path / "mlflow.db")
    jobs = (("beyond_env1", ["map=env1"]),
            ("beyond", ["map=empty-8-8", "map.scen_index=null", "map.scen_sample=0", "map.moves=8"]),
            ("beyond_random", ["map=random", "map.random.size=8"]))
    for experiment, overrides in jobs:
        for preset in ("q", "dyna_sspfq_geo"):
            for seed in (0, 1):
                cfg = compose_config([f"algorithm={preset}", *overrides, f"seed={seed}", f"tracking.uri={uri}",
                                      f"tracking.experiment={experiment}", "train.max_episodes=400"])
                run_job(cfg, show_progress=False)
    report = build_report(uri, tmp_path / "r", bootstrap=100)
    text = section(report.path.read_text(), "## Beyond the paper")
    tables = md_tables(text)
    assert [r["preset"] for r in tables[0]] == ["q", "dyna_sspfq_geo"]
    assert "### Verdicts" in text and text.count("Target **") == 3
    assert (report.out / "figures" / "beyond.png").read_bytes()[:4] == b"\x89PNG"


def generalisation_frame() -> pd.DataFrame:
    """Held-out maps: a maze (corridor 2, 4 moves) and random 30 % maps (8 moves), two pairs each; on the tuned
    Moving AI maps (experiment beyond) sspfq_geo converged everywhere."""
    maze = synthetic("generalisation", {"q": [200, None], "sspfq_geo": [None, 60], "dyna_sspfq_geo": [20, 30]},
                     cap=500)
    maze["params.map.kind"], maze["params.map.corridor"] = "maze", "2"
    maze["params.map.seed"], maze["params.map.pair"] = "100", maze["tags.qpp.seed"]
    maze["tags.qpp.seed"] = "0"
    rnd = synthetic("generalisation", {"q": [90, 100], "sspfq_geo": [40, 50], "dyna_sspfq_geo": [10, 12]})
    rnd["params.map.kind"], rnd["params.map.density"], rnd["params.map.moves"] = "random", "0.3", "8"
    rnd["params.map.seed"], rnd["params.map.pair"] = "101", rnd["tags.qpp.seed"]
    rnd["tags.qpp.seed"] = "0"
    tuned = synthetic("beyond", {"q": [70, 80], "sspfq_geo": [30, 35], "dyna_sspfq_geo": [10, 11]})
    tuned["tags.qpp.map"], tuned["params.map.scen_sample"] = "maze-32-32-2", tuned["tags.qpp.seed"]
    frame = pd.concat([maze, rnd, tuned], ignore_index=True)
    frame["run_id"] = [f"g{i}" for i in range(len(frame))]
    return frame


def test_generalisation_section_pools_each_kind_and_compares_with_the_tuned_maps(tmp_path):
    """One table per kind and moves; sspfq_geo misses one of the two maze instances where q converged (pair 0):
    the held-out target is missed, and the comparison line sets 75 % held out (3 of 4) beside 100 % tuned."""
    report = build_report(generalisation_frame(), tmp_path / "r", bootstrap=50)
    text = section(report.path.read_text(), "## Generalisation: held-out maps")
    tables = md_tables(text.split("### Across maps")[0])  # the problems' tables; the across-maps part follows
    assert len(tables) == 2 and "### Across maps" in text
    maze = next(t for t in tables if row_of(t, "preset", "q")["mean episodes"] == "200.00")
    assert row_of(maze, "preset", "sspfq_geo")["converged"] == "1/2 converged; 1 censored at 500"
    assert "**maze, corridor 2 (4 moves)**" in text and "**random 30 % (8 moves)**" in text
    one = next(line for line in text.splitlines() if line.startswith("1. "))
    assert "sspfq_geo converges on 3 of the 4 instances" in one and one.endswith("Target **missed**.")
    two = next(line for line in text.splitlines() if line.startswith("2. "))
    assert "sspfq_geo: converged on 75 % of the held-out instances" in two and "chosen on: 100 %" in two
    assert "dyna\\_sspfq\\_geo on 2 of 2 problems" in text
    assert "the held-out target is **missed**" in text
    assert (report.out / "figures" / "generalisation.png").read_bytes()[:4] == b"\x89PNG"


def test_generalisation_section_without_runs_says_how_to_run_it(tmp_path):
    report = build_report(synthetic("table1", {"q": [10, 12], "q_pathnum": [8, 9]}), tmp_path / "r", bootstrap=50)
    text = section(report.path.read_text(), "## Generalisation: held-out maps")
    assert "**Not run:**" in text and "experiment=generalisation" in text


def test_the_memoriser_control_changes_neither_the_beyond_nor_the_generalisation_section(tmp_path):
    """Runs of the control memoriser_geo (fewer episodes than any method) beside the methods leave both sections
    as they were: not ranked, not counted in any verdict."""
    def with_control(frame: pd.DataFrame, experiment: str) -> pd.DataFrame:
        rows = frame[frame["tags.qpp.preset"] == "dyna_sspfq_geo"].copy()
        rows["tags.qpp.preset"] = "memoriser_geo"
        rows["metrics.episodes_to_convergence"] = 2.0
        rows["metrics.converged"] = 1.0
        rows["run_id"] = [f"m{i}" for i in range(len(rows))]
        return pd.concat([frame, rows], ignore_index=True)

    for frame, experiment, title in ((beyond_frame(), "beyond", "## Beyond the paper"),
                                     (generalisation_frame(), "generalisation", "## Generalisation: held-out maps")):
        plain = section(build_report(frame, tmp_path / f"{experiment}-a", bootstrap=50).path.read_text(), title)
        both = section(build_report(with_control(frame, experiment), tmp_path / f"{experiment}-b",
                                    bootstrap=50).path.read_text(), title)
        assert "memoriser" not in both and both == plain
