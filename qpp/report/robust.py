"""How robust each finding is: the three convergence criteria, the readings as sensitivities, Table 4 over a
family of env2 (SPEC 2, 7, 8; issue "findings that survive a second look").

* `criteria_section`: Tables 1-4 under each convergence criterion (metrics ``episodes_to_convergence_<c>``
  and ``converged_<c>`` that every run logs), beside the paper's means and SDs.
* `readings_section`: the experiment ``readings`` runs the presets of Tables 1-3 under each alternative
  reading of SPEC 8, one at a time; a run's reading is read off its params (`READING_SWITCHES`). The
  section recomputes each table's ratio of means under every reading and says which brings it closest to
  the paper's.
* `table4_family_section`: the experiment ``table4_family`` repeats Table 4 on env1 with two cells changed
  (``map=env1_perturbed map.perturb.seed=K``), and shows the distribution of the ratio dyna_q / q.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from qpp.report import robust_figures, stats
from qpp.report.core import Context, Section, VariantStats, variant_stats
from qpp.report.load import metric, param
from qpp.report.md import esc, fmt, fmt_ci, fmt_p, table
from qpp.report.paper import PAPER_TABLES, TABLES, TableSpec

__all__ = ["CRITERIA", "READING_SWITCHES", "criteria_section", "readings_section", "run_reading",
           "table4_family_section", "with_criterion"]

CRITERIA = ("length", "identical", "optimal")
"""SPEC 2's convergence criteria, the headline first."""

CRITERION_TEXT = {
    "length": "greedy path reaches the goal with the same length for K episodes (the headline)",
    "identical": "greedy path identical for K episodes",
    "optimal": "greedy path as short as the planner's optimum for K episodes (an oracle score)",
}

READINGS = "readings"
TABLE4_FAMILY = "table4_family"


def with_criterion(runs: pd.DataFrame, criterion: str) -> pd.DataFrame:
    """`runs` with ``outcome``, ``episodes`` and ``censor_at`` recomputed for one convergence criterion.

    Runs of an older schema without the criterion's metrics get outcome 'unknown' (counted, never averaged).
    """
    out = runs.copy()
    conv = metric(out, f"converged_{criterion}")
    e = metric(out, f"episodes_to_convergence_{criterion}")
    converged = (conv == 1) & e.notna()
    censored = conv == 0
    out["outcome"] = np.where(converged, "converged", np.where(censored, "censored", "unknown"))
    out["episodes"] = e.where(converged)
    ran = metric(out, "n_episodes")
    max_ep = pd.to_numeric(param(out, "train.max_episodes"), errors="coerce")
    out["censor_at"] = ran.where(ran.notna(), max_ep).where(censored)
    return out


def _mean_sd(v: VariantStats) -> str:
    s = v.summary
    if not s.converged:
        return f"– (0/{s.n})"
    text = f"{fmt(s.mean)} ± {fmt(s.sd)}"
    return text if s.converged == s.n else f"{text} ({s.converged}/{s.n})"


def _ratio(imp: VariantStats, base: VariantStats) -> float:
    if imp.summary.converged and base.summary.converged:
        return imp.summary.mean / base.summary.mean
    return math.nan


def _table_runs(ctx: Context, spec: TableSpec) -> pd.DataFrame:
    runs = ctx.experiment(spec.key)
    return runs[(runs["map"] == spec.map) & runs["preset"].isin(spec.presets)]


# --------------------------------------------------------------------------------------------------
# the three criteria


