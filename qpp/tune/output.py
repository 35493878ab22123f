"""A tuning's output: the preset ``tuned_<preset>`` (conf/algorithm/tuned_<preset>.yaml), the best trial's values as
a delta on the preset, with a header that names the command that wrote it and the protocol that chose them.

The file is committed; ``make study-full`` runs the tuning again (it resumes from the store, so an unchanged
protocol writes the same bytes) before the experiment ``tuned`` evaluates it on fresh seeds.
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Any

from qpp.tune.protocol import Protocol
from qpp.tune.study import Trial

__all__ = ["best_trial", "preset_text", "write_preset"]


def best_trial(trials: list[Trial]) -> Trial:
    """The trial of the lowest objective (the lowest number among equals)."""
    return min(trials, key=lambda t: (t.objective, t.number))


def _value(v: Any) -> str:
    return repr(v) if isinstance(v, float) else str(v)


def preset_text(protocol: Protocol, trials: list[Trial], max_episodes: int) -> str:
    """The YAML of ``tuned_<preset>`` from the protocol's trials (trial 0 holds the preset's own values)."""
    best, own = best_trial(trials), next(t for t in trials if t.number == 0)
    seeds = protocol.seeds
    seed_text = f"{seeds[0]}..{seeds[-1]}" if list(seeds) == list(range(seeds[0], seeds[-1] + 1)) else \
        ",".join(map(str, seeds))
    header = (f"Tuned {protocol.preset}: written by `python -m pipelines.tune --presets {protocol.preset}` (make "
              "study-full runs it; running it again resumes from the store and writes this file again). Do not edit: "
              f"tune again. Protocol (docs/fair-comparisons.md, digest {protocol.digest()}): Optuna TPE, sampler "
              f"seed {protocol.sampler_seed}, {protocol.trials} trials (trial 0: the preset's own values), each "
              f"{len(seeds)} runs on {protocol.map} (seeds {seed_text}, disjoint from the evaluation seeds 0..49), at "
              f"most {protocol.budget} environment steps a run; objective: mean episodes to convergence, a censored "
              f"run counted as {protocol.penalty:g} x {max_episodes} = {protocol.penalty * max_episodes:g}. Best: "
              f"trial {best.number}, objective {best.objective:.4g} (the preset's own values: {own.objective:.4g}); "
              f"MLflow experiment {protocol.experiment}.")
    lines = [f"# {protocol.preset} tuned: the best of {protocol.trials} Optuna trials on {protocol.map} "
             "(docs/fair-comparisons.md).", *(f"# {line}" for line in textwrap.wrap(header, 114))]
    lines += ["defaults:", f"  - {protocol.preset}", "  - _self_", f"name: tuned_{protocol.preset}"]
    nested: dict[str, dict[str, Any]] = {}
    for key in sorted(best.values):
        head, _, rest = key.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = best.values[key]
        else:
            lines.append(f"{key}: {_value(best.values[key])}")
    for head in sorted(nested):
        lines.append(f"{head}:")
        lines += [f"  {k}: {_value(v)}" for k, v in sorted(nested[head].items())]
    return "\n".join(lines) + "\n"


def write_preset(folder: Path, protocol: Protocol, trials: list[Trial], max_episodes: int) -> Path:
    """Write ``tuned_<preset>.yaml`` into `folder` (atomically: a temporary file renamed); its path."""
    path = Path(folder) / f"tuned_{protocol.preset}.yaml"
    tmp = path.with_suffix(".yaml.tmp")
    tmp.write_text(preset_text(protocol, trials, max_episodes))
    tmp.replace(path)
    return path
