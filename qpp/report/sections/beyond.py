"""Section "Beyond the paper": the map-aware presets beside the paper's and the classical ones.

It reads experiments ``beyond``, ``beyond_env1`` and ``beyond_random`` (conf/experiment/): presets q,
sspfq, dyna_sspfq, sspfq_geo, dyna_sspfq_geo, dynaq_classic, prioritized_sweeping and watkins_q_lambda on env1,
the three Moving AI maps (sampled scenarios, 4 and 8 moves) and random maps 32 x 32 and 64 x 64. A problem is a
map with its move set (Moving AI: all sampled scenarios together; random maps: all map seeds of one size); an
instance is one start-goal problem and run seed (map, moves, scenario or map seed, run seed). Per problem a table
of every preset with the report's criterion and bootstrap CIs, then each target with its measured value and a
plain verdict (met or missed), and a figure of episodes to convergence per problem and preset on a log scale.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from qpp.report import figures, stats
from qpp.report.compare.declare import Comparison
from qpp.report.context import Context, Section
from qpp.report.runs import OUTCOME_CONVERGED, metric, param
from qpp.report.summary import COST_HEADERS, converged_text, cost_cells, cost_record, optimal_text, seeds_text, variant_stats
from qpp.report.md import esc, fmt, fmt_ci, table
from qpp.tracking import schema

__all__ = ["BEYOND", "GEO", "beyond_section", "coverage", "label_problems", "presets_of", "problem_table", "verdict",
           "without_controls"]

BEYOND = "beyond"
EXPERIMENTS = (BEYOND, "beyond_env1", "beyond_random")
ORDER = ("q", "sspfq", "dyna_sspfq", "sspfq_geo", "dyna_sspfq_geo", "dynaq_classic", "prioritized_sweeping",
         "watkins_q_lambda")
GEO = ("sspfq_geo", "dyna_sspfq_geo")
BASELINES = ("dynaq_classic", "prioritized_sweeping", "watkins_q_lambda")
SPEEDUP, OPTIMAL_SHARE = 10.0, 0.95
"""The map-aware presets' targets: episodes of q over dyna_sspfq_geo on env1, and the share of runs on an optimal path."""


def label_problems(runs: pd.DataFrame) -> pd.DataFrame:
    """Columns _kind (env1, movingai, random, other), _problem (shown label) and _instance (problem + seed)."""
    runs = runs.copy()
    size = pd.to_numeric(param(runs, "map.random.size"), errors="coerce")
    moves = param(runs, "map.moves").fillna("4").astype(str)
    scen = param(runs, "map.scen_sample").fillna(param(runs, "map.scen_index")).fillna("-").astype(str)
    map_seed = param(runs, "map.random.seed").fillna("-").astype(str)
    is_random = size.notna()
    is_scen = param(runs, "map.scen").notna() | (scen != "-")
    runs["_kind"] = np.where(is_random, "random", np.where(runs["map"] == "env1", "env1",
                                                          np.where(is_scen, "movingai", "other")))
    size_text = size.map(lambda s: "" if math.isnan(s) else f"{int(s)} x {int(s)}")
    runs["_problem"] = np.where(is_random, "random " + size_text + " (" + moves + " moves)",
                                runs["map"].astype(str) + " (" + moves + " moves)")
    runs["_size"] = size
    runs["_instance"] = (runs["_problem"] + "/" + np.where(is_random, map_seed, scen) + "/s"
                         + runs["seed"].astype(str))
    return runs


def without_controls(runs: pd.DataFrame) -> pd.DataFrame:
    """`runs` without the control presets' (`qpp.controls.CONTROL_PRESETS`): they are not methods to rank."""
    from qpp.controls import CONTROL_PRESETS

    return runs[~runs["preset"].isin(CONTROL_PRESETS)]


def presets_of(runs: pd.DataFrame) -> list[str]:
    found = set(runs["preset"])
    return [p for p in ORDER if p in found] + sorted(found - set(ORDER))


