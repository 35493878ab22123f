"""The map-aware presets' targets, measured: prints each target's value and whether it is met or missed.

    python benchmarks/beyond.py [--jobs 2] [--env1-seeds 50] [--scenarios 5] [--seeds 2] [--random-seeds 3]

1. env1: dyna_sspfq_geo needs >= 10x fewer episodes to convergence than q (means, `--env1-seeds` seeds, the
   configured convergence criterion), with >= 95% of its runs on an optimal path.
2. Moving AI, 4 and 8 moves, the first `--scenarios` lines of the `movingai` scenario sample x `--seeds` seeds:
   the _geo presets converge on every (map, scenario, moves, seed) where any preset converges, on optimal paths
   in >= 95% of their runs.
3. Random maps 32 x 32 and 64 x 64 (conf/map/random.yaml, map seeds 0..`--random-seeds`-1, one run seed each):
   the _geo presets converge on every map and seed; log-log slopes of episodes and environment steps against
   free cells (16, 32 and 64) beside the classical baselines.
Runs are capped at train.max_total_steps (Moving AI 2 M, random maps 5 M) and run on joblib workers, one job
per preset and problem (its seeds in one process).
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np
from joblib import Parallel, delayed

ROOT = Path(__file__).resolve().parents[1]
GEO = ("sspfq_geo", "dyna_sspfq_geo")
OTHERS = ("q", "sspfq", "dyna_sspfq", "dynaq_classic", "prioritized_sweeping", "watkins_q_lambda")
MOVINGAI = ("empty-8-8", "maze-32-32-2", "room-32-32-4")


def compose(overrides: list[str]):
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    from qpp.config import register_configs

    register_configs()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return hydra_compose("config", overrides=overrides)


def run_seeds(preset: str, map_overrides: list[str], seeds: list[int], budget: int) -> list[dict]:
    """Train `preset` on one problem for each seed; per run: converged, episodes, optimal, env steps, free cells."""
    from qpp.learn import train, warmup
    from qpp.maps import load_map

    warmup()
    cfg = compose([f"algorithm={preset}", *map_overrides, f"train.max_total_steps={budget}"])
    grid = load_map(cfg.map)
    out = []
    for seed in seeds:
        r = train(cfg.algorithm, grid, seed=seed, train_cfg=cfg.train, convergence_cfg=cfg.convergence)
        out.append({"seed": seed, "converged": r.converged, "episodes": r.episodes_to_convergence,
                    "optimal": bool(r.converged and r.path_optimal), "env_steps": r.env_steps,
                    "free_cells": grid.n_free})
    return out


def verdict(ok: bool) -> str:
    return "MET" if ok else "MISSED"


def loglog(x: list[float], y: list[float]) -> float:
    """Least-squares slope of log10 y on log10 x (the report's fit, qpp.report.stats.loglog_slope)."""
    from qpp.report.stats import loglog_slope

    return loglog_slope(x, y)[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2)
    parser.add_argument("--env1-seeds", type=int, default=50)
    parser.add_argument("--scenarios", type=int, default=5)
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--random-seeds", type=int, default=3)
    args = parser.parse_args()
    presets = GEO + OTHERS
    jobs = [("env1", "q", ["map=env1"], list(range(args.env1_seeds)), 10**9),
            ("env1", "dyna_sspfq_geo", ["map=env1"], list(range(args.env1_seeds)), 10**9)]
    for name in MOVINGAI:
        for moves in (4, 8):
            for k in range(args.scenarios):
                mo = [f"map={name}", "map.scen_index=null", f"map.scen_sample={k}", f"map.moves={moves}"]
                for p in presets:
                    jobs.append((f"{name}/{moves}/{k}", p, mo, list(range(args.seeds)), 2_000_000))
    for size in (16, 32, 64):
        for ms in range(args.random_seeds):
            mo = ["map=random", f"map.random.size={size}", f"map.random.seed={ms}"]
            for p in GEO + ("q", "dynaq_classic", "prioritized_sweeping", "watkins_q_lambda"):
                jobs.append((f"random{size}/{ms}", p, mo, [0], 5_000_000))
    t0 = time.perf_counter()
    results = Parallel(n_jobs=args.jobs)(delayed(run_seeds)(p, mo, seeds, b) for _, p, mo, seeds, b in jobs)
    wall = time.perf_counter() - t0
    by = {(label, p): rows for (label, p, *_), rows in zip(jobs, results)}
    print(f"machine: {platform.machine()}, python {platform.python_version()}; {sum(len(r) for r in results)} runs "
          f"in {wall:.0f} s on {args.jobs} workers")

    # 1. env1
    q, geo = by[("env1", "q")], by[("env1", "dyna_sspfq_geo")]
    q_eps = [r["episodes"] for r in q if r["converged"]]
    g_eps = [r["episodes"] for r in geo if r["converged"]]
    ratio = np.mean(q_eps) / np.mean(g_eps) if q_eps and g_eps else float("nan")
    opt = sum(r["optimal"] for r in geo) / len(geo)
    print(f"\n1. env1 ({args.env1_seeds} seeds): q {np.mean(q_eps):.1f} episodes ({len(q_eps)}/{len(q)} converged), "
          f"dyna_sspfq_geo {np.mean(g_eps):.1f} ({len(g_eps)}/{len(geo)} converged): {ratio:.1f}x fewer "
          f"(target >= 10x): {verdict(ratio >= 10)}; optimal paths {opt:.0%} (target >= 95%): {verdict(opt >= 0.95)}")

    # 2. Moving AI
    print(f"\n2. Moving AI ({args.scenarios} sampled scenarios x {args.seeds} seeds, 4 and 8 moves): "
          "runs where any preset converged, and how many of them each _geo preset converged on")
    print(f"{'map/moves':18s} {'any':>5s} " + " ".join(f"{p:>22s}" for p in presets))
    totals = {p: [0, 0, 0, 0] for p in GEO}  # needed, met, runs, optimal
    for name in MOVINGAI:
        for moves in (4, 8):
            labels = [f"{name}/{moves}/{k}" for k in range(args.scenarios)]
            any_conv = 0
            counts = {p: [0, 0] for p in presets}  # converged, optimal
            for lab in labels:
                for i in range(args.seeds):
                    ok = {p: by[(lab, p)][i] for p in presets}
                    need = any(r["converged"] for r in ok.values())
                    any_conv += need
                    for p, r in ok.items():
                        counts[p][0] += r["converged"]
                        counts[p][1] += r["optimal"]
                    for p in GEO:
                        totals[p][0] += need
                        totals[p][1] += need and ok[p]["converged"]
                        totals[p][2] += 1
                        totals[p][3] += ok[p]["optimal"]
            n = len(labels) * args.seeds
            print(f"{name + '/' + str(moves):18s} {any_conv:>2d}/{n:<2d} " + " ".join(
                f"{f'{c}/{n} conv, {o} opt':>22s}" for c, o in (counts[p] for p in presets)))
    for p in GEO:
        need, met, runs, optimal = totals[p]
        share = optimal / runs if runs else float("nan")
        print(f"   {p}: converged on {met}/{need} runs where any preset converged: {verdict(met == need)}; "
              f"optimal paths in {optimal}/{runs} runs ({share:.0%}, target >= 95%): {verdict(share >= 0.95)}")

    # 3. random maps
    print(f"\n3. Random maps (map seeds 0-{args.random_seeds - 1}, run seed 0, 5 M step cap): converged, and log-log "
          "slopes over sizes 16, 32, 64 (converged runs)")
    rand_presets = GEO + ("q", "dynaq_classic", "prioritized_sweeping", "watkins_q_lambda")
    print(f"{'preset':22s} {'16':>6s} {'32':>6s} {'64':>6s} {'slope episodes':>15s} {'slope env steps':>16s}")
    for p in rand_presets:
        rows = {size: [r for ms in range(args.random_seeds) for r in by[(f"random{size}/{ms}", p)]]
                for size in (16, 32, 64)}
        conv = [r for size in rows for r in rows[size] if r["converged"]]
        cells = [f"{sum(r['converged'] for r in rows[s])}/{len(rows[s])}" for s in (16, 32, 64)]
        s_ep = loglog([r["free_cells"] for r in conv], [r["episodes"] for r in conv])
        s_st = loglog([r["free_cells"] for r in conv], [r["env_steps"] for r in conv])
        print(f"{p:22s} " + " ".join(f"{c:>6s}" for c in cells) + f" {s_ep:15.2f} {s_st:16.2f}")
    for p in GEO:
        every = all(r["converged"] for size in (32, 64) for ms in range(args.random_seeds)
                    for r in by[(f"random{size}/{ms}", p)])
        print(f"   {p}: converges on every 32 x 32 and 64 x 64 map: {verdict(every)}")


if __name__ == "__main__":
    main()
