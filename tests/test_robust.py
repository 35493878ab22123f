"""The robustness sections: Tables 1-4 per criterion, readings, Table 4 over a family of env2, effects on two maps.

Each builds a report from small synthetic runs frames (the columns `mlflow.search_runs` gives) and checks
the section's numbers against values recomputed here.
"""

from __future__ import annotations

import os

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")

import math  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from qpp.report import build_report  # noqa: E402
from qpp.report.sections.readings import READING_SWITCHES, run_reading  # noqa: E402
from qpp.report.summary import with_criterion  # noqa: E402
from test_report import md_tables, row_of, section, synthetic  # noqa: E402


def criteria_runs(experiment: str, presets: dict[str, dict[str, list]], **extra) -> pd.DataFrame:
    """Runs with per-criterion metrics: presets[preset][criterion] = episodes per seed (None: censored)."""
    rows = []
    for preset, by_criterion in presets.items():
        n = len(next(iter(by_criterion.values())))
        frame = synthetic(experiment, {preset: by_criterion["length"]}, **extra)
        for c, values in by_criterion.items():
            frame[f"metrics.converged_{c}"] = [0.0 if v is None else 1.0 for v in values]
            frame[f"metrics.episodes_to_convergence_{c}"] = [np.nan if v is None else float(v) for v in values]
        assert len(frame) == n
        rows.append(frame)
    return pd.concat(rows, ignore_index=True)


def test_with_criterion_takes_that_criterions_metrics_and_censors_where_not_met():
    """Outcome and episodes follow converged_<c> / episodes_to_convergence_<c>; a miss is censored at n_episodes."""
    runs = criteria_runs("table1", {"q": {"length": [10, 20], "identical": [30, None]}})
    from qpp.report.runs import normalize

    norm = normalize(runs)
    ident = with_criterion(norm, "identical")
    assert list(ident["outcome"]) == ["converged", "censored"]
    assert ident["episodes"].iloc[0] == 30 and math.isnan(ident["episodes"].iloc[1])
    assert ident["censor_at"].iloc[1] == norm["censor_at"].iloc[1] or not math.isnan(ident["censor_at"].iloc[1])
    assert list(with_criterion(norm, "optimal")["outcome"]) == ["unknown", "unknown"]  # metrics absent


def test_criteria_table_shows_each_criterions_mean_sd_and_ratio(tmp_path):
    """The compact table's cells are mean ± SD of each criterion's converged runs; ratios are of those means."""
    q = {"length": [100, 110, 120], "identical": [200, 260, None], "optimal": [300, 330, 360]}
    qp = {"length": [50, 60, 70], "identical": [90, 90, 120], "optimal": [None, None, None]}
    runs = criteria_runs("table1", {"q": q, "q_pathnum": qp})
    text = build_report(runs, tmp_path / "r", bootstrap=200).path.read_text()
    part = section(text, "## Tables 1-4 under each convergence criterion")
    main, ratios = md_tables(part)[:2]
    row = next(r for r in main if r["preset"] == "q")
    assert row["length"] == f"110.00 ± {np.std([100, 110, 120], ddof=1):.2f}"
    assert row["identical"] == f"230.00 ± {np.std([200, 260], ddof=1):.2f} (2/3)"
    assert next(r for r in main if r["preset"] == "q_pathnum")["optimal"] == "– (0/3)"
    t1 = row_of(ratios, "table", "1")
    assert t1["length"] == f"{60 / 110:.2f}x" and t1["identical"] == f"{100 / 230:.2f}x" and t1["optimal"] == "–"


def test_run_reading_is_read_off_the_params():
    """Each run's reading is the one alternative its params carry; none is default, two are ambiguous."""
    runs = pd.DataFrame({
        "params.algorithm.epsilon.mid": ["inverse", "hold", "hold", "inverse"],
        "params.algorithm.epsilon.count": ["chains", "episodes", "chains", "episodes"],
        "params.algorithm.dyna2.rollouts": ["2", "2", "5", "2"],
        "params.algorithm.dyna2.depth": ["10", "10", "20", "10"],
    })
    assert list(run_reading(runs)) == ["mid_inverse", "count_episodes", "dyna_5x20", "ambiguous"]
    assert {r.key for r in READING_SWITCHES} >= {"mid_inverse", "count_episodes", "apf_successor", "gamma_unclipped",
                                                 "dyna_1x5", "dyna_5x20"}


def _with_params(frame: pd.DataFrame, **params) -> pd.DataFrame:
    for k, v in params.items():
        frame[f"params.{k}"] = v
    return frame