def problem_table(ctx: Context, part: pd.DataFrame, problem: str, section: str = BEYOND,
                  controls: pd.DataFrame | None = None) -> tuple[list[str], list[dict]]:
    """Markdown lines of one problem's table and, when its presets are of more than one information class, of their
    ranking within each class (`controls`: the control runs of the problem, shown beside the ranks, never ranked),
    and its records (`section` seeds the bootstrap)."""
    from qpp.report.compare.ranking import Ranked, mixed_classes, rank_within_classes, ranking_table
    from qpp.report.compare.table import information_of

    per = {p: variant_stats(ctx, part[part["preset"] == p], p, f"{section}/{problem}") for p in presets_of(part)}
    ranked = [Ranked(p, information_of(v.runs), v) for p, v in per.items()]
    if controls is not None and len(controls):
        ranked += [Ranked(p, information_of(c), variant_stats(ctx, c, p, f"{section}/{problem}/control"), True)
                   for p, c in controls.groupby("preset", sort=True)]
    ranks = {r.label: r for r in rank_within_classes(ranked) if not r.control}
    q = per.get("q")
    header = ["preset", "runs", OUTCOME_CONVERGED, "mean episodes", "median", "95% CI of mean", "q / preset (means)",
              "optimal path", *COST_HEADERS]
    rows, records = [], []
    for p, v in per.items():
        ratio = q.summary.mean / v.summary.mean if q is not None and v.summary.converged else math.nan
        rows.append([esc(p), str(v.n), converged_text(v), fmt(v.summary.mean), fmt(v.summary.median, 1),
                     fmt_ci(v.summary.ci), fmt(ratio, 1), optimal_text(v), *cost_cells(v)])
        records.append({"problem": problem, "preset": p, "runs": v.n, OUTCOME_CONVERGED: v.summary.converged,
                        "censored": v.summary.censored, "mean": v.summary.mean, "median": v.summary.median,
                        "ci_lo": v.summary.ci[0], "ci_hi": v.summary.ci[1], "q_over_preset": ratio,
                        "optimal_paths": v.optimal[0], **cost_record(v), "information": ranks[p].information,
                        "class_rank": ranks[p].rank})
    lines = [f"**{esc(problem)}** ({seeds_text(part)}):", "",
             table(header, rows, ["l", "r", "l", "r", "r", "r", "r", "r", "r", "r", "r"]), "",
             *(ranking_table(ranked) if mixed_classes(ranked) else [])]
    return lines, records


def _optimal_share(runs: pd.DataFrame) -> tuple[int, int]:
    opt = metric(runs, schema.PATH_OPTIMAL)
    return int(((opt == 1) & (runs["outcome"] == OUTCOME_CONVERGED)).sum()), len(runs)


def verdict(ok: bool | None) -> str:
    return "not measured" if ok is None else ("**met**" if ok else "**missed**")


def _target_env1(ctx: Context, runs: pd.DataFrame) -> tuple[str, bool | None]:
    env1 = runs[runs["_kind"] == "env1"]
    q, geo = env1[env1["preset"] == "q"], env1[env1["preset"] == "dyna_sspfq_geo"]
    if q.empty or geo.empty:
        return "env1: q and dyna_sspfq_geo were not both run on env1: not measured.", None
    vq = variant_stats(ctx, q, "q", f"{BEYOND}/target1")
    vg = variant_stats(ctx, geo, "dyna_sspfq_geo", f"{BEYOND}/target1")
    ratio = vq.summary.mean / vg.summary.mean if vg.summary.converged and vq.summary.converged else math.nan
    k, n = _optimal_share(geo)
    ok = bool(ratio >= SPEEDUP and k >= OPTIMAL_SHARE * n)
    return (f"env1 ({seeds_text(geo)}): dyna_sspfq_geo needs {fmt(vg.summary.mean)} episodes on average "
            f"({converged_text(vg)}), q {fmt(vq.summary.mean)} ({converged_text(vq)}): {fmt(ratio, 1)}x fewer "
            f"(target >= {SPEEDUP:g}x), and {k}/{n} of its runs end on an optimal path (target >= "
            f"{OPTIMAL_SHARE:.0%}). Target {verdict(ok)}.", ok)


def coverage(runs: pd.DataFrame, what: str) -> tuple[str, bool | None, dict[str, tuple[float, float]]]:
    """The Moving AI target on `runs` (instances in column _instance): each _geo preset converges on every instance
    where any preset converges, and ends on an optimal path in >= 95 % of its runs. Returns the verdict line, met
    (None: no run) and per _geo preset (share of those instances converged, share of runs optimal)."""
    if runs.empty:
        return f"{what}: no run: not measured.", None, {}
    conv = runs.assign(_c=runs["outcome"] == OUTCOME_CONVERGED)
    anyone = conv.groupby("_instance")["_c"].any()
    needed = set(anyone[anyone].index)
    parts, oks, per = [], [], {}
    for p in GEO:
        mine = conv[conv["preset"] == p]
        if mine.empty:
            parts.append(f"{p} was not run")
            oks.append(False)
            continue
        done = set(mine.loc[mine["_c"], "_instance"])
        met = len(needed & done)
        k, n = _optimal_share(mine)
        ok = met == len(needed) and k >= OPTIMAL_SHARE * n
        oks.append(ok)
        per[p] = (met / len(needed) if needed else math.nan, k / n if n else math.nan)
        parts.append(f"{p} converges on {met} of the {len(needed)} instances where any preset converges and ends on "
                     f"an optimal path in {k}/{n} runs ({fmt(100 * k / n if n else math.nan, 0)}%)")
    ok = all(oks)
    return (f"{what} ({runs['_instance'].nunique()} instances: map, moves, sampled scenario and seed): "
            + "; ".join(parts) + f" (targets: every such instance, >= {OPTIMAL_SHARE:.0%} optimal). Target "
            f"{verdict(ok)}.", ok, per)


