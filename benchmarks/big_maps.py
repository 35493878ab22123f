"""Runs at benchmark size: each preset of the scaling experiment on one map of side 256 (by default), each run in
a process of its own, with the experiment's limits (conf/experiment/scaling.yaml: the episode cap and step budget
that grow with the map, the update budget and prioritized sweeping's theta). Prints, per preset: how the run
ended, its episodes, environment steps, all Q updates, train seconds, updates per second and the process's peak
resident memory (``os.wait4``'s ru_maxrss: the whole process, imports and numba included), against the 2 GB bound
of docs/benchmarks.md.

    python benchmarks/big_maps.py [--size 256] [--kind random|maze|rooms] [--seed 0] [--jobs 1]
                                  [--presets q,dynaq_classic,...] [-- extra overrides, e.g. train.max_total_updates=1e8]

``--jobs 2`` runs two presets at a time (peak memory is per process either way; seconds then share the cores).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRESETS = "q,sspfq,dyna_sspfq,dynaq_classic,prioritized_sweeping"
LIMIT_GB = 2.0
"""The memory bound a run at benchmark size must stay under."""

CHILD = r"""
import json, sys, time
from hydra import compose, initialize_config_dir
from qpp.config import register_configs
from qpp.learn import train, warmup
from qpp.maps import load_map
register_configs()
with initialize_config_dir(config_dir=sys.argv[1], version_base="1.3"):
    cfg = compose("config", overrides=json.loads(sys.argv[2]))
warmup()
grid = load_map(cfg.map)
res = train(cfg.algorithm, grid, seed=int(cfg.seed), train_cfg=cfg.train, convergence_cfg=cfg.convergence)
summary = res.summary()
print(json.dumps({"free_cells": grid.n_free, "converged": res.converged, "e_star": res.episodes_to_convergence,
                  "episodes": res.n_episodes, "env_steps": res.env_steps,
                  "updates": res.q_updates + res.planning_updates, "seconds": res.train_seconds,
                  "episode_cap": summary.get("episode_cap"), "step_budget": summary.get("step_budget"),
                  "update_budget": cfg.train.max_total_updates}))
"""


def overrides_for(preset: str, args: argparse.Namespace) -> list[str]:
    """The experiment scaling's config for `preset` on the benchmark's map (its limits and theta, no sweep)."""
    if args.kind == "random":
        where = ["map=random", f"map.random.size={args.size}"]
    else:
        where = [f"map={'gen_maze2' if args.kind == 'maze' else 'gen_rooms'}", f"map.size={args.size}", "map.pair=2"]
    return ["experiment=scaling", f"algorithm={preset}", *where, f"seed={args.seed}", "hydra/sweeper=basic",
            *args.overrides]


def start(preset: str, args: argparse.Namespace) -> subprocess.Popen:
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"}
    return subprocess.Popen([sys.executable, "-c", CHILD, str(ROOT / "conf"), json.dumps(overrides_for(preset, args))],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT, env=env)


def finish(proc: subprocess.Popen) -> tuple[dict | None, float, str]:
    """(the child's figures or None, its peak RSS in GB, its stderr's last line)."""
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    out, err = proc.stdout.read(), proc.stderr.read()
    rss_gb = usage.ru_maxrss / 1024 ** 2  # ru_maxrss is in KiB on Linux
    if proc.returncode != 0:
        return None, rss_gb, (err.strip().splitlines() or ["(no output)"])[-1]
    return json.loads(out.strip().splitlines()[-1]), rss_gb, ""


def row(preset: str, figures: dict | None, rss_gb: float, wall: float, error: str) -> str:
    if figures is None:
        return f"{preset:22s} failed: {error}"
    if figures["converged"]:
        ended = f"converged at {figures['e_star']}"
    elif figures["update_budget"] and figures["updates"] >= figures["update_budget"]:
        ended = "censored: update budget"
    elif figures["step_budget"] and figures["env_steps"] >= figures["step_budget"]:
        ended = "censored: step budget"
    else:
        ended = "censored: episode cap"
    rate = figures["updates"] / figures["seconds"] / 1e6 if figures["seconds"] > 0 else float("nan")
    over = " OVER" if rss_gb > LIMIT_GB else ""
    return (f"{preset:22s} {ended:28s} {figures['episodes']:>9d} {figures['env_steps']:>13,d} "
            f"{figures['updates']:>14,d} {figures['seconds']:>9.1f} {rate:>9.1f} {rss_gb:>8.2f}{over} {wall:>7.0f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=256)
    parser.add_argument("--kind", choices=("random", "maze", "rooms"), default="random")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--presets", default=PRESETS)
    parser.add_argument("overrides", nargs="*", help="extra Hydra overrides for every run (after --)")
    args = parser.parse_args()
    presets = [p for p in args.presets.split(",") if p]
    print(f"{args.kind} map, side {args.size}, seed {args.seed}; experiment=scaling's limits; {args.jobs} at a time"
          + (f"; overrides {' '.join(args.overrides)}" if args.overrides else ""))
    print(f"{'preset':22s} {'ended':28s} {'episodes':>9s} {'env steps':>13s} {'Q updates (all)':>14s} "
          f"{'train s':>9s} {'M upd/s':>9s} {'peak GB':>8s} {'wall s':>7s}")
    pending, running, worst = list(presets), {}, 0.0
    while pending or running:
        while pending and len(running) < max(1, args.jobs):
            preset = pending.pop(0)
            running[preset] = (start(preset, args), time.perf_counter())
        preset = next(iter(running))
        proc, t0 = running.pop(preset)
        figures, rss_gb, error = finish(proc)
        worst = max(worst, rss_gb)
        print(row(preset, figures, rss_gb, time.perf_counter() - t0, error), flush=True)
    print(f"largest peak: {worst:.2f} GB ({'within' if worst <= LIMIT_GB else 'OVER'} the {LIMIT_GB:g} GB bound)")
    return 0 if worst <= LIMIT_GB else 1


if __name__ == "__main__":
    sys.exit(main())