def test_readings_section_recomputes_each_tables_ratio_and_names_the_closest(tmp_path):
    """A reading that acts on the improved preset changes the ratio; one that cannot act is marked n/a."""
    base = {"length": [100] * 4}
    default = pd.concat([
        _with_params(criteria_runs("table2", {"q": {"length": [300, 310, 320, 330]}, "sspfq": {"length": [90, 100, 110, 100]}}),
                     **{"algorithm.epsilon.schedule": "inverse", "algorithm.epsilon.mid": "hold"}),
    ], ignore_index=True)
    default.loc[default["tags.qpp.preset"] == "sspfq", "params.algorithm.epsilon.schedule"] = "pathnum"
    alt = _with_params(criteria_runs("readings", {"sspfq": {"length": [50, 52, 48, 50]}}),
                       **{"algorithm.epsilon.schedule": "pathnum", "algorithm.epsilon.mid": "inverse"})
    alt_d = _with_params(criteria_runs("readings", {"sspfq": base}),
                         **{"algorithm.epsilon.schedule": "pathnum", "algorithm.dyna2.enabled": "false",
                            "algorithm.dyna2.rollouts": "5", "algorithm.dyna2.depth": "20"})
    alt_d["run_id"] += "-d"
    alt["tags.qpp.variant"], alt_d["tags.qpp.variant"] = "v-inverse", "v-dyna"  # two variants of one preset and seed
    text = build_report(pd.concat([default, alt, alt_d], ignore_index=True), tmp_path / "r", bootstrap=200).path.read_text()
    part = section(text, "## Readings")
    rows = md_tables(part)[0]
    col = next(k for k in rows[0] if k.startswith("T2"))
    defaults = rows[0][col]
    assert defaults.startswith(f"{100 / 315:.2f}x")
    inverse = next(r for r in rows if "epsilon.mid=inverse" in r["reading"])[col]
    assert inverse.startswith(f"{50 / 315:.2f}x") and "✓" in inverse  # the paper's 0.16x inside its interval
    dyna = next(r for r in rows if "5 rollouts" in r["reading"])[col]
    assert dyna.startswith("n/a")
    assert "Table 2 (paper 0.16x): closest under **mid\\_inverse**" in part


def test_table4_family_counts_perturbations_that_reproduce_and_splits_by_route(tmp_path):
    """Per perturbation the ratio of means; the summary's median and reproduce counts match a recount."""
    frames = []
    ratios = {0: (0.5, "true"), 1: (0.9, "false"), 2: (1.5, "false")}
    for k, (ratio, blocks) in ratios.items():
        q = [100 + i for i in range(12)]
        f = criteria_runs("table4_family", {"q": {"length": q},
                                            "dyna_q": {"length": [round(x * ratio) for x in q]}})
        f = _with_params(f, **{"map.perturb.seed": str(k), "map.perturb.blocks_route": blocks})
        f["run_id"] += f"-k{k}"
        frames.append(f)
    text = build_report(pd.concat(frames, ignore_index=True), tmp_path / "r", bootstrap=300).path.read_text()
    part = section(text, "## Table 4 over a family of env2")
    summary, per = md_tables(part)[:2]
    everything = row_of(summary, "changes", "all")
    assert everything["perturbations"] == "3"
    assert everything["median ratio"] == f"{np.median([r for r, _ in ratios.values()]):.2f}x"
    assert everything["direction reproduces (ratio < 1, p < 0.05)"] == "2/3"
    assert row_of(summary, "changes", "blocks env1's route")["perturbations"] == "1"
    assert row_of(per, "K", "2")["direction"] == "no"
    assert (tmp_path / "r" / "figures" / "table4_family.png").stat().st_size > 5000


def test_effects_table_marks_a_sign_flip_between_maps(tmp_path):
    """A rung that saves episodes on env1 and costs them on the other map is marked as a significant flip."""
    frames = []
    for m, own in (("env1", [40, 42, 44, 41, 43, 45]), ("room-32-32-4", [140, 142, 144, 141, 143, 145])):
        parent = [100, 101, 102, 103, 104, 105]
        f = criteria_runs("ablation_ladder", {"ladder_04_LCS": {"length": parent, "identical": parent},
                                              "ladder_05_T": {"length": own, "identical": own}})
        f["tags.qpp.map"] = m
        f["run_id"] += f"-{m}"
        frames.append(f)
    text = build_report(pd.concat(frames, ignore_index=True), tmp_path / "r", bootstrap=300).path.read_text()
    part = section(text, "### Each switch's effect on every map and criterion")
    row = row_of(md_tables(part)[0], "member", "05 +T")
    assert row["env1, length"].startswith(f"{np.mean([40, 42, 44, 41, 43, 45]) - 102.5:.2f}")
    assert "**significant** flip between maps (env1 vs room-32-32-4)" in row["sign flips"]
    assert "### Ablation ladder on room-32-32-4" in text