def criteria_section(ctx: Context) -> Section:
    """Tables 1-4 with each criterion: mean ± SD of converged runs, converged counts, ratios, beside the paper."""
    title = "Tables 1-4 under each convergence criterion"
    gate = ctx.gate("criteria", title, [t.key for t in TABLES])
    if gate is not None:
        return gate
    header = ["table", "preset", "paper mean ± SD", *[f"{c}" for c in CRITERIA]]
    rows, ratio_rows, records = [], [], []
    cvs: dict[str, list[float]] = {c: [] for c in CRITERIA}
    for spec in TABLES:
        runs = _table_runs(ctx, spec)
        if runs.empty:
            continue
        per = {c: {p: variant_stats(ctx, with_criterion(runs[runs["preset"] == p], c), p, f"criteria/{spec.key}/{c}")
                   for p in spec.presets} for c in CRITERIA}
        for row in spec.rows:
            cells = [_mean_sd(per[c][row.preset]) for c in CRITERIA]
            rows.append([str(spec.number), esc(row.preset), f"{row.mean:.2f} ± {row.sd:.2f}", *cells])
            for c in CRITERIA:
                s = per[c][row.preset].summary
                records.append({"table": spec.number, "preset": row.preset, "criterion": c, "runs": s.n,
                                "converged": s.converged, "mean": s.mean, "sd": s.sd, "median": s.median,
                                "ci_lo": s.ci[0], "ci_hi": s.ci[1], "paper_mean": row.mean, "paper_sd": row.sd})
                if s.converged > 1 and s.mean > 0:
                    cvs[c].append((s.sd / s.mean) / (row.sd / row.mean))
        ratios = [_ratio(per[c][spec.improved], per[c][spec.baseline]) for c in CRITERIA]
        ratio_rows.append([str(spec.number), f"{esc(spec.improved)} / {esc(spec.baseline)}",
                           f"{spec.paper_ratio:.2f}x", *[fmt(r) + "x" if math.isfinite(r) else "–" for r in ratios]])
    md = [f"## {title}", "",
          "Every run scores all three criteria of SPEC 2 (K = `convergence.patience` episodes in a row): " +
          "; ".join(f"**{c}**: {CRITERION_TEXT[c]}" for c in CRITERIA) + ". Training stops when `length` and "
          "`identical` have both converged, so one run serves every criterion; `optimal` is censored when the "
          "greedy path was not optimal for K episodes by then. Mean ± SD over converged runs (converged/runs "
          "when some are censored).", "",
          table(header, rows, ["r", "l", "r", "r", "r", "r"]), "",
          "Ratios of means (improved / baseline), the quantity the verdicts judge:", "",
          table(["table", "pair", "paper", *CRITERIA], ratio_rows, ["r", "l", "r", "r", "r", "r"]), ""]
    spread = {c: float(np.median(v)) for c, v in cvs.items() if v}
    if spread:
        nearest = min(spread, key=lambda c: abs(math.log(spread[c])))
        md += ["Spread: per row, our coefficient of variation (SD / mean) over the paper's; the median of that "
               "ratio is " + ", ".join(f"{c} {fmt(v)}x" for c, v in spread.items()) + f". The paper's SDs favour "
               f"**{nearest}** (the ratio nearest 1x; our maps are not the paper's, so only the relative spread is "
               "compared).", ""]
    return Section("criteria", title, "\n".join(md), tables={"criteria": pd.DataFrame(records)})


# --------------------------------------------------------------------------------------------------
# readings


@dataclass(frozen=True)
class ReadingSwitch:
    """One alternative reading of SPEC 8: the params that mark its runs, and what must be on for it to act."""

    key: str
    label: str
    params: tuple[tuple[str, str], ...]
    """(param, value) pairs of the alternative; the default reading is every other value."""
    acts_when: tuple[str, str]
    """(param, value): the reading can change a preset's runs only when this holds."""


READING_SWITCHES: tuple[ReadingSwitch, ...] = (
    ReadingSwitch("mid_inverse", "E between n_min and n_max: epsilon follows initial / episode (`epsilon.mid=inverse`)",
                  (("algorithm.epsilon.mid", "inverse"),), ("algorithm.epsilon.schedule", "pathnum")),
    ReadingSwitch("count_episodes", "E's n counts goal-reaching episodes with a start-goal chain "
                  "(`epsilon.count=episodes`)",
                  (("algorithm.epsilon.count", "episodes"),), ("algorithm.epsilon.schedule", "pathnum")),
    ReadingSwitch("apf_successor", "P per successor, not per state (`apf.per=successor`)",
                  (("algorithm.apf.per", "successor"),), ("algorithm.apf.enabled", "true")),
    ReadingSwitch("gamma_unclipped", "R's gamma not clipped to [0, 1] (`distance_reward.gamma_clip=false`)",
                  (("algorithm.distance_reward.gamma_clip", "false"),), ("algorithm.distance_reward.enabled", "true")),
    ReadingSwitch("dyna_1x5", "D with 1 rollout of depth 5 (`dyna2.rollouts=1 dyna2.depth=5`)",
                  (("algorithm.dyna2.rollouts", "1"), ("algorithm.dyna2.depth", "5")),
                  ("algorithm.dyna2.enabled", "true")),
    ReadingSwitch("dyna_5x20", "D with 5 rollouts of depth 20 (`dyna2.rollouts=5 dyna2.depth=20`)",
                  (("algorithm.dyna2.rollouts", "5"), ("algorithm.dyna2.depth", "20")),
                  ("algorithm.dyna2.enabled", "true")),
)
"""The config readings of SPEC 8 that `conf/reading/` sets (the criterion reading needs no runs of its own)."""

