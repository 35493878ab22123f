"""One real episode in a single numba kernel: the training loop every variant shares.

A variant differs from its baseline only in the pieces it switches on. Each piece with state in the kernels is
a module of `PIECES` with ``alloc(tables, algo, max_steps)``, which returns its group (a namedtuple: the
switch, its "off" encoding and its workspaces), and the kernels called from here; `run_episode` and
`run_block` take the env tables, the run's update (``qpp.learn.core.Update``: every Q update goes through it),
the pieces' groups (`Pieces`), the episode's memory and the convergence state. The episode-level pieces
(C, S, T, PT and E) run between episodes (``qpp.learn.between``).

Per step: [D: Search(s)] -> epsilon-greedy action -> table lookup of successor and reward [T: + sub-target
bonus on the first entry of a sub-target in this episode] [X: + count bonus] -> the variant's update (the
one-step update, or prioritized sweeping's queue) -> [B: backtracking sweep] -> [Dyna-Q: model + n planning
updates]. The episode ends at the goal (terminated) or after `max_steps` steps (truncated, never treated as
terminal).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from qpp.learn import convergence
from qpp.learn.baselines import dynaq, prioritized, watkins
from qpp.learn.core import break_tie, epsilon_greedy, for_episode, q_update
from qpp.learn.pieces import backtracking, count_bonus, dyna2, learning_rate, pathnum, subtargets

PIECES = (learning_rate, pathnum, backtracking, dyna2, subtargets, count_bonus, dynaq, prioritized, watkins)
"""The modules whose state the kernels carry; `Pieces` holds their groups under the module's name."""

Pieces = namedtuple("Pieces", [piece.__name__.rsplit(".", 1)[-1] for piece in PIECES])
"""One group per piece of `PIECES` (``pieces.dyna2`` is ``dyna2.alloc``'s Dyna2)."""

Env = namedtuple("Env", "next_state reward start goal max_steps budget update_budget")
"""The env tables (``qpp.env.EnvTables``; the discount is the update's) and the run's limits: steps an episode,
environment steps a run and the kernels' Q updates a run (0: none)."""

Memory = namedtuple("Memory", "traj_s traj_a traj_r obs_reward stats rec")
"""The episode's trajectory (traj_s[T] = last state), the last reward seen for each (s, a), the episode's
`stats` and the run's records (rows R_*, one column per episode)."""

# stats array written by run_episode
STEPS, REACHED, Q_UPDATES, PLANNING_UPDATES = 0, 1, 2, 3

# record rows written by run_block (the order of qpp.learn.result.RECORD_FIELDS)
(R_EPISODE, R_STEPS, R_RETURN, R_EPSILON, R_LR, R_Q_UPDATES, R_PLANNING, R_GREEDY, R_REACHED,
 R_SHARE_SIZE, R_SHARE_LENGTH, R_SUBTARGETS) = range(12)


def alloc_pieces(tables, algo, max_steps: int) -> Pieces:
    """Every piece's group for the variant `algo` (a plain config) on `tables`."""
    return Pieces(*(piece.alloc(tables, algo, max_steps) for piece in PIECES))


def alloc_env(tables, max_steps: int, budget: int, update_budget: int = 0) -> Env:
    """The kernels' view of `tables` with the run's limits."""
    return Env(tables.next_state, tables.reward, int(tables.start), int(tables.goal), int(max_steps), int(budget),
               int(update_budget))


def alloc_memory(tables, max_steps: int, max_episodes: int) -> Memory:
    """An empty memory for episodes of at most `max_steps` steps and records of `max_episodes` episodes."""
    return Memory(np.zeros(max_steps + 1, dtype=np.int64), np.zeros(max_steps, dtype=np.int64),
                  np.zeros(max_steps, dtype=np.float64), np.array(tables.reward, copy=True),
                  np.zeros(4, dtype=np.int64), np.zeros((R_SUBTARGETS + 1, max_episodes), dtype=np.float64))


