"""Section "Tuning studies": the experiments of ``python -m pipelines.tune`` (one MLflow run per Optuna trial, tag
``qpp.tune.protocol``), which are not training runs: a trial's metrics are its objective (the mean episodes to
convergence over the trial's seeds, a censored run at a penalty; `qpp.tune.protocol`), its converged and total seed
counts and its costs. The report neither compares them as variants nor puts them in the headline; this section
says, per study, how many trials ran, the objective of the preset's own values (trial 0) and of the best trial, and
where the chosen values went (``tuned_<preset>``, run by experiment ``tuned``).
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from qpp.report.context import Context, Section
from qpp.report.md import esc, fmt, table
from qpp.tracking import schema

__all__ = ["TITLE", "tuning_experiments", "tuning_section"]

TITLE = "Tuning studies"

_TRIAL0 = "-trial00"
"""The end of the run name of a study's trial 0: the preset's own values."""


def tuning_experiments(runs: pd.DataFrame) -> list[str]:
    """The experiments of `runs` every run of which is a tuning trial (tag ``qpp.tune.protocol``), sorted."""
    col = f"tags.{schema.TUNE_PROTOCOL}"
    if runs.empty or col not in runs.columns:
        return []
    trial = runs[col].notna() & (runs[col].astype(str) != "")
    every = trial.groupby(runs["experiment"]).all()
    return sorted(str(e) for e in every[every].index)


def tuning_section(ctx: Context, names: Sequence[str]) -> Section:
    """One row per tuning study of `names`: preset, map, trials, trial 0's and the best trial's objective."""
    rows, frame = [], []
    for name in names:
        part = ctx.runs[(ctx.runs["experiment"] == name) & (ctx.runs["status"] == "FINISHED")]
        col = f"metrics.{schema.TUNE_OBJECTIVE}"
        objective = pd.to_numeric(part[col], errors="coerce") if col in part else pd.Series(float("nan"), index=part.index)
        run_names = part.get(f"tags.{schema.RUN_NAME}", pd.Series("", index=part.index)).astype(str)
        own = objective[run_names.str.endswith(_TRIAL0)]
        best = objective.min() if objective.notna().any() else float("nan")
        preset = ", ".join(sorted(set(part["preset"].astype(str))))
        frame.append({"study": name, "preset": preset, "trials": len(part),
                      "objective_own": own.iloc[0] if len(own) else float("nan"), "objective_best": best})
        rows.append([esc(name), esc(preset), esc(", ".join(sorted(set(part["map"].astype(str))))), str(len(part)),
                     fmt(own.iloc[0]) if len(own) else "–", fmt(best),
                     esc(f"conf/algorithm/tuned_{preset}.yaml") if "," not in preset else "–"])
    md = [f"## {TITLE}", "",
          "Experiments of `python -m pipelines.tune`: one run per Optuna trial, whose objective is the mean episodes "
          "to convergence over the trial's seeds (a censored run counts twice its episode cap; lower is better). "
          "They are tuning trials, not training runs, so no other section compares them. The best trial's values "
          "are the preset `tuned_<preset>`; the section \"Tuned baselines\" runs them on fresh seeds.", "",
          table(["study", "preset", "map", "trials", "objective, the preset's own values", "best objective",
                 "tuned preset"], rows, ["l", "l", "l", "r", "r", "r", "l"]), ""]
    return Section("tuning", TITLE, "\n".join(md), tables={"tuning": pd.DataFrame(frame)})