READING_TABLES = ("table1", "table2", "table3")


def _is(runs: pd.DataFrame, key: str, value: str) -> pd.Series:
    return param(runs, key).astype(str).str.lower() == value.lower()


def run_reading(runs: pd.DataFrame) -> pd.Series:
    """The reading key of each run ('default' when it matches none, 'ambiguous' when several)."""
    hits = pd.DataFrame({r.key: np.logical_and.reduce([_is(runs, k, v) for k, v in r.params])
                         for r in READING_SWITCHES}, index=runs.index)
    count = hits.sum(axis=1)
    first = hits.idxmax(axis=1) if len(hits.columns) else pd.Series("default", index=runs.index)
    return pd.Series(np.where(count == 0, "default", np.where(count == 1, first, "ambiguous")), index=runs.index)


def _acts(runs: pd.DataFrame, reading: ReadingSwitch) -> bool:
    return bool(len(runs)) and bool(_is(runs, *reading.acts_when).all())


def readings_section(ctx: Context) -> Section:
    """Per reading of SPEC 8, the ratio of each of Tables 1-3 under it, and which reading is closest to the paper."""
    title = "Readings: every ambiguous formula as a sensitivity"
    gate = ctx.gate(READINGS, title, [READINGS])
    if gate is not None:
        return gate
    alt = ctx.experiment(READINGS).copy()
    alt["_reading"] = run_reading(alt)
    notes = []
    odd = alt[~alt["_reading"].isin([r.key for r in READING_SWITCHES])]
    if len(odd):
        notes.append(f"{len(odd)} runs of experiment {READINGS} match no single reading and are left out.")
    specs = [PAPER_TABLES[k] for k in READING_TABLES]
    defaults = {s.key: _table_runs(ctx, s) for s in specs}
    header = ["reading", *[f"T{s.number} {esc(s.improved)} / {esc(s.baseline)} (paper {s.paper_ratio:.2f}x)"
                           for s in specs]]
    rows, records = [], []
    closeness: dict[str, list[tuple[float, str, float]]] = {s.key: [] for s in specs}

    def ratio_cell(spec: TableSpec, imp: VariantStats, base: VariantStats, label: str, acted: bool) -> str:
        r = _ratio(imp, base)
        if not math.isfinite(r):
            return "–"
        ci = stats.bootstrap_ratio_ci(imp.values, base.values, ctx.n_boot, ctx.rng(READINGS, spec.key, label))
        closeness[spec.key].append((abs(math.log(r / spec.paper_ratio)), label, r))
        records.append({"reading": label, "table": spec.number, "ratio": r, "ci_lo": ci[0], "ci_hi": ci[1],
                        "paper_ratio": spec.paper_ratio, "improved_mean": imp.summary.mean,
                        "baseline_mean": base.summary.mean, "acts": acted})
        inside = ci[0] <= spec.paper_ratio <= ci[1]
        return f"{fmt(r)}x {fmt_ci(ci)}" + (" ✓" if inside else "") + ("" if acted else " (n/a)")

    # the default reading under each criterion (the criterion is a reading too, SPEC 8)
    for c in CRITERIA:
        cells = []
        for spec in specs:
            runs = with_criterion(defaults[spec.key], c)
            per = {p: variant_stats(ctx, runs[runs["preset"] == p], p, f"{READINGS}/{c}") for p in spec.presets}
            label = "default" if c == "length" else f"criterion {c}"
            cells.append(ratio_cell(spec, per[spec.improved], per[spec.baseline], label, True))
        rows.append([("SPEC defaults (criterion length)" if c == "length" else f"criterion `{c}`"), *cells])
    for reading in READING_SWITCHES:
        cells = []
        mine = alt[alt["_reading"] == reading.key]
        if mine.empty:
            rows.append([reading.label, *["not run"] * len(specs)])
            continue
        for spec in specs:
            per, acted = {}, False
            for p in spec.presets:
                own = mine[(mine["preset"] == p) & (mine["map"] == spec.map)]
                if _acts(own, reading):
                    acted = True
                    src = own
                else:  # the reading cannot change this preset: its default runs stand
                    src = defaults[spec.key][defaults[spec.key]["preset"] == p]
                per[p] = variant_stats(ctx, with_criterion(src, "length"), p, f"{READINGS}/{reading.key}/{spec.key}")
            cells.append(ratio_cell(spec, per[spec.improved], per[spec.baseline], reading.key, acted)
                         if acted else "n/a (no preset of the table uses it)")
        rows.append([reading.label, *cells])
    md = [f"## {title}", "",
          f"Experiment {READINGS} runs the improved presets of Tables 1-3 on env1 under each alternative reading of "
          "SPEC 8, one at a time (`conf/reading/`); the baseline q is untouched by every reading, so its runs of "
          "each table stand. Each cell is the table's ratio of means (improved / baseline, criterion length "
          "unless the row says otherwise) with its bootstrap 95% interval; ✓: the paper's ratio lies inside it; "
          "(n/a): the reading changes no preset of that table. Criterion rows re-score the tables' own runs.", "",
          table(header, rows, ["l"] + ["r"] * len(specs)), ""]
    verdicts = []
    for spec in specs:
        found = sorted(closeness[spec.key])
        if not found:
            continue
        _, best, r = found[0]
        default = next((x for x in found if x[1] == "default"), None)
        text = (f"Table {spec.number} (paper {spec.paper_ratio:.2f}x): closest under **{esc(best)}** ({fmt(r)}x)")
        if default is not None and best != "default":
            text += f"; the SPEC defaults give {fmt(default[2])}x"
        verdicts.append(text + ".")
    if verdicts:
        md += ["Which reading the paper's own numbers favour (the ratio nearest the paper's, in log terms): "
               + " ".join(verdicts) + " Defaults stay SPEC's; a reading that moves a ratio toward the paper's is "
               "evidence about the paper's implementation, not proof.", ""]
    if notes:
        md += ["Notes: " + " ".join(notes), ""]
    return Section(READINGS, title, "\n".join(md), tables={"readings": pd.DataFrame(records)})


