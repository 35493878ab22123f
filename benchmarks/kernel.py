"""Kernel throughput: baseline Q-learning steps per second, numba kernel vs the pure-Python loop, side by side.

    python benchmarks/kernel.py [--episodes 300] [--repeats 3]

Both run the same algorithm on env1 with the same seed (they are bit-identical, see tests/test_learn.py);
the ratio is measured in one process, so machine noise affects both alike.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

from omegaconf import OmegaConf

from qpp.config import algorithm_config
from qpp.env import build_env
from qpp.learn import train, warmup
from qpp.learn.reference import q_learning_python
from qpp.maps import load_map

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    grid = load_map(OmegaConf.load(ROOT / "conf" / "map" / "env1.yaml"))
    algo = algorithm_config()
    tables = build_env(grid, algo)
    max_steps = 10 * grid.n_free
    warmup()
    best_kernel = best_python = 0.0
    for r in range(args.repeats):
        res = train(algo, grid, seed=r, train_cfg={"max_episodes": args.episodes, "max_steps": max_steps},
                    convergence_cfg={"stop": False}, tables=tables)
        best_kernel = max(best_kernel, res.env_steps / res.train_seconds)
        t0 = time.perf_counter()
        _, steps = q_learning_python(tables, seed=r, episodes=args.episodes, max_steps=max_steps, alpha=0.3)
        best_python = max(best_python, sum(steps) / (time.perf_counter() - t0))
    print(f"machine: {platform.processor() or platform.machine()}, python {platform.python_version()}")
    print(f"env1, baseline q, {args.episodes} episodes x {args.repeats} seeds (best of each)")
    print(f"numba kernel (whole loop incl. per-episode Python): {best_kernel / 1e6:8.2f} M steps/s")
    print(f"pure-Python loop:                                   {best_python / 1e6:8.2f} M steps/s")
    print(f"ratio kernel / python: {best_kernel / best_python:.1f}x (target >= 20x)")


if __name__ == "__main__":
    main()
