"""The transplant and tuned sections on small synthetic stores: each improvement against its base per map (ratio,
interval, sign across maps, on episodes and on Q updates), and Tables 1-3's directions with tuned configs."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import pandas as pd  # noqa: E402

from qpp.report import build_report  # noqa: E402
from qpp.report.sections.transplant import Effect, sign, signs_text  # noqa: E402
from test_report import md_tables, section, synthetic  # noqa: E402

MAPS = ("env1", "room-32-32-4", "maze-32-32-2")


def _on(experiment: str, episodes: dict[str, list], m: str, **metrics) -> pd.DataFrame:
    f = synthetic(experiment, episodes, **metrics)
    f["tags.qpp.map"] = m
    f["run_id"] += f"-{m}"
    return f


def _transplant() -> pd.DataFrame:
    """prioritized_sweeping needs 10-12 episodes on every map and 1000 updates; +R needs half the episodes on
    env1 and room but 1.5x on the maze, at twice the updates; +L is as its base everywhere."""
    parts = []
    for m in MAPS:
        slower = m == "maze-32-32-2"
        parts.append(_on("transplant", {"prioritized_sweeping": [10, 11, 12, 10, 11, 12]}, m,
                         q_updates=1000.0, planning_updates=0.0))
        parts.append(_on("transplant", {"prioritized_sweeping+R": [15, 16, 18, 15, 16, 18] if slower
                                        else [5, 5, 6, 5, 5, 6]}, m, q_updates=2000.0, planning_updates=0.0))
        parts.append(_on("transplant", {"prioritized_sweeping+L": [10, 12, 11, 12, 10, 11]}, m,
                         q_updates=lambda p, s: 990.0 + 5 * s, planning_updates=0.0))
    return pd.concat(parts, ignore_index=True)


def test_sign_is_read_from_the_interval_against_one():
    """Interval below 1: −; above: +; holding 1: 0; none: ?."""
    assert [sign(Effect(0.5, ci, (5, 5))) for ci in ((0.4, 0.6), (1.2, 1.5), (0.8, 1.1), (float("nan"),) * 2)] == \
        ["−", "+", "0", "?"]
    assert signs_text(["−", "−", "+"]) == "−/−/+: mixed"
    assert signs_text(["−", "0", "−"]) == "−/0/−: helps on 2 of 3"


def test_transplant_reports_each_members_ratio_and_sign_on_every_map(tmp_path):
    """+R: 0.48x the base's episodes on env1 and room (16/3 over 11), 1.48x on the maze (49/3 over 11: mixed), 2x
    the updates everywhere;
    +L holds 1 on episodes; dynaq_classic has no runs and is said so."""
    text = build_report(_transplant(), tmp_path / "r", bootstrap=200).path.read_text()
    part = section(text, "## Transplant")
    (rows,) = md_tables(part)
    r = next(x for x in rows if x["member"] == "R")
    assert r["env1: episodes"].startswith("0.48x") and r["maze-32-32-2: episodes"].startswith("1.48x")
    assert r["room-32-32-4: Q updates"].startswith("2.00x")
    assert r["sign: episodes"].endswith(": mixed") and "−" in r["sign: episodes"]
    assert r["sign: Q updates"] == "+/+/+: costs on all 3"
    ell = next(x for x in rows if x["member"] == "L")
    assert ell["sign: episodes"] == "0/0/0: no clear effect on 3"
    assert "No runs of dynaq\\_classic or its members." in part
    assert "Not run: prioritized\\_sweeping+B" in part
    assert "Improvements that save episodes for prioritized\\_sweeping on every map: none." in part
    csv = pd.read_csv(tmp_path / "r" / "tables" / "transplant.csv")
    assert len(csv) == 2 * 3 and set(csv["map"]) == set(MAPS)


def _tuned() -> pd.DataFrame:
    """env1: q 100, q_pathnum 80 (Table 1 holds); tuned_q 50, tuned_q_pathnum 60 (reversed when tuned)."""
    def spread(x):
        return [x - 2, x - 1, x, x + 1, x + 2, x]
    return _on("tuned", {"q": spread(100), "q_pathnum": spread(80), "tuned_q": spread(50),
                         "tuned_q_pathnum": spread(60)}, "env1")


def test_tuned_section_says_which_direction_survives_tuning(tmp_path):
    """Table 1 holds with default configs and reverses with tuned ones: it does not survive; Tables 2-3 not run."""
    text = build_report(_tuned(), tmp_path / "r", bootstrap=200).path.read_text()
    part = section(text, "## Tuned baselines")
    presets, pairs = md_tables(part)
    q = next(x for x in presets if x["preset"] == "q")
    assert (q["default mean"], q["tuned mean"]) == ("100.00", "50.00") and q["tuned / default"].startswith("0.50x")
    one = next(x for x in pairs if x["table"] == "Table 1")
    assert (one["default direction"], one["tuned direction"], one["survives tuning"]) == ("holds", "reversed", "no")
    two = next(x for x in pairs if x["table"] == "Table 2")
    assert two["default direction"] == "not measured" and two["survives tuning"] == "–"
    assert "**Verdict:** Directions that survive tuning both sides: none (of 3 table-and-map pairs)." in part