# --------------------------------------------------------------------------------------------------
# Table 4 over a family of env2

PERTURB_SEED = "map.perturb.seed"
BLOCKS_ROUTE = ("map.perturb.blocks_route", "map.blocks_route")
"""Params that tell whether a perturbation blocks env1's optimal route (the first one present is used)."""


def _blocks(runs: pd.DataFrame) -> pd.Series:
    for key in BLOCKS_ROUTE:
        values = param(runs, key)
        if values.notna().any():
            return values.astype(str).str.lower().map({"true": "blocks env1's route", "false": "keeps env1's route"})
    tag = runs.get("tags.qpp.map.blocks_route")
    if tag is not None:
        return tag.astype(str).str.lower().map({"true": "blocks env1's route", "false": "keeps env1's route"})
    return pd.Series("unknown", index=runs.index)


def table4_family_section(ctx: Context) -> Section:
    """Table 4's ratio dyna_q / q over 20 seeded two-cell changes of env1: median, IQR, how many reproduce."""
    title = "Table 4 over a family of env2"
    gate = ctx.gate(TABLE4_FAMILY, title, [TABLE4_FAMILY])
    if gate is not None:
        return gate
    spec = PAPER_TABLES["table4"]
    runs = ctx.experiment(TABLE4_FAMILY).copy()
    runs["_k"] = pd.to_numeric(param(runs, PERTURB_SEED), errors="coerce")
    runs["_blocks"] = _blocks(runs)
    records = []
    for k, part in runs.dropna(subset=["_k"]).groupby("_k"):
        per = {p: variant_stats(ctx, part[part["preset"] == p], p, f"{TABLE4_FAMILY}/{k}") for p in spec.presets}
        imp, base = per[spec.improved], per[spec.baseline]
        r = _ratio(imp, base)
        ci = stats.bootstrap_ratio_ci(imp.values, base.values, ctx.n_boot, ctx.rng(TABLE4_FAMILY, k))
        _, p = stats.mann_whitney(imp.values, base.values)
        records.append({"perturbation": int(k), "blocks": part["_blocks"].iloc[0], "q_mean": base.summary.mean,
                        "dyna_q_mean": imp.summary.mean, "q_converged": f"{base.summary.converged}/{base.n}",
                        "dyna_q_converged": f"{imp.summary.converged}/{imp.n}", "ratio": r, "ci_lo": ci[0],
                        "ci_hi": ci[1], "p": p,
                        "direction": bool(math.isfinite(r) and r < 1 and p < 0.05),
                        "size": bool(ci[0] <= spec.paper_ratio <= ci[1])})
    frame = pd.DataFrame(records)
    md = [f"## {title}", ""]
    if frame.empty:
        md += [f"Experiment {TABLE4_FAMILY} has no runs with `{PERTURB_SEED}`.", ""]
        return Section(TABLE4_FAMILY, title, "\n".join(md), status="partial")
    rows = [[str(r.perturbation), esc(r.blocks), r.q_converged, fmt(r.q_mean), r.dyna_q_converged, fmt(r.dyna_q_mean),
             f"{fmt(r.ratio)}x", fmt_ci((r.ci_lo, r.ci_hi)), fmt_p(r.p), "yes" if r.direction else "no",
             "yes" if r.size else "no"] for r in frame.itertuples()]
    summary_rows = []
    for label, part in [("all", frame), *list(frame.groupby("blocks"))]:
        ratios = part["ratio"].dropna()
        q1, med, q3 = (np.percentile(ratios, [25, 50, 75]) if len(ratios) else (math.nan,) * 3)
        summary_rows.append([esc(label), str(len(part)), f"{fmt(med)}x", f"[{fmt(q1)}, {fmt(q3)}]",
                             f"{int(part['direction'].sum())}/{len(part)}", f"{int(part['size'].sum())}/{len(part)}"])
    md += [f"Experiment {TABLE4_FAMILY}: Table 4 (train on env1 to convergence, keep Q, train on the changed map; "
           f"{esc(spec.improved)} vs {esc(spec.baseline)}, episodes of phase 2) on {frame['perturbation'].nunique()} "
           "maps made from env1 by changing two cells at random (seeded; the start must still reach the goal and "
           "the optimal path must change: `map=env1_perturbed map.perturb.seed=K map.perturb.cells=2`). Our "
           "single env2 cannot carry a verdict; this family shows how much Table 4 depends on the guess.", "",
           table(["changes", "perturbations", "median ratio", "IQR", "direction reproduces (ratio < 1, p < 0.05)",
                  f"paper's {spec.paper_ratio:.2f}x inside the 95% CI"], summary_rows, ["l", "r", "r", "r", "r", "r"]),
           "",
           table(["K", "change", "q converged", "q mean", "dyna_q converged", "dyna_q mean", "ratio", "95% CI", "p",
                  "direction", "size"], rows, ["r", "l", "r", "r", "r", "r", "r", "r", "r", "l", "l"]), ""]
    figs = {"table4_family.png": robust_figures.ratio_family(frame, spec.paper_ratio,
                                                      f"Table 4 over {len(frame)} perturbations of env1: "
                                                      f"{spec.improved} / {spec.baseline}")}
    md += ["![Table 4 over a family of env2](figures/table4_family.png)", "",
           "Each point is one perturbation's ratio of means with its bootstrap 95% interval; the dashed line is the "
           f"paper's {spec.paper_ratio:.2f}x; colour: whether the change blocks env1's optimal route.", ""]
    ratios = frame["ratio"].dropna()
    headline = (f"Table 4 over {len(frame)} env2 made from env1 by changing two cells ({esc(spec.improved)} vs "
                f"{esc(spec.baseline)}): median ratio {fmt(float(ratios.median()) if len(ratios) else math.nan)}x "
                f"(paper {spec.paper_ratio:.2f}x); direction reproduces on {int(frame['direction'].sum())}/{len(frame)}, "
                f"the paper's size inside the 95% CI on {int(frame['size'].sum())}/{len(frame)}.")
    return Section(TABLE4_FAMILY, title, "\n".join(md), figures=figs, tables={"table4_family": frame},
                   headline=headline)