@njit(cache=True)
def run_episode(Q, rng, env, u, p, mem):
    """Run one episode in place on Q with the update `u` (its ``eps`` and ``lr`` the episode's); returns its return.
    mem's trajectory and `stats` receive the episode."""
    next_state, reward, goal = env.next_state, env.reward, env.goal
    eps = u.eps
    traj_s, traj_a, traj_r, obs_reward = mem.traj_s, mem.traj_a, mem.traj_r, mem.obs_reward
    # the hot pieces' arrays, taken out of their groups once an episode (an array read from a tuple in the loop
    # costs a reference count update at every use)
    d2, dq, ps = p.dyna2, p.dynaq, p.prioritized
    m_next, m_reward, obs_list, obs_count = dq.m_next, dq.m_reward, dq.obs_list, dq.obs_count
    ps_next, ps_reward, pred, pred_count = ps.m_next, ps.m_reward, ps.pred, ps.pred_count
    s = env.start
    ret = 0.0
    q_up = 0
    plan_up = 0
    reached = False
    if p.subtargets.on:
        subtargets.begin_episode(p.subtargets)
    pending = -1
    if p.watkins.on:
        watkins.clear(p.watkins.idx, p.watkins.pos, p.watkins.count)
        pending, ties = epsilon_greedy(Q, s, eps, rng.random())
        if ties > 1:
            pending = break_tie(Q, s, rng.random())
    t = 0
    while t < env.max_steps:
        if p.dyna2.on:
            plan_up += dyna2.search(Q, u, next_state, reward, s, d2.rollouts, d2.depth, rng)
        if pending >= 0:
            a = pending
        else:
            a, ties = epsilon_greedy(Q, s, eps, rng.random())
            if ties > 1:
                a = break_tie(Q, s, rng.random())
        s2 = next_state[s, a]
        r = reward[s, a]
        if p.subtargets.on:
            r = subtargets.paid(p.subtargets, s2, r)
        if p.count_bonus.on:
            r = count_bonus.reward(p.count_bonus, s, a, r)
        traj_s[t] = s
        traj_a[t] = a
        traj_r[t] = r
        obs_reward[s, a] = r
        ret += r
        if p.watkins.on:
            pending = 0
            if s2 != goal:
                pending, ties = epsilon_greedy(Q, s2, eps, rng.random())
                if ties > 1:
                    pending = break_tie(Q, s2, rng.random())
            q_up += watkins.trace_step(Q, u, p.watkins, s, a, s2, pending, r)
        elif p.prioritized.on:
            prioritized.learn_predecessor(ps_next, pred, pred_count, s, a, s2)
            ps_next[s, a] = s2
            ps_reward[s, a] = r
            plan_up += prioritized.sweep(Q, u, ps, s, a)
            if p.backtracking.every_step:  # B after the queue's updates, which stand for the one-step update
                q_up += backtracking.backtrack_sweep(Q, u, traj_s, traj_a, traj_r, t)
        else:
            q_update(Q, u, s, a, s2, r)
            q_up += 1
            if p.backtracking.every_step:
                q_up += backtracking.backtrack_sweep(Q, u, traj_s, traj_a, traj_r, t)
            if p.dynaq.on:
                dynaq.observe(m_next, m_reward, obs_list, obs_count, s, a, s2, r)
                plan_up += dynaq.plan(Q, u, m_next, m_reward, obs_list, obs_count, dq.n, rng)
        t += 1
        s = s2
        if s2 == goal:
            reached = True
            break
    traj_s[t] = s
    if p.backtracking.at_end:
        q_up += backtracking.backtrack_sweep(Q, u, traj_s, traj_a, traj_r, t)
    mem.stats[STEPS] = t
    mem.stats[REACHED] = 1 if reached else 0
    mem.stats[Q_UPDATES] = q_up
    mem.stats[PLANNING_UPDATES] = plan_up
    return ret


@njit(cache=True)
def run_block(e_first, e_last, judging, steps_before, Q, rng, env, update, p, mem, cv):
    """Episodes e_first..e_last with their schedules and records; returns the last episode run.

    With `judging` the greedy path and convergence (`cv`, ``convergence.Judge``) follow each episode here
    (variants without episode-level Python pieces run whole in one call, stopping when ``cv.stop`` and
    ``convergence.stopped``); without it the caller does its share-set work first and then calls
    ``convergence.judge`` itself. ``env.budget`` > 0 stops after the episode at which the run's environment
    steps (`steps_before` of the episodes before e_first, plus these) reach it; ``env.update_budget`` > 0 after
    the episode at which these episodes' Q updates (real and planning) reach it (the whole run in one call; a
    caller running episodes one at a time counts the between-episode updates too and stops itself).
    """
    total = steps_before
    updates = 0
    rec, stats = mem.rec, mem.stats
    for e in range(e_first, e_last + 1):
        lr = learning_rate.rate(p.learning_rate, e)
        eps = pathnum.scheduled(p.pathnum, e)
        ret = run_episode(Q, rng, env, for_episode(update, lr, eps), p, mem)
        i = e - 1
        rec[R_EPISODE, i] = e
        rec[R_STEPS, i] = stats[STEPS]
        rec[R_RETURN, i] = ret
        rec[R_EPSILON, i] = eps
        rec[R_LR, i] = lr
        rec[R_Q_UPDATES, i] = stats[Q_UPDATES]
        rec[R_PLANNING, i] = stats[PLANNING_UPDATES]
        rec[R_REACHED, i] = stats[REACHED]
        if judging:
            rec[R_GREEDY, i] = convergence.judge(cv, Q, env.next_state, env.start, env.goal, env.max_steps, e)
            if cv.stop and convergence.stopped(cv.state):
                return e
        total += stats[STEPS]
        if env.budget > 0 and total >= env.budget:
            return e
        updates += stats[Q_UPDATES] + stats[PLANNING_UPDATES]
        if env.update_budget > 0 and updates >= env.update_budget:
            return e
    return e_last
