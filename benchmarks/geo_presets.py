"""Choosing the settings of the map-aware presets by measurement on env1 and the three packaged Moving AI
maps only: each candidate's runs, converged share, mean episodes to convergence and optimal-path share per map.

    python benchmarks/geo_presets.py [--seeds 3] [--scenarios 5] [--jobs 2] [--candidates NAME,...]

env1 with 4 moves, and empty-8-8, maze-32-32-2 and room-32-32-4 with 4 and 8 moves over the first `--scenarios`
lines of the `movingai` experiment's scenario sample (map.scen_sample), `--seeds` seeds each; runs capped at
train.max_total_steps (2 M, as `movingai`). The episodes column is the mean over converged runs (the configured
convergence criterion); "optimal" counts converged runs whose final greedy path is optimal.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed

ROOT = Path(__file__).resolve().parents[1]

GEO_RP = ["algorithm.distance_reward.metric=geodesic", "algorithm.apf.metric=geodesic"]
INV = ["algorithm.epsilon.schedule=inverse"]
SUCC = ["algorithm.apf.per=successor"]
HALF = ["algorithm.epsilon.initial=0.5"]
CANDIDATES = {
    # name: (base preset, overrides)
    "sspfq": ("sspfq", []),
    "sspfq+geoR": ("sspfq", GEO_RP[:1]),
    "sspfq+geoRP": ("sspfq", GEO_RP),
    "sspfq+geoRP+inv": ("sspfq", GEO_RP + INV),
    "sspfq+geoRP+inv+succ": ("sspfq", GEO_RP + INV + SUCC),
    "sspfq+geoRP+inv+succ+e.5": ("sspfq", GEO_RP + INV + SUCC + HALF),
    "sspfq_geo": ("sspfq_geo", []),
    "dyna_sspfq": ("dyna_sspfq", []),
    "dyna+geoRP": ("dyna_sspfq", GEO_RP),
    "dyna+geoRP+inv": ("dyna_sspfq", GEO_RP + INV),
    "dyna+geoRP+inv+succ": ("dyna_sspfq", GEO_RP + INV + SUCC),
    "dyna+geoRP+inv+succ+e.5": ("dyna_sspfq", GEO_RP + INV + SUCC + HALF),
    "dyna_sspfq_geo": ("dyna_sspfq_geo", []),
}
"""Candidate settings; the presets' YAMLs say which of these rows chose them."""

MOVINGAI = ("empty-8-8", "maze-32-32-2", "room-32-32-4")
BUDGET = 2_000_000


def problems(scenarios: int, moves=(4, 8)) -> list[tuple[str, list[str]]]:
    """(label, map overrides) of env1 and the Moving AI maps' sampled scenarios."""
    out = [("env1", ["map=env1"])]
    for name in MOVINGAI:
        for m in moves:
            for k in range(scenarios):
                out.append((f"{name}/{m}", [f"map={name}", "map.scen_index=null", f"map.scen_sample={k}",
                                            f"map.moves={m}"]))
    return out


def compose(overrides: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from qpp.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return hydra_compose("config", overrides=overrides)


def one_run(preset: str, extra: list[str], map_overrides: list[str], seed: int, budget: int = BUDGET) -> dict:
    """Train one run and return its summary (converged, episodes, optimal, env steps, seconds)."""
    from qpp.learn import train, warmup
    from qpp.maps import load_map

    warmup()
    cfg = compose([f"algorithm={preset}", *map_overrides, *extra, f"train.max_total_steps={budget}"])
    grid = load_map(cfg.map)
    r = train(cfg.algorithm, grid, seed=seed, train_cfg=cfg.train, convergence_cfg=cfg.convergence)
    return {"converged": r.converged, "episodes": r.episodes_to_convergence, "optimal": r.converged and r.path_optimal,
            "env_steps": r.env_steps, "seconds": r.train_seconds, "free_cells": grid.n_free}


def summarise(rows: list[dict]) -> tuple[int, int, float, int]:
    """(runs, converged, mean episodes of converged runs, converged runs on an optimal path)."""
    conv = [r for r in rows if r["converged"]]
    eps = float(np.mean([r["episodes"] for r in conv])) if conv else float("nan")
    return len(rows), len(conv), eps, sum(r["optimal"] for r in conv)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--env1-seeds", type=int, default=10)
    parser.add_argument("--scenarios", type=int, default=5)
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--candidates", default=",".join(CANDIDATES))
    args = parser.parse_args()
    names = args.candidates.split(",")
    probs = problems(args.scenarios)
    jobs = []
    for name in names:
        preset, extra = CANDIDATES[name]
        for label, mo in probs:
            for seed in range(args.env1_seeds if label == "env1" else args.seeds):
                jobs.append((name, label, preset, extra, mo, seed))
    t0 = time.perf_counter()
    out = Parallel(n_jobs=args.jobs)(delayed(one_run)(p, e, mo, s) for _, _, p, e, mo, s in jobs)
    wall = time.perf_counter() - t0
    print(f"machine: {platform.machine()}, python {platform.python_version()}; {len(jobs)} runs in {wall:.0f} s "
          f"({args.jobs} workers); env1 {args.env1_seeds} seeds, Moving AI {args.scenarios} scenarios x "
          f"{args.seeds} seeds, cap {BUDGET} env steps")
    labels = ["env1"] + [f"{m}/{k}" for m in MOVINGAI for k in (4, 8)]
    print(f"{'candidate':18s} " + " ".join(f"{lab:>22s}" for lab in labels))
    print(f"{'':18s} " + " ".join(f"{'conv/runs eps opt':>22s}" for _ in labels))
    for name in names:
        cells = []
        for lab in labels:
            rows = [r for (n, l_, *_), r in zip(jobs, out) if n == name and l_ == lab]
            runs, conv, eps, opt = summarise(rows)
            cells.append(f"{conv:>3d}/{runs:<3d} {eps:7.1f} {opt:>3d}")
        print(f"{name:18s} " + " ".join(f"{c:>22s}" for c in cells))


if __name__ == "__main__":
    main()