def _target_random(runs: pd.DataFrame) -> tuple[str, list[str], bool | None, pd.DataFrame]:
    rnd = runs[runs["_kind"] == "random"]
    if rnd.empty:
        return "Random maps: no run: not measured.", [], None, pd.DataFrame()
    parts, oks = [], []
    big = rnd[rnd["_size"] >= 32]
    for p in GEO:
        mine = big[big["preset"] == p]
        c = int((mine["outcome"] == OUTCOME_CONVERGED).sum())
        oks.append(len(mine) > 0 and c == len(mine))
        parts.append(f"{p} converges on {c}/{len(mine)} runs of 32 x 32 and larger")
    ok = all(oks)
    slopes, rows = [], []
    cells = metric(rnd, schema.FREE_CELLS)
    for p in presets_of(rnd):
        mine = rnd[(rnd["preset"] == p) & (rnd["outcome"] == OUTCOME_CONVERGED)]
        e = stats.loglog_slope(cells[mine.index], mine["episodes"])
        s = stats.loglog_slope(cells[mine.index], metric(mine, schema.ENV_STEPS))
        slopes.append({"preset": p, "slope_episodes": e[0], "slope_env_steps": s[0], "points": e[2]})
        rows.append([esc(p), str(e[2]), fmt(e[0]), fmt(s[0])])
    lines = ["Log-log slopes against free cells on the random maps (least squares over converged runs):", "",
             table(["preset", "converged runs", "slope: episodes", "slope: environment steps"], rows,
                   ["l", "r", "r", "r"]), ""]
    text = (f"Random maps ({', '.join(sorted(rnd['_problem'].unique()))}): " + "; ".join(parts)
            + f" (target: every map and seed). Target {verdict(ok)}.")
    return text, lines, ok, pd.DataFrame(slopes)


def beyond_section(ctx: Context, cmp: Comparison) -> Section:
    """The _geo presets next to the paper's and the classical ones per map, the targets' verdicts, one figure."""
    experiments = cmp.experiments
    title = "Beyond the paper"
    gate = ctx.gate(BEYOND, title, list(experiments))
    if gate is not None:
        return gate
    every = label_problems(pd.concat([ctx.experiment(e) for e in experiments]))
    runs = without_controls(every)
    controls = every[~every["run_id"].isin(runs["run_id"])]  # shown beside the ranks, never ranked
    md = [f"## {title}", "",
          f"Experiments {', '.join(experiments)} ({seeds_text(runs)}; `python -m pipelines.train -m experiment=NAME`"
          "): the map-aware presets sspfq\\_geo and "
          "dyna\\_sspfq\\_geo (oracle-informed: the planner's geodesic distance in R and P, docs/readings.md §8; "
          "their settings were chosen on env1 "
          "and the packaged Moving AI maps, see their YAML files) beside the paper's presets and the classical "
          "baselines, with the report's convergence criterion. Moving AI problems pool their sampled scenarios, "
          "random ones their map seeds.", ""]
    records = []
    kinds = {"env1": 0, "movingai": 1, "random": 2, "other": 3}
    problems = runs.drop_duplicates("_problem").assign(_k=lambda d: d["_kind"].map(kinds))
    ordered = list(problems.sort_values(["_k", "_size", "_problem"])["_problem"])
    for problem in ordered:
        lines, recs = problem_table(ctx, runs[runs["_problem"] == problem], problem,
                                    controls=controls[controls["_problem"] == problem])
        md += lines
        records += recs
    t1, ok1 = _target_env1(ctx, runs)
    t2, ok2, _ = coverage(runs[runs["_kind"] == "movingai"], "Moving AI")
    t3, slope_lines, ok3, slopes = _target_random(runs)
    md += slope_lines
    md += ["### Verdicts", "", f"1. {t1}", f"2. {t2}", f"3. {t3}", ""]
    measured = [ok for ok in (ok1, ok2, ok3) if ok is not None]
    met = sum(measured)
    md += [f"In short: {met} of {len(measured)} measured targets met"
           + (f", {3 - len(measured)} not measured." if len(measured) < 3 else "."), ""]
    points = pd.DataFrame({"problem": runs["_problem"], "preset": runs["preset"], "episodes": runs["episodes"],
                           "outcome": runs["outcome"]})
    points = points.assign(_o=points["problem"].map({p: i for i, p in enumerate(ordered)}))
    points = points.sort_values("_o", kind="stable")
    figs = {}
    if not points.empty:
        figs["beyond.png"] = figures.beyond_episodes(points, presets_of(runs), GEO)
        md += ["![Beyond the paper: episodes to convergence per map and preset](figures/beyond.png)", ""]
    status = "ok" if len(measured) == 3 else "partial"
    return Section(BEYOND, title, "\n".join(md), figures=figs,
                   tables={BEYOND: pd.DataFrame(records), "beyond_slopes": slopes}, status=status)
