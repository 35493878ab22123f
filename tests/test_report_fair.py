"""Fair headlines: Table 4's optimal-path counts, the Table 4 family's floor effect, the design-breaks verdict that
tells maps no optimal policy solves apart from tie-break misses; on hand-made MDPs, frames and synthetic stores."""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

from types import SimpleNamespace  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from qpp.mdp import any_optimal_reaches, policy_path, value_iteration  # noqa: E402
from qpp.report import build_report  # noqa: E402
from test_report import section, synthetic  # noqa: E402


def corridor(stay_reward: float) -> SimpleNamespace:
    """Three states, gamma 0 everywhere: from the start (0) action 0 stays (reward `stay_reward`), action 1 moves to
    state 1 (reward -1); from 1 action 0 goes back, action 1 reaches the goal (2, reward 10)."""
    return SimpleNamespace(next_state=np.array([[0, 1], [0, 2], [2, 2]]),
                           reward=np.array([[stay_reward, -1.0], [-1.0, 10.0], [0.0, 0.0]]),
                           gamma=np.zeros(3), free=np.ones(3, dtype=bool), goal=2, start=0)


def test_another_optimal_policy_reaches_the_goal_where_the_lowest_index_tie_break_stays():
    """Staying and moving tie exactly at the start (both -1, gamma 0): the lowest-index policy stays, yet an
    optimal policy reaches the goal."""
    tables = corridor(-1.0)
    vi = value_iteration(tables)
    assert vi.policy[0] == 0 and not policy_path(tables, vi.policy)[1]
    assert any_optimal_reaches(tables, vi)


def test_no_optimal_policy_reaches_the_goal_when_staying_is_strictly_best():
    """When staying earns more than moving (-0.5 against -1, gamma 0), no optimal policy leaves the start."""
    tables = corridor(-0.5)
    assert not any_optimal_reaches(tables, value_iteration(tables))


def test_design_breaks_verdict_counts_maps_without_an_optimum_apart_from_tie_break_misses():
    """Two maps with no optimal policy reaching the goal, one tie-break miss, one fine: each counted with its runs."""
    from qpp.report.sections.design_breaks import NO_OPTIMUM, REACHES, TIE_MISS, verdict_text

    frame = pd.DataFrame({"outcome": [NO_OPTIMUM, NO_OPTIMUM, TIE_MISS, REACHES, None],
                          "runs": [5, 5, 4, 3, 2], "converged": [0, 1, 2, 3, 0]})
    text = verdict_text(frame, "sspfq")
    assert "on 2 of 4 maps no optimal policy of Eq. 9-10 reaches the goal; there sspfq converged in 1 of 10" in text
    assert "On 1 more the lowest-index optimal policy misses it only by its choice among exactly tied" in text
    assert "sspfq converged in 2 of 4 runs there" in text
    assert "On the 1 maps where the lowest-index optimum reaches the goal, 3 of 3 converged" in text


def test_table4_headline_counts_the_runs_that_end_on_an_optimal_path():
    """Every run converges, but only seeds below 2 of q and below 4 of dyna_q end on an optimal path: the headline
    says 2 of 5 and 4 of 5, not only 5/5 converged."""
    runs = synthetic("table4", {"q": [200, 210, 220, 230, 240], "dyna_q": [7, 8, 9, 6, 5]},
                     path_optimal=lambda preset, seed: float(seed < (2 if preset == "q" else 4)))
    runs["tags.qpp.map"] = "env2"
    text = _report(runs)
    line = next(x for x in text.splitlines() if x.startswith("- Table 4 "))
    assert "5/5 and 5/5 converged" in line
    assert line.endswith("; q ends on an optimal env2 path in 2 of 5 runs, dyna\\_q in 4 of 5.")


def _report(runs: pd.DataFrame) -> str:
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        return build_report(runs, Path(tmp) / "r", bootstrap=50).path.read_text()


def _family(means: list[tuple[float, float]], sizes: list[bool], directions: list[bool]) -> pd.DataFrame:
    return pd.DataFrame({"q_mean": [q for q, _ in means], "dyna_q_mean": [d for _, d in means],
                         "ratio": [d / q for q, d in means], "size": sizes, "direction": directions})


def test_family_conclusion_reads_the_papers_size_at_the_floor_as_no_evidence():
    """Two perturbations re-converge in at most 25 episodes (one inside the paper's size), two need 200+: the
    conclusion names the floor, counts the size there and denies the open-route reading."""
    from qpp.report.sections.table4_family import family_conclusion

    frame = _family([(2.0, 1.0), (20.0, 10.0), (300.0, 20.0), (220.0, 15.0)], [True, False, False, False],
                    [True, False, True, True])
    text = family_conclusion(frame, 0.92)
    assert "on 2 of 4 perturbations both methods re-converge at the floor" in text
    assert "q 2.00-20.00, dyna_q 1.00-10.00" in text
    assert "the paper's 0.92x lies inside 1 of those 2 intervals" in text
    assert "on 2 of 2 perturbations above the floor" in text
    assert "met only at the floor" in text and "do not support" in text


def test_family_conclusion_says_when_no_perturbation_needs_relearning():
    """Every perturbation at the floor: no direction is supported."""
    from qpp.report.sections.table4_family import family_conclusion

    text = family_conclusion(_family([(3.0, 1.0), (5.0, 2.0)], [True, True], [True, True]), 0.92)
    assert "on 2 of 2 perturbations both methods re-converge at the floor" in text
    assert "the data support no direction" in text
