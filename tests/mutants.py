"""`make mutants`: a curated list of semantic mutants of the formulas, each applied alone to the source, and
the fast tests that must kill it. Not collected by pytest (its name does not start with test_).

Each mutant is (file, exact old text, new text, one-line description), or is marked equivalent with the
reason. For each in turn the runner replaces the old text (it must occur exactly once: a mutant whose text
moved fails the whole run before anything is changed, so the list is kept in step with the code), clears
numba's compiled-kernel cache (for a mutant of the kernels' package), runs the test files that `TESTS` maps the source file to
(``pytest -x -q``, fast tests only) and then the golden records (`GOLDEN`, last: they say *that* a run changed,
not *what*), and restores the source. A mutant is killed when a test fails; one that only the golden records
fail is reported as ``golden``. The table lists every mutant, the test that killed it and the seconds it took,
then the kill rate over the non-equivalent mutants, with and without the golden records; the exit status is 0
only when every one was killed. ``--no-golden`` leaves the golden records out: a mutant only they catch then
survives.

The source is restored after every mutant, also on Ctrl-C, SIGTERM or SIGHUP (try/finally and signal
handlers; every write is atomic: a temporary file, then a rename). Before changing a file the runner
writes its original bytes to a journal (`JOURNAL` in the project root), so that even after a SIGKILL the
next run (or ``--restore``) puts the file back first. With ``--jobs N`` the mutants run N at a time, each
worker on its own throwaway copy of the project (tracked and untracked files, not ignored ones), so the
project itself is never changed.

    python tests/mutants.py                  # every mutant (make mutants)
    python tests/mutants.py --no-golden      # every mutant, its named tests only (make mutants NO_GOLDEN=1)
    python tests/mutants.py --list           # the list, nothing run
    python tests/mutants.py --jobs 2          # two at a time, on copies
    python tests/mutants.py --only R-gamma-clip B-order
    python tests/mutants.py --restore        # undo an interrupted run (SIGKILL), nothing else
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import json
import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
JOURNAL = ".mutants-journal.json"
"""Original bytes of the file under mutation, in the project root while a mutant is applied."""


@dataclass(frozen=True)
class Mutant:
    """One semantic change of one source file."""

    id: str
    file: str
    """Path relative to the project root."""
    old: str
    """Exact text to replace; it must occur exactly once in the file."""
    new: str
    what: str
    """One line: what the mutant breaks."""
    equivalent: str | None = None
    """Why the mutant cannot change any result (then it is listed, not run)."""


L = "qpp/learn/"
"""The learning package, where the numba kernels live."""
MUTANTS: list[Mutant] = [
    # ---- switch L, B (learning rate, backtracking) -------------------------------------------------------
    Mutant("L-exponent", L + "pieces/learning_rate.py", "lambda_a / episode ** 0.2", "lambda_a / episode ** 0.5",
           "Eq. 1: lambda_a / e^(1/2) instead of e^(1/5)"),
    Mutant("B-order", L + "pieces/backtracking.py", "for k in range(last - 1, -1, -1):", "for k in range(0, last):",
           "B: the sweep runs k = 0..t-1 instead of t-1..0 (once survived)"),
    Mutant("B-successor", L + "pieces/backtracking.py", "traj_s[k], traj_a[k], traj_s[k + 1]", "traj_s[k], traj_a[k], traj_s[k]",
           "B: bootstraps from s_k instead of its successor s_{k+1}"),
    # ---- core: action selection, the one-step update, the greedy path -----------------------------------
    Mutant("core-no-terminal", L + "core.py", "    if s2 == u.goal:\n        return r\n    if u.kind",
           "    if s2 < 0:\n        return r\n    if u.kind", "readings §3: bootstraps past the goal"),
    Mutant("core-explore-action", L + "core.py", "return min(int(u / eps * n_actions), n_actions - 1), 1",
           "return min(int(u * n_actions), n_actions - 1), 1",
           "epsilon-greedy: the exploring action is floor(u A), no longer uniform given u < eps"),
    Mutant("core-tie-break", L + "core.py", "k = min(int(u * count), count - 1)", "k = 0",
           "acting: ties among greedy actions go to the lowest index, not uniformly at random"),
    Mutant("core-greedy-tie", L + "core.py", "            if Q[s, a] > best:\n                best = Q[s, a]\n                best_a = a",
           "            if Q[s, a] >= best:\n                best = Q[s, a]\n                best_a = a",
           "greedy path (readings §2): ties go to the highest action index, not the lowest"),
    Mutant("core-update-sign", L + "core.py", "Q[s, a] += u.lr * (td_target(Q, u, s2, r) - Q[s, a])",
           "Q[s, a] += u.lr * (td_target(Q, u, s2, r) + Q[s, a])", "readings §3: the TD error adds Q(s, a)"),
    # ---- episode kernel ------------------------------------------------------------------------------------
    Mutant("T-every-entry", L + "pieces/subtargets.py", "if b.live[0] and b.table[s2] > 0.0 and not b.seen[s2]:",
           "if b.live[0] and b.table[s2] > 0.0:",
           "T: the sub-target bonus is paid on every entry, not the first of the episode (once survived)"),
    Mutant("episode-truncation-terminal", L + "episode.py", "    traj_s[t] = s\n    if p.backtracking.at_end:",
           "    traj_s[t] = s\n    if t == env.max_steps:\n        Q[s, :] = 0.0\n    if p.backtracking.at_end:",
           "readings §1: a truncated episode treats its last state as terminal (value 0)"),
    # ---- convergence (readings §2) ---------------------------------------------------------------------------
    Mutant("conv-miss-keeps-streak", L + "convergence.py",
           "        for c in range(3):\n            _advance(conv, c, False, episode, patience)\n        conv[PREV_N] = 0\n"
           "        return np.nan", "        return np.nan",
           "readings §2: a greedy path that misses the goal does not break the streaks (once survived)"),
    Mutant("conv-patience", L + "convergence.py", "conv[base + STREAK] >= patience:", "conv[base + STREAK] >= patience - 1:",
           "readings §2: K - 1 paths in a row count as convergence"),
    Mutant("conv-length-octile", L + "convergence.py",
           "same_length = had and conv[PREV_STRAIGHT] == straight and conv[PREV_DIAGONAL] == diagonal",
           "same_length = had and conv[PREV_STRAIGHT] + conv[PREV_DIAGONAL] == straight + diagonal",
           "readings §2 length: octile paths compared by their number of moves"),
    Mutant("conv-optimal-any", L + "convergence.py", "_advance(conv, OPTIMAL, abs(cost - optimal) <= OPTIMAL_TOL,",
           "_advance(conv, OPTIMAL, True,", "readings §2 optimal: any goal-reaching path counts as optimal"),
    Mutant("conv-stop-either", L + "convergence.py",
           "return conv[3 * LENGTH + E_STAR] >= 0 and conv[3 * IDENTICAL + E_STAR] >= 0",
           "return conv[3 * LENGTH + E_STAR] >= 0 or conv[3 * IDENTICAL + E_STAR] >= 0",
           "readings §2: training stops when either length or identical has converged"),
    # ---- switches C, S, T, P, PT, E, D and the baselines -----------------------------------------------
    Mutant("C-direction", L + "pieces/share_set.py", "q_update(Q, u, earlier, a, states[j - 1], obs_reward[earlier, a])",
           "q_update(Q, u, earlier, a, states[j + 1] if j + 1 < offsets[c + 1] else states[j - 1], obs_reward[earlier, a])",
           "C (3.2): each pair bootstraps from the state farther from the goal"),
    Mutant("S-joining", L + "pieces/share_set.py", "if chain[size - 1] == goal_start:", "if chain[0] == goal_start:",
           "E/S: start-goal chains counted by their goal end instead of their far end"),
    Mutant("S-unique", L + "pieces/share_set.py", "            if k >= 0:\n                continue", "            if k >= 0 and k < 0:\n                continue",
           "S (Algorithm 3.2): the share-set stores a chain it already holds again"),
    Mutant("T-value-th", L + "pieces/subtargets.py", "mask = (value >= cfg.value_th) & free",
           "mask = (value > cfg.value_th) & free", "T (Eq. 2): value_th is a strict threshold"),
    Mutant("T-bonus-exponent", L + "pieces/subtargets.py", "cfg.basic_reward / dist_goal[mask] ** 0.1",
           "cfg.basic_reward / dist_goal[mask] ** 0.5", "T (Eq. 3): basic_reward / d^(1/2)"),
    Mutant("PT-closer", L + "pieces/subtargets.py", "closer = d_sub[tables.next_state[states]] < d_sub[states][:, None]",
           "closer = d_sub[tables.next_state[states]] <= d_sub[states][:, None]", "PT (Eq. 6-7): a collision (not closer) also gets the field"),
    Mutant("P-sign", L + "pieces/potential_field.py", "return cfg.C_sc - attraction - rep", "return cfg.C_sc + attraction - rep",
           "P (Eq. 4, readings §4 P): attraction added as printed, the field rises away from the goal"),
    Mutant("P-repulsion-le", L + "pieces/potential_field.py", "near = (dist_obstacle <= cfg.d_0)", "near = (dist_obstacle < cfg.d_0)",
           "P (Eq. 5): rep only strictly inside d_0",
           equivalent="rep = p_r (1/d_o - 1/d_0) is 0 at d_o = d_0, so including that ring or not changes nothing"),
    Mutant("P-per-state", L + "pieces/potential_field.py", '    if cfg.per == "successor":', '    if cfg.per == "state":',
           "P: per state and per successor swapped"),
    Mutant("E-raise", L + "pieces/pathnum.py", "eps += cfg.step_renew * (cfg.n_min - n_paths)", "eps += cfg.step_renew * (cfg.n_max - n_paths)",
           "E (Eq. 8): the raise scales with n_max - n"),
    Mutant("E-lower-sign", L + "pieces/pathnum.py", "eps -= cfg.step_renew * episode / cfg.f_e", "eps += cfg.step_renew * episode / cfg.f_e",
           "E (Eq. 8): epsilon raised, as printed, instead of lowered at n >= n_max"),
    Mutant("E-mid-inverse", L + "pieces/pathnum.py", "eps = cfg.initial / (episode + 1)", "eps = cfg.initial / episode",
           "readings §8 epsilon.mid inverse: the band takes this episode's 1/e, not the next one's"),
    Mutant("E-count-episodes", L + "pieces/share_set.py", "self.contributing += self.store.n_joining > joining",
           "self.contributing += self.store.n_joining >= joining",
           "readings §8 epsilon.count episodes: every goal-reaching episode counts, not only those adding a start-goal chain"),
    Mutant("E-clip", L + "pieces/pathnum.py", "return min(1.0, max(0.0, eps))", "return max(0.0, eps)",
           "E: epsilon not clipped to 1"),
    Mutant("D-depth", L + "pieces/dyna2.py", "        for _ in range(depth):", "        for _ in range(depth + 1):",
           "D (6.1): rollouts one step deeper than planning.depth"),
    Mutant("D-greedy-rollouts", L + "pieces/dyna2.py", "b, ties = epsilon_greedy(Q, x, eps, rng.random())",
           "b, ties = epsilon_greedy(Q, x, 0.0, rng.random())",
           "D (6.1): rollouts act greedily instead of epsilon-greedily with the episode's epsilon"),
    Mutant("B-with-ps", L + "episode.py", "            if p.backtracking.every_step:  # B after the queue's",
           "            if False:  # B after the queue's",
           "B: no backtracking sweep after prioritized sweeping's queue (B with prioritized sweeping)"),
    Mutant("S-first-reward", L + "episode.py", "        obs_reward[s, a] = r\n",
           "        if obs_reward[s, a] == reward[s, a]:\n            obs_reward[s, a] = r\n",
           "S (3.3): the share set reads the first reward observed for a pair (that differs from the table), not the last"),
    Mutant("D-no-goal-stop", L + "pieces/dyna2.py", "            if x2 == u.goal:\n                break\n",
           "            if x2 == u.goal:\n                x2 = s\n", "D: a rollout goes on from its start after reaching the goal"),
    Mutant("dynaq-sample", L + "baselines/dynaq.py", "k = int(rng.random() * count)", "k = int(rng.random() * (count - 1))",
           "Dyna-Q (S&B 8.2): the newest observed pair is never sampled"),
    Mutant("ps-n", L + "baselines/prioritized.py", "    for _ in range(n):\n        idx = pop(", "    for _ in range(n + 1):\n        idx = pop(",
           "prioritized sweeping (S&B 8.4): n + 1 updates from the queue per real step"),
    Mutant("ps-theta-boundary", L + "baselines/prioritized.py", "    if p > theta:\n        push(",
           "    if p >= theta:\n        push(", "prioritized sweeping (S&B 8.4): a pair whose priority equals theta is queued"),
    Mutant("ps-predecessor-target", L + "baselines/prioritized.py", "pp = abs(td_target(Q, u, x, m_reward[ps, pa]) - Q[ps, pa])",
           "pp = abs(td_target(Q, u, x, m_reward[x, b]) - Q[ps, pa])",
           "prioritized sweeping: a predecessor's priority uses the popped pair's reward"),
    Mutant("W-no-cut", L + "baselines/watkins.py", "    if not greedy:\n        clear(tr_idx, tr_pos, tr_count)\n", "",
           "Watkins (S&B 12.10): traces not cut after an exploratory action (once survived)"),
    Mutant("W-accumulate", L + "baselines/watkins.py", "tr_val[tr_pos[idx]] = 1.0", "tr_val[tr_pos[idx]] += 1.0",
           "Watkins: accumulating instead of replacing traces"),
    Mutant("W-decay", L + "baselines/watkins.py", "decay = u.gamma[s2] * tr.lam", "decay = tr.lam",
           "Watkins: traces decay by lambda instead of gamma lambda"),
    Mutant("Y-greedy-mass", L + "core.py", "return eps * total / n_actions + (1.0 - eps) * best",
           "return eps * total / n_actions + best",
           "Y (the README's update example): the greedy actions weigh 1, not 1 - epsilon, in the expectation"),
    Mutant("X-sqrt", L + "pieces/count_bonus.py", "return r + cb.beta / np.sqrt(cb.counts[s, a])",
           "return r + cb.beta / cb.counts[s, a]", "X (the README's worked example): the bonus fades as 1 / n, not 1 / sqrt(n)"),
    # ---- chain sets (3.1): the reference and the kernel ---------------------------------------------------
    Mutant("chains-case-ii", L + "chains/reference.py", "        elif k == index:  # ii)\n            self._append_current(s)",
           "        elif k == index:  # ii)\n            pass",
           "3.1 case ii: s is dropped instead of appended to the current chain"),
    Mutant("chains-self-loops", L + "chains/reference.py", "        if not out or out[-1] != s:", "        if True:",
           "3.1: self-loops from collisions are kept"),
    Mutant("chainset-self-loops", L + "chains/kernel.py", "        if m == 0 or path[m - 1] != s:", "        if True:",
           "C (3.1): the kernel keeps a collision's repeated state as a step of the chain"),
    Mutant("chainset-case-i", L + "chains/kernel.py", "if m >= 0 and k > index:  # i)", "if m >= 0 and k > index + 1:  # i)",
           "3.1 case i in the kernel: k = index + 1 appends s instead of copying l^m up to s"),
    Mutant("chainset-case-iii-cut", L + "chains/kernel.py", "            length[m] = index - 1\n", "            length[m] = index\n",
           "3.1 case iii in the kernel: l^m keeps s instead of being cut before it"),
    Mutant("chainset-smallest-key", L + "chains/kernel.py", "    if low[x] < 0 or key < low[x]:",
           "    if low[x] < 0 or key > low[x]:", "3.1 l^m in the kernel: a state keeps its largest key, not its smallest"),
    Mutant("chainset-copied-prefix", L + "chains/kernel.py", "            parent[n_chains] = m  #",
           "            parent[n_chains] = cur_id  #", "3.1 case i in the kernel: a copy reads its prefix from the current "
           "chain instead of l^m"),
    # ---- environment (readings §1, switch R) --------------------------------------------------------------------
    Mutant("R-gamma-clip", "qpp/env.py", "gamma = np.clip(gamma, 0.0, 1.0)", "gamma = np.clip(gamma, -np.inf, 1.0)",
           "R (Eq. 10): gamma left unclipped below 0 (once survived)"),
    Mutant("R-gamma-clip-switch", "qpp/env.py", "        if dr.gamma_clip:\n", "        if not dr.gamma_clip:\n",
           "readings §8: distance_reward.gamma_clip inverted"),
    Mutant("R-k-gamma", "qpp/env.py", "dr.C_gamma - dr.k_gamma * d\n", "dr.C_gamma - 2 * dr.k_gamma * d\n",
           "R (Eq. 10): k_gamma doubled"),
    Mutant("R-reward-successor", "qpp/env.py", "reward = -dr.k_d * d[next_state]", "reward = -dr.k_d * d[:, None]",
           "R (Eq. 9): distance of the state left, not of s_new"),
    Mutant("env-collision", "qpp/env.py", "reward = np.where(collide, rw.collide, rw.move * move_lengths(grid))",
           "reward = np.where(collide, rw.move * move_lengths(grid), rw.move * move_lengths(grid))",
           "readings §1: a collision costs a normal move"),
    Mutant("env-diagonal-length", "qpp/env.py", "if dr and dc]] = np.sqrt(2.0)", "if dr and dc]] = 2.0",
           "readings §8 diagonal_cost sqrt2: a diagonal move's reward scaled by 2 instead of sqrt 2"),
    Mutant("env-goal-by-collision", "qpp/env.py", "reward = np.where(next_state == goal, rw.goal, reward)",
           "reward = np.where((next_state == goal) | (np.arange(len(next_state))[:, None] == goal), rw.goal, reward)",
           "readings §1: acting from the goal also earns the goal reward",
           equivalent="the goal is terminal: no episode acts from it, and no update bootstraps past it"),
    # ---- maps and planning -----------------------------------------------------------------------------------
    Mutant("maps-corner-cut", "qpp/maps/grid.py", "ok &= ~blocked[nr, cols] & ~blocked[rows, nc]",
           "ok &= ~(blocked[nr, cols] & blocked[rows, nc])",
           "readings §1: a diagonal needs only one free orthogonal neighbour (corner cutting)"),
    Mutant("maps-reachable", "qpp/maps/grid.py", "breadth_first(successor_table(blocked, ACTIONS4),",
           "breadth_first(successor_table(blocked, ACTIONS4[1:3]),",
           "map check: reachability searched with right and down moves only (good maps refused)"),
    Mutant("layout-start-xy", "qpp/maps/layout.py", "starts.append((r, c, ln, c + 1))", "starts.append((c, r, ln, c + 1))",
           "ASCII layouts: the start read as (col, row)"),
    Mutant("maps-scen-xy", "qpp/maps/movingai.py", "(sy, sx), (gy, gx), length", "(sx, sy), (gx, gy), length",
           "Moving AI scenarios: x and y not swapped into (row, col)"),
    Mutant("A-diagonal-cost", "qpp/maps/search.py", "costs = [SQRT2 if dr and dc else 1.0", "costs = [1.5 if dr and dc else 1.0",
           "octile A*: a diagonal costs 1.5 instead of sqrt 2 (once survived)"),
    Mutant("A-heuristic", "qpp/maps/search.py", "return max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)",
           "return max(dr, dc) + 1.0 * min(dr, dc)", "octile A*: inadmissible Manhattan heuristic"),
    Mutant("bfs-4-moves", "qpp/maps/search.py", "    return _breadth_first(grid, len(ACTIONS4))",
           "    return _breadth_first(grid, grid.moves)", "BFS on an 8-move grid uses diagonals"),
    Mutant("bfs-expanded", "qpp/maps/search.py", "list(parent).index(goal))", "len(parent))",
           "BFS's expansions count every state it reached, not those it expanded before the goal"),
    Mutant("greedy-reward-first", "qpp/controls.py", "best = np.argmax(tables.reward, axis=1)",
           "best = tables.reward.shape[1] - 1 - np.argmax(tables.reward[:, ::-1], axis=1)",
           "acting on the reward breaks ties by the highest index"),
    Mutant("astar-expanded", "qpp/maps/search.py", "_route(grid, parent, s, len(closed))",
           "_route(grid, parent, s, len(best))", "A*'s expansions count the states it generated, not those it closed"),
    Mutant("plan-scored", "qpp/planning.py", "return astar_octile(grid) if octile_scored(grid) else fewest_moves(grid)",
           "return fewest_moves(grid) if octile_scored(grid) else astar_octile(grid)",
           "readings §8: 8-move runs scored against the other metric's optimum"),
    Mutant("path-length", "qpp/maps/search.py", "    return straight + diagonal * SQRT2", "    return straight + diagonal * 1.5",
           "path length: a diagonal step counts 1.5"),
    # ---- report statistics, tracking ---------------------------------------------------------------------
    Mutant("stats-ddof", "qpp/report/stats.py", "sd=float(a.std(ddof=1))", "sd=float(a.std(ddof=0))",
           "report: population SD instead of the sample SD"),
    Mutant("stats-one-sided", "qpp/report/stats.py", 'alternative="two-sided"', 'alternative="less"',
           "report: one-sided Mann-Whitney p"),
    Mutant("stats-censored-rank", "qpp/report/stats.py", "top = float(censor_at) + 1.0", "top = float(censor_at) - 1.0",
           "report: censored runs ranked below the slowest converged run"),
    Mutant("stats-ci-level", "qpp/report/stats.py", "tail = (1.0 - level) / 2.0 * 100.0\n    lo, hi = np.percentile(means",
           "tail = (1.0 - level) * 100.0\n    lo, hi = np.percentile(means", "report: a 90% interval labelled 95%"),
    Mutant("geo-unreachable-near", "qpp/env.py", "d[far] = 1.0 + float(d[~far].max())", "d[far] = 0.0",
           "geodesic d: unreachable cells as near as the goal, not farther than every reachable cell"),
    Mutant("geo-diagonal-cost", "qpp/env.py", "diagonal_cost=float(move_lengths(grid).max())", "diagonal_cost=1.0",
           "geodesic d: a diagonal always one move, even with map.diagonal_cost: sqrt2"),
    Mutant("shape-sign", "qpp/env.py", "float(algo.gamma) * phi[next_state] - phi[:, None]",
           "float(algo.gamma) * phi[next_state] + phi[:, None]",
           "shaping: r + gamma Phi(s') + Phi(s), no longer potential-based"),
    Mutant("shape-gamma", "qpp/env.py", "float(algo.gamma) * phi[next_state] - phi[:, None]",
           "phi[next_state] - phi[:, None]", "shaping: Phi(s') undiscounted"),
    Mutant("field-diagonal-or", "qpp/planning.py", "float(diagonal_cost) if dr and dc else 1.0",
           "float(diagonal_cost) if dr or dc else 1.0", "distance field: a straight move charged the diagonal cost"),
    Mutant("gen-pair-buckets", "qpp/maps/generated.py", "int(round(1 + i * (top - 1) / (n - 1)))",
           "int(round(1 + i * (top - 1) / n))", "generated pairs: buckets no longer reach the map's largest"),
    Mutant("perturb-blocks-route", "qpp/maps/perturb.py", "shortest_path(rest).length > base.length + 1e-9",
           "shortest_path(rest).length >= base.length - 1e-9",
           "Table 4 family: every change said to block env1's route"),
    Mutant("coverage-all", "qpp/report/sections/beyond.py", 'anyone = conv.groupby("_instance")["_c"].any()',
           'anyone = conv.groupby("_instance")["_c"].all()',
           "beyond / generalisation: instances where every preset converged, not any"),
    Mutant("report-mixed-convergence", "qpp/report/variants.py",
           'only=("train.", "convergence.", "map.", "experiment.transfer.")', 'only=("train.", "map.", "experiment.transfer.")',
           "report: a table whose presets ran with different convergence settings is not refused"),
    Mutant("run-key-seed", "qpp/tracking/identity.py", 'RUN_KEY_EXCLUDED = ("tracking", "hydra", "rerun")',
           'RUN_KEY_EXCLUDED = ("tracking", "hydra", "rerun", "seed")',
           "run key: the seed left out, so seeds of a sweep would be skipped as done"),
]

GOLDEN = "tests/test_golden.py"
"""The bit-for-bit records of every preset's runs: run after a mutant's own tests pass (not with --no-golden)."""

I = "tests/test_improvements.py"
TESTS: dict[str, list[str]] = {
    L + "pieces/learning_rate.py": [I + "::test_eq1_learning_rate", "tests/test_learn.py::test_records_have_one_row_per_episode", I],
    L + "pieces/backtracking.py": ["tests/test_formulas.py::test_backtracking_sweeps_from_the_newest_step_back",
                            I + "::test_backtracking_sweep_hand_worked", I],
    L + "core.py": ["tests/test_formulas.py", "tests/test_learn.py", "tests/test_update_example.py", I],
    L + "episode.py": ["tests/test_transplant.py::test_backtracking_after_every_step_composes_with_prioritized_sweeping",
                       "tests/test_formulas.py::test_subtarget_bonus_is_paid_on_the_first_entry_in_each_episode",
                       "tests/test_formulas.py::test_the_share_set_reads_the_last_observed_reward_of_each_pair",
                       "tests/test_formulas.py", "tests/test_learn.py", I],
    L + "convergence.py": ["tests/test_convergence.py", "tests/test_learn.py", I],
    L + "pieces/share_set.py": [I + "::test_sq_update_hand_worked",
                                I + "::test_sq_update_bootstraps_each_pair_from_its_later_state_on_a_four_state_chain", I + "::test_run_records_chain_library_and_subtargets",
                                "tests/test_formulas.py::test_count_episodes_counts_only_episodes_that_bring_a_new_start_goal_chain",
                                "tests/test_chains.py", "tests/test_sensitivities.py", I],
    L + "pieces/subtargets.py": ["tests/test_formulas.py::test_subtarget_bonus_is_paid_on_the_first_entry_in_each_episode",
                                 I + "::test_eq2_eq3_subtargets_and_bonus", I + "::test_eq6_eq7_subtarget_field", I],
    L + "pieces/potential_field.py": [I + "::test_eq4_eq5_potential_field", I],
    L + "pieces/pathnum.py": [I + "::test_eq8_path_number_epsilon", "tests/test_sensitivities.py", I],
    L + "loop.py": ["tests/test_formulas.py::test_count_episodes_counts_only_episodes_that_bring_a_new_start_goal_chain",
                    "tests/test_sensitivities.py", "tests/test_learn.py", I],
    L + "between.py": ["tests/test_formulas.py::test_count_episodes_counts_only_episodes_that_bring_a_new_start_goal_chain",
                       "tests/test_sensitivities.py", "tests/test_learn.py", I],
    L + "pieces/dyna2.py": ["tests/test_formulas.py::test_dyna2_rollout_ends_at_the_goal",
                            "tests/test_formulas.py::test_dyna2_rollouts_act_epsilon_greedily_with_the_episodes_epsilon", I],
    L + "baselines/dynaq.py": ["tests/test_formulas.py::test_dynaq_kernel_equals_plain_python_dyna_q", I],
    L + "baselines/prioritized.py": ["tests/test_formulas.py::test_prioritized_sweeping_hand_worked",
                                     "tests/test_formulas.py::test_prioritized_sweeping_queues_a_pair_only_if_its_priority_exceeds_theta",
                                     I],
    L + "baselines/watkins.py": ["tests/test_formulas.py", I],
    L + "chains/kernel.py": ["tests/test_chains.py"],
    L + "chains/reference.py": ["tests/test_chains.py"],
    L + "pieces/count_bonus.py": ["tests/test_variant_example.py::test_count_bonus_two_episodes_by_hand",
                                  "tests/test_variant_example.py", I],
    "qpp/env.py": ["tests/test_env.py", "tests/test_sensitivities.py", I + "::test_eq9_eq10_distance_reward_and_discount",
                   "tests/test_mapaware.py", "tests/test_formulas.py", I],
    "qpp/maps/grid.py": ["tests/test_maps.py", "tests/test_planning.py", "tests/test_env.py"],
    "qpp/maps/movingai.py": ["tests/test_maps.py", "tests/test_planning.py"],
    "qpp/maps/layout.py": ["tests/test_maps.py::test_an_ascii_layouts_start_and_goal_are_row_col_cells", "tests/test_maps.py",
                           "tests/test_env.py", "tests/test_planning.py"],
    "qpp/maps/search.py": ["tests/test_planning.py", "tests/test_sensitivities.py", "tests/test_controls.py"],
    "qpp/controls.py": ["tests/test_controls.py"],
    "qpp/planning.py": ["tests/test_sensitivities.py", "tests/test_planning.py", "tests/test_mapaware.py"],
    "qpp/maps/generated.py": ["tests/test_mapgen.py"],
    "qpp/maps/perturb.py": ["tests/test_mapgen.py"],
    "qpp/report/sections/beyond.py": ["tests/test_report_beyond.py"],
    "qpp/report/stats.py": ["tests/test_report.py::test_summary_sd_is_the_sample_sd_worked_by_hand",
                            "tests/test_report.py::test_censored_runs_rank_above_a_run_converged_at_the_cap",
                            "tests/test_report.py::test_bootstrap_interval_is_the_central_95_percent_of_resampled_means",
                            "tests/test_report.py"],
    "qpp/report/variants.py": ["tests/test_variant.py::test_a_table_whose_presets_ran_with_different_convergence_settings_is_refused",
                               "tests/test_variant.py"],
    "qpp/tracking/identity.py": ["tests/test_tracking.py", "tests/test_pipeline.py"],
}
"""Source file -> the fast tests that cover it (files or test ids): the hand-worked tests of its formulas first,
then whole files (pytest -x stops at the first failure, so a kill costs little; a test named before its
file runs twice when it passes)."""

CACHE_GLOBS = ("qpp/**/*.nbi", "qpp/**/*.nbc", "qpp/**/qpp-kernels.warm")
"""numba's compiled kernels (as `make clean-cache`): a mutated kernel must be compiled from its source."""
KERNEL_DIRS = ("qpp/learn/",)
"""Where the numba kernels live: the cache is cleared around a mutant of these files only (a mutant of any
other file leaves every kernel as it is, so the warm cache stays valid and saves ~20 s of compiling)."""