# --------------------------------------------------------------------------------------------------
# each switch's effect on two maps and under two criteria

EFFECT_CRITERIA = ("length", "identical")
"""Criteria the effects table compares (optimal is an oracle score, not a learning criterion)."""


def _effect_of(ctx: Context, v: VariantStats, ref: VariantStats, label: str) -> tuple[float, tuple[float, float]]:
    if not v.summary.converged or not ref.summary.converged:
        return math.nan, (math.nan, math.nan)
    ci = stats.bootstrap_diff_ci(v.values, ref.values, ctx.n_boot, ctx.rng("effects", label, v.preset, ref.preset))
    return v.summary.mean - ref.summary.mean, ci


def _sign(effect: float, ci: tuple[float, float]) -> int:
    """+1 / -1 when the 95% interval excludes 0 on that side, 0 when it covers 0 or is unknown."""
    if not math.isfinite(effect) or not all(math.isfinite(c) for c in ci):
        return 0
    return 1 if ci[0] > 0 else (-1 if ci[1] < 0 else 0)


def ablation_effects(ctx: Context, maps: Sequence[str]) -> Section:
    """Every ladder rung's and leave-one-out member's effect per map and criterion, with sign flips marked.

    A flip between maps (or criteria) is marked when the point estimates have opposite signs; it is
    *significant* when both 95% intervals exclude 0, on opposite sides.
    """
    from qpp.report.paper import ABLATION_LADDER, ABLATION_LOO, LADDER, LOO, LOO_FULL

    records = []
    for name, members, kind in ((ABLATION_LADDER, LADDER, "ladder (rung − parent)"),
                                (ABLATION_LOO, LOO, "leave-one-out (member − full)")):
        exp = ctx.experiment(name)
        for m in maps:
            for c in EFFECT_CRITERIA:
                runs = with_criterion(exp[exp["map"] == m], c)
                if runs.empty:
                    continue
                per = {r.preset: variant_stats(ctx, runs[runs["preset"] == r.preset], r.preset, f"effects/{m}/{c}")
                       for r in members if (runs["preset"] == r.preset).any()}
                for r in members:
                    ref_key = r.parent if name == ABLATION_LADDER else (LOO_FULL if r.preset != LOO_FULL else None)
                    if ref_key is None or r.preset not in per or ref_key not in per:
                        continue
                    effect, ci = _effect_of(ctx, per[r.preset], per[ref_key], f"{name}/{m}/{c}")
                    records.append({"ablation": kind, "member": r.preset, "label": r.label, "map": m, "criterion": c,
                                    "effect": effect, "ci_lo": ci[0], "ci_hi": ci[1],
                                    "converged": f"{per[r.preset].summary.converged}/{per[r.preset].n}",
                                    "sign": _sign(effect, ci)})
    frame = pd.DataFrame(records)
    title = "Each switch's effect on every map and criterion"
    md = [f"### {title}", ""]
    if frame.empty:
        md += ["No ablation member has converged runs on both sides of a comparison.", ""]
        return Section("effects", title, "\n".join(md), status="partial")
    cols = [(m, c) for m in maps for c in EFFECT_CRITERIA if ((frame["map"] == m) & (frame["criterion"] == c)).any()]
    rows = []
    for (kind, label), part in frame.groupby(["ablation", "label"], sort=False):
        cells, signs, points = [], {}, {}
        for m, c in cols:
            hit = part[(part["map"] == m) & (part["criterion"] == c)]
            if hit.empty:
                cells.append("–")
                continue
            r = hit.iloc[0]
            signs[(m, c)] = r["sign"]
            points[(m, c)] = r["effect"]
            cells.append(f"{fmt(r['effect'])} {fmt_ci((r['ci_lo'], r['ci_hi']))}" if math.isfinite(r["effect"])
                         else "–")
        flips = []
        for axis, pairs in (("maps", [((m1, c), (m2, c)) for c in EFFECT_CRITERIA for i, m1 in enumerate(maps)
                                      for m2 in maps[i + 1:]]),
                            ("criteria", [((m, c1), (m, c2)) for m in maps for i, c1 in enumerate(EFFECT_CRITERIA)
                                          for c2 in EFFECT_CRITERIA[i + 1:]])):
            for a, b in pairs:
                if a in points and b in points and math.isfinite(points[a]) and math.isfinite(points[b]) \
                        and points[a] * points[b] < 0:
                    strong = signs.get(a, 0) * signs.get(b, 0) < 0
                    flips.append(f"{'**significant** ' if strong else ''}flip between {axis} "
                                 f"({esc(a[0] if axis == 'maps' else a[1])} vs {esc(b[0] if axis == 'maps' else b[1])})")
        rows.append([esc(kind), esc(label), *cells, "; ".join(dict.fromkeys(flips)) or "–"])
    header = ["ablation", "member", *[f"{esc(m)}, {c}" for m, c in cols], "sign flips"]
    md += ["Δ mean episodes to convergence with its bootstrap 95% interval, per map and criterion (negative: the "
           "switch saves episodes in the ladder; positive: removing it costs episodes in leave-one-out). A flip: "
           "the point estimates have opposite signs; **significant**: both intervals exclude 0 on opposite sides.",
           "", table(header, rows, ["l", "l", *["r"] * len(cols), "l"]), ""]
    n_sig = sum("significant" in r[-1] for r in rows)
    md += [f"{sum(r[-1] != '–' for r in rows)} of {len(rows)} members change sign between maps or criteria; "
           f"{n_sig} of them significantly.", ""]
    figs = {"ablation_effects.png": robust_figures.effects(frame, "Switch effects per map and criterion")}
    md += ["![Switch effects per map and criterion](figures/ablation_effects.png)", ""]
    return Section("effects", title, "\n".join(md), figures=figs, tables={"ablation_effects": frame})


