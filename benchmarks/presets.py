"""Every preset on env1: train seconds per run and episodes to convergence (10 seeds), and how the
per-episode chain-update work grows with the share-set.

"episodes to convergence" is the configured criterion's mean e* (convergence.criterion, default length).
"run" is the mean number of episodes trained under docs/readings.md §2's stop rule (length and identical both converged);
"length only" is what a stop at length's convergence alone would have trained: e*_length + K - 1 (the runs
are the same up to there), or the episodes run when length never converged.

    python benchmarks/presets.py [--seeds 10] [--map env1]
"""

from __future__ import annotations

import argparse
import platform
from pathlib import Path

import numpy as np
from hydra import compose, initialize_config_dir

from qpp.config import register_configs
from qpp.learn import train, warmup
from qpp.maps import load_map

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ["q", "q_pathnum", "scbq", "sq", "ssq", "ssq_sub", "sspfq", "dyna_q", "dyna_sspfq",
           "dynaq_classic", "prioritized_sweeping", "watkins_q_lambda"]


def compose_preset(name: str, map_name: str):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("config", overrides=[f"algorithm={name}", f"map={map_name}"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--map", default="env1")
    args = parser.parse_args()
    register_configs()
    warmup()
    print(f"machine: {platform.machine()}, python {platform.python_version()}; map {args.map}, {args.seeds} seeds")
    print(f"{'preset':22s} {'train s/run':>11s} {'max s':>7s} {'episodes (mean)':>15s} {'converged':>9s} "
          f"{'Q updates/run':>14s} {'planning/run':>13s} {'run':>7s} {'length only':>11s}")
    grid = None
    ssq_result = None
    for name in PRESETS:
        cfg = compose_preset(name, args.map)
        grid = grid or load_map(cfg.map)
        runs = [train(cfg.algorithm, grid, seed=s, train_cfg=cfg.train, convergence_cfg=cfg.convergence)
                for s in range(args.seeds)]
        secs = np.array([r.train_seconds for r in runs])
        eps = [r.episodes_to_convergence for r in runs if r.converged]
        patience = int(cfg.convergence.patience)
        length_only = [r.n_episodes if r.e_star["length"] is None else r.e_star["length"] + patience - 1 for r in runs]
        print(f"{name:22s} {secs.mean():11.3f} {secs.max():7.3f} {np.mean(eps) if eps else float('nan'):15.1f} "
              f"{len(eps):>6d}/{len(runs):<2d} {np.mean([r.q_updates for r in runs]):14.0f} "
              f"{np.mean([r.planning_updates for r in runs]):13.0f} {np.mean([r.n_episodes for r in runs]):7.1f} "
              f"{np.mean(length_only):11.1f}")
        if name == "ssq":
            ssq_result = runs[0]
    if ssq_result is not None:
        e = ssq_result.episodes
        print("\nssq seed 0: chain-update work per episode against the share-set (every 5th episode)")
        print(f"{'episode':>7s} {'share-set chains':>16s} {'total chain length':>18s} {'Q updates':>10s}")
        for i in range(0, len(e["episode"]), 5):
            print(f"{int(e['episode'][i]):7d} {int(e['share_set_size'][i]):16d} {int(e['share_set_length'][i]):18d} "
                  f"{int(e['q_updates'][i]):10d}")
        grow = np.corrcoef(e["share_set_length"], e["q_updates"])[0, 1]
        print(f"correlation of Q updates per episode with total chain length: {grow:.3f} "
              "(the SQ update is linear in the share-set's total length)")


if __name__ == "__main__":
    main()