def test_the_study_runs_every_experiment_of_the_project():
    """`pipelines.reproduce --full` (make study-full) covers every experiment config in conf/experiment/: `--all`
    (make study) the paper's tables first, then the rest of the committed report, then FULL after the tuning."""
    from conftest import CONF_DIR
    from pipelines.reproduce import FULL, STUDY, TABLES

    configs = {p.stem for p in (CONF_DIR / "experiment").glob("*.yaml")}
    covered = [*STUDY, *FULL]
    assert configs <= set(covered), f"experiments missing from the study: {sorted(configs - set(covered))}"
    assert len(covered) == len(set(covered)) and not set(STUDY) & set(FULL)
    assert STUDY[:4] == TABLES


def test_each_reading_config_sets_exactly_its_alternative():
    """conf/reading/<key>.yaml composed on sspfq changes only the params that mark that reading (run_reading)."""
    from conftest import compose_config
    from qpp.tracking import flatten_params

    base = flatten_params(compose_config(["algorithm=dyna_sspfq"]).algorithm)
    for reading in READING_SWITCHES:
        alt = flatten_params(compose_config(["algorithm=dyna_sspfq", f"reading={reading.key}"]).algorithm)
        changed = {k: v for k, v in alt.items() if base.get(k) != v}
        assert changed == {k.removeprefix("algorithm."): v for k, v in reading.params}, reading.key
        frame = pd.DataFrame([{f"params.algorithm.{k}": v for k, v in alt.items()}])
        assert run_reading(frame).iloc[0] == reading.key


def test_design_breaks_section_solves_each_maps_eq910_optimum(tmp_path):
    """Random maps rebuilt from a run's params are solved by value iteration; each is told as reaching the goal, a
    tie-break miss (another optimal policy reaches it) or no optimum, and the verdict counts both misses."""
    from qpp.config import algorithm_config
    from qpp.env import build_env
    from qpp.maps import random_map
    from qpp.mdp import any_optimal_reaches, policy_path, value_iteration
    from qpp.report.sections.design_breaks import CELLS, NO_OPTIMUM, REACHES, TIE_MISS
    from qpp.tracking import flatten_params

    algo = algorithm_config({"distance_reward": {"enabled": True}, "name": "sspfq"})
    frames = []
    expected = {}
    for size, seed in ((16, 0), (32, 0), (32, 2)):
        grid = random_map(size, 0.2, seed)
        tables = build_env(grid, algo)
        vi = value_iteration(tables)
        expected[(size, seed)] = (REACHES if policy_path(tables, vi.policy)[1] else
                                  TIE_MISS if any_optimal_reaches(tables, vi) else NO_OPTIMUM)
        f = synthetic("scaling", {"sspfq": [50, None]})
        params = flatten_params({"algorithm": dict(algo), "map": {"name": "random", "moves": 4, "random": {
            "size": size, "density": 0.2, "seed": seed}}})
        for k, v in params.items():
            f[f"params.{k}"] = v
        f["tags.qpp.map"] = "random"
        f["run_id"] += f"-{size}-{seed}"
        frames.append(f)
    assert set(expected.values()) == {REACHES, TIE_MISS, NO_OPTIMUM}  # the three maps cover every outcome
    text = build_report(pd.concat(frames, ignore_index=True), tmp_path / "r", bootstrap=100).path.read_text()
    part = section(text, "## Where the paper's design breaks")
    rows = md_tables(part)[0]
    got = {r["scenario / size"]: r["Eq. 9-10 optimum reaches the goal"] for r in rows}
    for (size, seed), outcome in expected.items():
        cell = next(v for k, v in got.items() if f"random.size={size}" in k and f"random.seed={seed}" in k)
        assert cell == CELLS[outcome]
    assert "on 1 of 3 maps no optimal policy of Eq. 9-10 reaches the goal" in part
    assert "On 1 more the lowest-index optimal policy misses it only" in part


def test_the_study_prints_each_stages_share_of_its_wall_time():
    """`make study`'s closing table: each experiment's seconds and share of the total, a failed stage's
    exit status, the total."""
    from pipelines.reproduce import stage_table

    text = stage_table([("table1", 30.0, 0), ("beyond", 60.0, 1), ("report", 10.0, 0)])
    lines = text.splitlines()
    assert lines[1] == "wall time per stage:"
    assert lines[2].split() == ["table1", "30.0", "s", "30.0", "%"]
    assert lines[3].split() == ["beyond", "60.0", "s", "60.0", "%", "(exit", "1)"]
    assert lines[-1].split() == ["total", "100.0", "s"]