# --------------------------------------------------------------------------------------------------
# where the paper's design breaks: the optimum of Eq. 9-10 on every map of the Moving AI and scaling studies

BREAK_EXPERIMENTS = ("movingai", "scaling")
BREAK_PRESET = "sspfq"


def _unflatten(row: pd.Series, prefix: str) -> dict:
    """The params of `row` under `prefix` ('map.', 'algorithm.') as a nested dict of YAML-parsed values."""
    import yaml

    out: dict = {}
    for col, value in row.items():
        if not isinstance(col, str) or not col.startswith("params." + prefix) or value is None:
            continue
        if isinstance(value, float) and math.isnan(value):
            continue
        keys = col[len("params." + prefix):].split(".")
        text = str(value)
        try:
            parsed = None if text == "null" else yaml.safe_load(text)
        except yaml.YAMLError:
            parsed = text
        node = out
        for k in keys[:-1]:
            if node.get(k) in (None, {}):  # a null parent (map.random: null) beside its own keys
                node[k] = {}
            node = node[k]
            if not isinstance(node, dict):  # metadata under a set value (map.scen.index beside map.scen: FILE)
                break
        if not isinstance(node, dict):
            continue
        if isinstance(node.get(keys[-1]), dict) and parsed in (None, {}):
            continue  # the parent's null or {} param never hides the keys under it
        node[keys[-1]] = parsed
    return out


