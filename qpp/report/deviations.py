"""The readings of docs/readings.md (sections 1-5) and of the code that the report's numbers depend on.

Each reading names what the paper leaves open or misprints, the reading we run, and where it lives
(readings section and module), so that the report's "Deviations and readings" section is generated from one
list. `run_values` adds the values of the deciding config keys actually found in the runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from qpp import switches

__all__ = ["READINGS", "Reading", "RUN_KEYS", "run_values"]


@dataclass(frozen=True)
class Reading:
    """One deviation or reading."""

    topic: str
    text: str
    where: str
    """The docs/readings.md section and the code."""
    ours: bool = False
    """True when it is our own choice (the paper is silent), not a reading of its text."""


READINGS: tuple[Reading, ...] = (
    Reading("Potential field sign (Eq. 4-5)",
            "Q_0(s, a) = C_sc - p_f d(s, goal)^m - rep(s): both terms are subtracted. The paper prints plus "
            "signs; with its parameters that field would rise away from the goal and toward obstacles, the "
            "opposite of the attraction and repulsion its text describes. Every action of s gets U(s) "
            "(`apf.per: state`).",
            "docs/readings.md §4 P; qpp/learn/pieces/potential_field.py"),
    Reading("Path-number exploration (Eq. 8)",
            "n >= n_max lowers epsilon: epsilon -= step_renew e / f_e (the paper prints a plus; its text says "
            "epsilon is reduced, more slowly for larger f_e). Between n_min and n_max the paper gives no rule: "
            "epsilon is left unchanged (`epsilon.mid: hold`). Epsilon starts at 1 and is clipped to [0, 1]. "
            "Consequence, measured: with epsilon held at 1, sspfq acts at random until 50 start-goal chains exist "
            "(about episode 70 on env1, never on long mazes). The alternative `epsilon.mid: inverse` (the baseline's "
            "1/episode in the middle band) is run as a sensitivity (section Readings).",
            "docs/readings.md §4 E; qpp/learn/pieces/pathnum.py"),
    Reading("Chain count n of Eq. 8",
            "n = the number of distinct chains in the share-set that join the goal and the start: the chains "
            "(stored goal first) whose last element is the start. Only episodes that reach the goal add chains. "
            "Alternative, run as a sensitivity: `epsilon.count: episodes` (goal-reaching episodes that contributed "
            "a start-goal chain; one random walk that revisits the start yields several chains).",
            "docs/readings.md §4 E; qpp/learn/pieces/pathnum.py"),
    Reading("SQ update direction (Algorithm 3.1, line 10)",
            "Line 10 swaps the names of `state` and `prestate`; we follow the Bellman direction its text "
            "describes: for each consecutive pair (later, earlier) of a chain, from the goal outward, "
            "Q(earlier, a*) <- (1 - lambda) Q(earlier, a*) + lambda (r + gamma max_a Q(later, a)).",
            "docs/readings.md §4 C; qpp/learn/pieces/share_set.py"),
    Reading("Single-chain set, case iii (section 3.1)",
            "As written, case iii can build a chain with a repeated state (minimal counterexample, forward "
            "trajectory 6 5 1 5 6 3 5 4 3 2 1 G). We loop-erase the new chain (the part before a repeat is one "
            "chain, the walk goes on from the first occurrence), which equals the paper's rule whenever the "
            "chain has no repeat. Also ours: ties for l^m go to the earliest-created chain; collision "
            "self-loops are dropped; chains shorter than 2 and exact duplicates are dropped.",
            "docs/readings.md §4 C; qpp/learn/chains/reference.py"),
    Reading("Share-set rewards (section 3.3)",
            "The SQ update over old chains takes each transition's reward from a table of the last observed "
            "reward of (s, a).",
            "docs/readings.md §4 S; qpp/learn/pieces/share_set.py"),
    Reading("Sub-targets (Eq. 2-3)",
            "Computed after episode 10 and every later one (`subtargets.start_episode: 10`); value(s) = chains "
            "holding s / chains in the share-set; start and goal are never sub-targets; the bonus "
            "basic_reward / d^(1/10) is paid on the first entry in an episode only, and never to simulated "
            "(Dyna-2) steps.",
            "docs/readings.md §4 T; qpp/learn/pieces/subtargets.py, qpp/learn/pieces/dyna2.py"),
    Reading("Sub-target potential field (Eq. 6-7)",
            "Applied once per new sub-target, to every free cell of the rectangle with corners start and "
            "sub-target (inclusive), for the actions whose successor is strictly closer to the sub-target.",
            "docs/readings.md §4 PT; qpp/learn/pieces/subtargets.py"),
    Reading("Learning rate (Eq. 1) and backtracking (2.1)",
            "lambda = lambda_a / episode^(1/5) replaces alpha in every update of the improved variants; "
            "backtracking sweeps after every step (`backtrack.when: step`) and bootstraps from max over the "
            "successor's actions.",
            "docs/readings.md §4 L, B; qpp/learn/pieces/learning_rate.py, qpp/learn/pieces/backtracking.py"),
    Reading("Distance reward and discount (Eq. 9-10)",
            "For a move that does not reach the goal: r = -k_d d(s_new, goal), and -1 more on a collision; "
            "gamma(s_new) = clip(C_gamma - k_gamma d(s_new, goal), 0, 1) (`distance_reward.gamma_clip`; unclipped as "
            "printed is a sensitivity); the goal reward stays +10; d is the straight line. Consequence, proven by "
            "value iteration (section \"Where the paper's design breaks\"): on maps with walls between start and "
            "goal the optimal policy of the MDP these equations define does not reach the goal at all, because d "
            "ignores walls and gamma is 0 beyond C_gamma / k_gamma = 29.4 cells. sspfq's failures there are the "
            "reward's, not a lack of exploration: no exploration schedule can fix them. Map-aware variants "
            "(geodesic d, potential-based shaping) are variants of their own, never sspfq's defaults.",
            "docs/readings.md §4 R; qpp/env.py"),
    Reading("Dyna-2 rollouts and depth (Algorithm 6.1)",
            "The paper gives neither: our defaults are 2 rollouts of at most 10 steps before each real action "
            "(`algorithm.dyna2.rollouts`, `algorithm.dyna2.depth`), acting epsilon-greedily with the episode's "
            "epsilon in the known model, with the variant's own update. Simulated steps count as planning "
            "updates, never as episodes. 1 x 5 and 5 x 20 are run as sensitivities (section Readings).",
            "docs/readings.md §4 D; qpp/learn/pieces/dyna2.py", ours=True),
    Reading("The maps env1 and env2",
            "The paper's maps are not in its text; env1 and env2 are our own 20 x 20 maps (86 cells blocked; "
            "env2 differs from env1 in two cells; optimal paths 38 and 40 steps). Absolute episode counts are "
            "therefore not comparable with the paper's; directions and ratios are what the verdicts judge. Two "
            "properties of our maps weigh on the numbers: env2 closes the gap (4, 2) that env1's optimal route "
            "passes, so the transferred Q table of Table 4 leads into a wall and plain Q-learning must first "
            "unlearn it (negative transfer; the paper's env2 may have changed less); and the open rooms between "
            "the walls hold many equally short routes (about 130,000 shortest paths on env1), so a greedy path "
            "can keep switching among equally good routes while the Q values settle, which the convergence "
            "criterion counts as not yet converged.",
            "docs/readings.md §7; conf/map/env1.yaml, conf/map/env2.yaml", ours=True),
    Reading("Convergence criterion",
            "The paper's \"training episodes when the algorithm converges\" is read as: the first episode e* "
            "after which the greedy paths of episodes e*, ..., e*+K-1 all reach the goal with equal length "
            "(`convergence.criterion: length`, K = `convergence.patience`, 10), the headline. Every run also "
            "scores `identical` (the paths identical, this project's first reading: it counts switches among "
            "equally short routes, of which env1 has about 130,000) and `optimal` (as short as the planner's "
            "optimum; an oracle score). Why length heads: the paper's SDs (10-16 episodes for Q-learning) are of "
            "the order `length` gives, not `identical` (section \"Tables 1-4 under each convergence criterion\"). "
            "Training stops when length and identical have both converged; a run that has not by "
            "`train.max_episodes` (2000) is censored for the criteria not met.",
            "docs/readings.md §2; qpp/learn/convergence.py, qpp/learn/loop.py", ours=True),
    Reading("Episode length",
            "An episode is truncated after `train.max_steps` steps (default 10 x free cells); truncation is not "
            "termination, and no update bootstraps as if it were.",
            "docs/readings.md §1; qpp/learn/episode.py", ours=True),
    Reading("Diagonal moves (8 moves)",
            "Eq. 11 charges -1 per move, diagonal or not (`map.diagonal_cost: 1`, the default), so the learner's "
            "optimum is the path of fewest moves: runs are scored against the fewest-moves optimum (BFS over the "
            "8 moves without corner cutting). With `map.diagonal_cost: sqrt2` a move's reward is scaled by its "
            "length and runs are scored against the octile optimum (the Moving AI scenario length). The Moving AI "
            "section names which optimum each row uses.",
            "docs/readings.md §1, 8; qpp/env.py, qpp/planning.py"),
    Reading("Epsilon schedule of the baseline",
            "epsilon = 1/episode with episodes counted from 1 (episode 1 explores fully).",
            "docs/readings.md §3; qpp/learn/pieces/pathnum.py"),
    Reading("Ties",
            "Equal Q values are broken uniformly at random with the run's seeded generator when acting, and by "
            "the lowest action index for the greedy path that convergence and path length are judged on.",
            "docs/readings.md §1-2; qpp/learn/core.py", ours=True),
    Reading("Transfer (Table 4)",
            "Phase 1 trains on env1 until convergence (capped at `train.max_episodes`); phase 2 keeps the Q "
            "table and trains on env2 with the episode counter, epsilon and learning-rate schedules restarted. "
            "The table scores phase 2; phase 1 is shown as context.",
            "docs/readings.md §6; pipelines/train.py", ours=True),
    Reading("Statistics",
            "Mean, SD (sample, n - 1), max, min, median and the percentile-bootstrap 95% interval of the mean "
            "are over converged runs only; censored runs are counted and shown, never averaged in. The paper "
            "does not say which SD it reports. The Mann-Whitney U test is two-sided, on converged runs; when "
            "runs are censored, a second p-value ranks them above every converged run. A verdict's size "
            "reproduces when the paper's ratio of means lies inside our bootstrap 95% interval of the ratio.",
            "qpp/report/stats.py", ours=True),
)
"""Every reading of docs/readings.md that the numbers depend on."""

RUN_KEYS = (
    ("convergence.patience", "patience K"),
    ("train.max_episodes", "max_episodes"),
    ("train.max_steps", "max_steps (null: 10 x free cells)"),
    *((key, label) for key, label, _, _ in switches.run_keys()),
)
"""Config keys whose values in the runs are listed below the readings (a switch's: `qpp.switches`)."""

_ONLY_WHEN = {key: (gate, on) for key, _, gate, on in switches.run_keys()}
"""A switch's key counts only in the runs with the switch on: key -> (its gate key, the gate's "on" text)."""


def run_values(runs: pd.DataFrame) -> list[tuple[str, str]]:
    """(label, "value (k runs), ...") for each RUN_KEYS key found in the params of `runs`."""
    out = []
    for key, label in RUN_KEYS:
        col = f"params.{key}"
        if col not in runs.columns:
            continue
        values = runs[col]
        if key in _ONLY_WHEN:
            gate, on = _ONLY_WHEN[key]
            if f"params.{gate}" not in runs.columns:
                continue
            values = values[runs[f"params.{gate}"].astype(str).str.lower() == on.lower()]
        counts = values.dropna().astype(str).value_counts()
        if counts.empty:
            continue
        out.append((label, ", ".join(f"{v} ({n} runs)" for v, n in sorted(counts.items()))))
    return out