class Interrupted(Exception):
    """A signal arrived: restore and stop."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _raise(signum, _frame):
    raise Interrupted(signum)


def atomic_write(path: Path, data: bytes) -> None:
    """Replace `path` by `data` in one rename (a reader sees the old or the new bytes, never a mix)."""
    tmp = path.with_name(f".{path.name}.mutant-tmp")
    mode = path.stat().st_mode if path.exists() else 0o644
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.chmod(tmp, mode & 0o7777)
    os.replace(tmp, path)


def restore_from_journal(root: Path) -> str | None:
    """Put back the file a previous, killed run left mutated; returns its path (None without a journal)."""
    journal = root / JOURNAL
    if not journal.exists():
        return None
    entry = json.loads(journal.read_text())
    data = base64.b64decode(entry["original"])
    if hashlib.sha256(data).hexdigest() != entry["sha256"]:
        raise SystemExit(f"error: {journal}: corrupt journal (digest mismatch); restore {entry['file']} with git")
    atomic_write(root / entry["file"], data)
    journal.unlink()
    return entry["file"]


def clear_cache(root: Path) -> None:
    for pattern in CACHE_GLOBS:
        for path in root.glob(pattern):
            path.unlink(missing_ok=True)


def check(mutants: list[Mutant], tests: dict[str, list[str]], root: Path) -> list[str]:
    """Every problem of the list against the sources: old text missing or repeated, file without tests."""
    problems = []
    for m in mutants:
        path = root / m.file
        if not path.exists():
            problems.append(f"{m.id}: {m.file} does not exist")
            continue
        count = path.read_text().count(m.old)
        if count != 1:
            where = "not found" if count == 0 else f"found {count} times"
            problems.append(f"{m.id}: old text {where} in {m.file} (the code moved: update the list)")
        if m.old == m.new:
            problems.append(f"{m.id}: new text equals old text")
        if m.equivalent is None and not tests.get(m.file):
            problems.append(f"{m.id}: no tests mapped for {m.file}")
    ids = [m.id for m in mutants]
    problems += [f"{i}: duplicate id" for i in sorted({i for i in ids if ids.count(i) > 1})]
    return problems


_FAILED = re.compile(r"^(?:FAILED|ERROR) (\S+)", re.M)


_LIVE: set[subprocess.Popen] = set()
"""Test processes running now (the parallel runner stops them all on an interrupt)."""


def run_tests(files: list[str], root: Path, timeout: float, env: dict | None = None) -> tuple[str, str]:
    """Run pytest -x -q on `files`; returns (verdict, detail): 'killed'/'survived'/'error' and the killer."""
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *files]
    env = {**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true", **(env or {})}
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    _LIVE.add(proc)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _stop(proc)
        return "killed", f"timeout after {timeout:.0f} s"
    finally:
        if proc.poll() is None:
            _stop(proc)
        _LIVE.discard(proc)
    text = out.decode(errors="replace")
    if proc.returncode == 0:
        return "survived", ""
    if proc.returncode == 1:
        found = _FAILED.search(text)
        return "killed", found.group(1) if found else "a failing test"
    tail = " | ".join(text.strip().splitlines()[-3:])
    return "error", f"pytest exit {proc.returncode}: {tail}"


def _stop(proc: subprocess.Popen) -> None:
    """End the test process group (SIGTERM, then SIGKILL after 5 s)."""
    for sig, wait in ((signal.SIGTERM, 5), (signal.SIGKILL, 5)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue


_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def apply_and_test(m: Mutant, tests: dict[str, list[str]], root: Path, timeout: float,
                   env: dict | None = None) -> tuple[str, str]:
    """Apply mutant `m`, run its tests, restore the source (always; a signal waits until it is restored)."""
    path = root / m.file
    original = path.read_bytes()
    text = original.decode()
    assert text.count(m.old) == 1, m.id
    entry = {"file": m.file, "sha256": hashlib.sha256(original).hexdigest(),
             "original": base64.b64encode(original).decode()}
    atomic_write(root / JOURNAL, json.dumps(entry).encode())
    kernel = m.file.startswith(KERNEL_DIRS)
    try:
        atomic_write(path, text.replace(m.old, m.new).encode())
        if kernel:
            clear_cache(root)
        return run_tests(tests[m.file], root, timeout, env)
    finally:
        blocked = threading.current_thread() is threading.main_thread()
        if blocked:
            signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        try:
            atomic_write(path, original)
            (root / JOURNAL).unlink(missing_ok=True)
            if kernel:
                clear_cache(root)
        finally:
            if blocked:
                signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)


def copy_tree(root: Path, dest: Path) -> None:
    """Copy the project's files (tracked, and untracked but not ignored) to `dest`, for a parallel worker."""
    listed = subprocess.run(["git", "-C", str(root), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                            check=True, capture_output=True).stdout
    for name in filter(None, listed.decode().split("\0")):
        src = root / name
        if src.is_file():
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def run_parallel(mutants: list[Mutant], tests: dict[str, list[str]], root: Path, timeout: float, jobs: int,
                 done) -> None:
    """Run the mutants on `jobs` throwaway copies of the project (the project itself is never changed); each
    result goes to done(index, verdict, seconds, detail) as it comes. Tests import each copy's own code
    (PYTHONPATH), also in the processes they start."""
    todo: queue.Queue = queue.Queue()
    for i, m in enumerate(mutants):
        todo.put((i, m))
    stop = threading.Event()
    base = Path(tempfile.mkdtemp(prefix="qpp-mutants-"))
    failures: list[BaseException] = []

    def worker(k: int) -> None:
        try:
            copy = base / f"tree{k}"
            copy_tree(root, copy)
            while not stop.is_set():
                try:
                    i, m = todo.get_nowait()
                except queue.Empty:
                    return
                t0 = time.monotonic()
                verdict, detail = apply_and_test(m, tests, copy, timeout, {"PYTHONPATH": str(copy)})
                if not stop.is_set():
                    done(i, verdict, time.monotonic() - t0, detail)
        except BaseException as exc:  # reported by the main thread
            failures.append(exc)

    threads = [threading.Thread(target=worker, args=(k,), daemon=True) for k in range(jobs)]
    for t in threads:
        t.start()
    try:
        while any(t.is_alive() for t in threads):
            for t in threads:
                t.join(0.2)
        if failures:
            raise failures[0]
    finally:
        stop.set()
        for proc in list(_LIVE):
            _stop(proc)
        for t in threads:
            t.join()
        shutil.rmtree(base, ignore_errors=True)


def load_spec(path: Path) -> tuple[list[Mutant], dict[str, list[str]], str | None]:
    """Mutants, test map and golden tests from a JSON file {"mutants": [{id, file, old, new, what, equivalent?}],
    "tests": {}, "golden": path (optional)}."""
    spec = json.loads(path.read_text())
    return [Mutant(**m) for m in spec["mutants"]], spec["tests"], spec.get("golden")


def with_golden(tests: dict[str, list[str]], golden: str | None) -> dict[str, list[str]]:
    """The test map with the golden records run last for every file (None: left out wherever they are named)."""
    if golden is None:
        return tests
    return {f: [*(t for t in ts if t.split("::")[0] != golden), golden] for f, ts in tests.items()}


def without_golden(tests: dict[str, list[str]], golden: str | None) -> dict[str, list[str]]:
    """The test map without the golden records."""
    return {f: [t for t in ts if golden is None or t.split("::")[0] != golden] for f, ts in tests.items()}


def summary(rows: list[tuple], golden: str | None, no_golden: bool) -> list[str]:
    """The closing lines: the kill rate, and the rate by the named tests alone (the golden records left out)."""
    live = [r for r in rows if r[1] != "equiv"]
    n = len(live)
    killed = sum(1 for r in live if r[1] in ("killed", "golden"))
    only_golden = [r[0].id for r in live if r[1] == "golden"]
    errors = sum(1 for r in live if r[1] == "error")

    def rate(k: int) -> str:
        return f"{k}/{n} non-equivalent mutants killed ({100.0 * k / n if n else 100.0:.1f}%)"

    lines = [f"kill rate: {rate(killed)}; {len(rows) - n} equivalent; {errors} errors"]
    if no_golden and golden is not None:
        lines.append(f"without the golden records ({golden} not run)")
    elif golden is not None:
        lines.append(f"without the golden records: {rate(killed - len(only_golden))}"
                     + (f"; only {golden} caught: {', '.join(only_golden)}" if only_golden else ""))
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", nargs="+", metavar="ID", help="run only these mutants")
    parser.add_argument("--list", action="store_true", help="print the list and check it, run nothing")
    parser.add_argument("--restore", action="store_true", help="restore a file left by a killed run and stop")
    parser.add_argument("--root", type=Path, default=ROOT, help="project root (default: this checkout)")
    parser.add_argument("--spec", type=Path, help="JSON file with other mutants and test map (the runner's own test)")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds per mutant's tests (default 900)")
    parser.add_argument("--jobs", type=int, default=1,
                        help="mutants at a time, each on a throwaway copy of the project (default 1: in place)")
    parser.add_argument("--no-golden", action="store_true",
                        help=f"run each mutant's named tests only, without the golden records ({GOLDEN})")
    args = parser.parse_args(argv)
    root = args.root.resolve()
    mutants, tests, golden = load_spec(args.spec) if args.spec else (MUTANTS, TESTS, GOLDEN)

    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, _raise)
    restored = restore_from_journal(root)
    if restored:
        print(f"restored {restored} from the journal of an interrupted run", flush=True)
    if args.restore:
        return 0

    problems = check(mutants, tests, root)
    if problems:
        for p in problems:
            print(f"error: {p}", file=sys.stderr)
        return 2
    if args.only:
        unknown = sorted(set(args.only) - {m.id for m in mutants})
        if unknown:
            print(f"error: --only: unknown mutant ids {', '.join(unknown)}", file=sys.stderr)
            return 2
        mutants = [m for m in mutants if m.id in args.only]
    tests = without_golden(tests, golden) if args.no_golden else with_golden(tests, golden)
    if args.list:
        for m in mutants:
            print(f"{m.id:30} {m.file:32} {m.what}" + (f"  [equivalent: {m.equivalent}]" if m.equivalent else ""))
        return 0

    width = max(len(m.id) for m in mutants)
    print(f"{'mutant':{width}}  {'file':32} {'verdict':9} {'seconds':>7}  killed by", flush=True)
    rows: dict[int, tuple] = {}

    def done(i: int, verdict: str, seconds: float, detail: str) -> None:
        m = mutants[i]
        if verdict == "killed" and golden is not None and detail.split("::")[0] == golden:
            verdict = "golden"  # every named test passed: only the bit-for-bit records noticed
        rows[i] = (m, verdict, seconds, detail)
        print(f"{m.id:{width}}  {m.file:32} {verdict:9} {seconds:7.1f}  {detail}", flush=True)

    live_mutants = [m for m in mutants if not m.equivalent]
    wall = time.monotonic()
    try:
        if args.jobs > 1:
            for i, m in enumerate(mutants):
                if m.equivalent:
                    done(i, "equiv", 0.0, m.equivalent)
            index = {id(m): i for i, m in enumerate(mutants)}
            run_parallel(live_mutants, tests, root, args.timeout, args.jobs,
                         lambda j, *rest: done(index[id(live_mutants[j])], *rest))
        else:
            for i, m in enumerate(mutants):
                if m.equivalent:
                    done(i, "equiv", 0.0, m.equivalent)
                else:
                    t0 = time.monotonic()
                    verdict, detail = apply_and_test(m, tests, root, args.timeout)
                    done(i, verdict, time.monotonic() - t0, detail)
    except Interrupted as exc:
        print(f"interrupted by {exc}: source restored, {len(rows)} of {len(mutants)} mutants done", file=sys.stderr)
        return 128 + exc.signum
    rows = [rows[i] for i in sorted(rows)]
    wall = time.monotonic() - wall
    if args.jobs > 1:  # the rows came as they finished: the table again, in the list's order
        print()
        for m, verdict, seconds, detail in rows:
            print(f"{m.id:{width}}  {m.file:32} {verdict:9} {seconds:7.1f}  {detail}", flush=True)
    first, *rest = summary(rows, golden, args.no_golden)
    print(f"\n{first}; {wall:.0f} s wall ({args.jobs} job{'s' if args.jobs > 1 else ''})", flush=True)
    for line in rest:
        print(line, flush=True)
    survivors = [r[0].id for r in rows if r[1] not in ("equiv", "killed", "golden")]
    if survivors:
        print("not killed: " + ", ".join(survivors), flush=True)
    return 0 if not survivors else 1


if __name__ == "__main__":
    sys.exit(main())