def eq910_optimum(row: pd.Series) -> tuple[bool | None, str]:
    """Does the optimal policy of the run's reward and discount reach the goal? (None, why) when unknown.

    The map and the algorithm are rebuilt from the run's params (`qpp.maps.load_map`, `qpp.env.build_env`),
    solved by value iteration (`qpp.mdp.value_iteration`) and followed from the start.
    """
    from qpp.config import algorithm_config
    from qpp.env import build_env
    from qpp.maps import load_map
    from qpp.mdp import policy_path, value_iteration

    map_cfg = _unflatten(row, "map.")
    if str(map_cfg.get("layout") or "").startswith("sha256:"):
        return None, "layout not in the params"
    try:
        grid = load_map(map_cfg)
        algo = algorithm_config(_unflatten(row, "algorithm."))
        tables = build_env(grid, algo)
        _, reached = policy_path(tables, value_iteration(tables).policy)
    except Exception as e:  # noqa: BLE001 - an old run's params may no longer build: say so, never crash
        return None, f"{type(e).__name__}: {str(e).splitlines()[0][:80]}"
    return bool(reached), ""


def design_breaks_section(ctx: Context) -> Section:
    """Per map of the Moving AI and scaling experiments: does Eq. 9-10's optimum reach the goal; did sspfq converge?"""
    from qpp.report.load import IDENTITY_PARAMS

    title = "Where the paper's design breaks"
    gate = ctx.gate("design_breaks", title, list(BREAK_EXPERIMENTS))
    if gate is not None:
        return gate
    runs = ctx.used[ctx.used["experiment"].isin(BREAK_EXPERIMENTS) & (ctx.used["preset"] == BREAK_PRESET)].copy()
    ident = ["experiment", "map"] + [f"params.{p}" for p in IDENTITY_PARAMS if f"params.{p}" in runs.columns]
    records = []
    for key, part in runs.groupby(ident, dropna=False, sort=True):
        reached, why = eq910_optimum(part.iloc[0])
        conv = int((part["outcome"] == "converged").sum())
        labels = dict(zip(ident, key if isinstance(key, tuple) else (key,)))
        where = ", ".join(f"{k.split('.', 1)[1].removeprefix('map.')}={v}" for k, v in labels.items()
                          if k.startswith("params.") and v is not None and str(v) not in ("null", "nan", "None"))
        records.append({"experiment": labels["experiment"], "map": labels["map"], "where": where,
                        "optimum_reaches_goal": reached, "why_unknown": why, "runs": len(part), "converged": conv})
    frame = pd.DataFrame(records)
    md = [f"## {title}", ""]
    if frame.empty:
        md += [f"No {BREAK_PRESET} runs in {', '.join(BREAK_EXPERIMENTS)}.", ""]
        return Section("design_breaks", title, "\n".join(md), status="partial")
    rows = [[esc(r.experiment), esc(r.map), esc(r.where),
             ("yes" if r.optimum_reaches_goal else "**no**") if r.optimum_reaches_goal is not None
             else f"unknown ({esc(r.why_unknown)})", f"{r.converged}/{r.runs}"] for r in frame.itertuples()]
    known = frame[frame["optimum_reaches_goal"].notna()]
    broken = known[known["optimum_reaches_goal"] == False]  # noqa: E712 - a column of objects
    fine = known[known["optimum_reaches_goal"] == True]  # noqa: E712
    md += [f"For every map (and scenario) of the experiments {', '.join(BREAK_EXPERIMENTS)} on which {BREAK_PRESET} "
           "ran, the MDP that Eq. 9-10 define (the run's own reward and discount, rebuilt from its params) is solved "
           "exactly by value iteration (`qpp.mdp.value_iteration`), and its optimal policy is followed from the "
           "start (lowest action index on ties, stopped at a revisit): does the *optimum* reach the goal? Beside it, "
           f"how many {BREAK_PRESET} runs converged there. `python -m qpp.maps solve MAP --algorithm sspfq` answers "
           "the same for one map.", "",
           table(["experiment", "map", "scenario / size", "Eq. 9-10 optimum reaches the goal",
                  f"{BREAK_PRESET} converged"], rows, ["l", "l", "l", "l", "r"]), ""]
    if len(known):
        conv_broken = int(broken["converged"].sum()), int(broken["runs"].sum())
        conv_fine = int(fine["converged"].sum()), int(fine["runs"].sum())
        md += [f"**Verdict:** on {len(broken)} of {len(known)} maps the optimal policy of Eq. 9-10 does not reach the "
               f"goal; there {BREAK_PRESET} converged in {conv_broken[0]} of {conv_broken[1]} runs, against "
               f"{conv_fine[0]} of {conv_fine[1]} on the maps where the optimum does reach it. Where the optimum "
               "misses the goal no exploration schedule can fix the learner: the reward and discount ask for a "
               "policy that stays away from the goal (d ignores walls, and gamma is 0 beyond C_gamma / k_gamma = "
               "29.4 cells).", ""]
    return Section("design_breaks", title, "\n".join(md), tables={"design_breaks": frame})
