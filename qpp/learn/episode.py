"""One real episode in a single numba kernel: the training loop every variant shares.

A variant differs from its baseline only in the pieces it switches on; each piece is a small kernel in its
own module (backtracking, dyna2, dynaq, prioritized, watkins) called from here, and the episode-level
pieces (chains, sub-targets, path-number epsilon) run between episodes in ``qpp.learn.loop``.

Per step: [D: Search(s)] -> epsilon-greedy action -> table lookup of successor and reward [T: + sub-target
bonus on the first entry of a sub-target in this episode] -> the variant's update -> [B: backtracking
sweep] -> [Dyna-Q: model + n planning updates]. The episode ends at the goal (terminated) or after
`max_steps` steps (truncated, never treated as terminal).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from qpp.learn import backtracking, convergence, dyna2, dynaq, learning_rate, pathnum, prioritized, watkins
from qpp.learn.core import break_tie, epsilon_greedy, q_update

MODEL_NONE = 0
MODEL_DYNAQ = 1
MODEL_PRIORITIZED = 2

# stats array written by run_episode
STEPS, REACHED, Q_UPDATES, PLANNING_UPDATES = 0, 1, 2, 3


@njit(cache=True)
def run_episode(Q, next_state, reward, gamma, start, goal, max_steps, eps, lr, rng,
                bonus, has_bonus, bt_mode, d2_rollouts, d2_depth,
                model_kind, model_n, theta, m_next, m_reward, obs_list, obs_count,
                pred, pred_count, heap_p, heap_i, heap_size, queued,
                lam, tr_idx, tr_val, tr_pos, tr_count,
                traj_s, traj_a, traj_r, obs_reward, stats):
    """Run one episode in place on Q; returns its return. traj_* receive the trajectory (traj_s[T] = last state)."""
    s = start
    ret = 0.0
    q_up = 0
    plan_up = 0
    reached = False
    seen = np.zeros(bonus.shape[0] if has_bonus else 1, dtype=np.bool_)
    pending = -1
    if lam >= 0.0:
        watkins.clear(tr_idx, tr_pos, tr_count)
        pending, ties = epsilon_greedy(Q, s, eps, rng.random())
        if ties > 1:
            pending = break_tie(Q, s, rng.random())
    t = 0
    while t < max_steps:
        if d2_rollouts > 0:
            plan_up += dyna2.search(Q, next_state, reward, gamma, goal, s, d2_rollouts, d2_depth, eps, lr, rng)
        if pending >= 0:
            a = pending
        else:
            a, ties = epsilon_greedy(Q, s, eps, rng.random())
            if ties > 1:
                a = break_tie(Q, s, rng.random())
        s2 = next_state[s, a]
        r = reward[s, a]
        if has_bonus and bonus[s2] > 0.0 and not seen[s2]:
            r += bonus[s2]
            seen[s2] = True
        traj_s[t] = s
        traj_a[t] = a
        traj_r[t] = r
        obs_reward[s, a] = r
        ret += r
        if lam >= 0.0:
            pending = 0
            if s2 != goal:
                pending, ties = epsilon_greedy(Q, s2, eps, rng.random())
                if ties > 1:
                    pending = break_tie(Q, s2, rng.random())
            q_up += watkins.trace_step(Q, tr_idx, tr_val, tr_pos, tr_count, s, a, s2, pending, r,
                                       gamma, goal, lr, lam)
        elif model_kind == MODEL_PRIORITIZED:
            prioritized.learn_predecessor(m_next, pred, pred_count, s, a, s2)
            m_next[s, a] = s2
            m_reward[s, a] = r
            plan_up += prioritized.sweep(Q, m_next, m_reward, pred, pred_count, heap_p, heap_i, heap_size,
                                         queued, s, a, model_n, theta, gamma, goal, lr)
        else:
            q_update(Q, s, a, s2, r, gamma, goal, lr)
            q_up += 1
            if bt_mode == backtracking.STEP:
                q_up += backtracking.backtrack_sweep(Q, traj_s, traj_a, traj_r, t, gamma, goal, lr)
            if model_kind == MODEL_DYNAQ:
                dynaq.observe(m_next, m_reward, obs_list, obs_count, s, a, s2, r)
                plan_up += dynaq.plan(Q, m_next, m_reward, obs_list, obs_count, model_n, gamma, goal, lr, rng)
        t += 1
        s = s2
        if s2 == goal:
            reached = True
            break
    traj_s[t] = s
    if bt_mode == backtracking.EPISODE:
        q_up += backtracking.backtrack_sweep(Q, traj_s, traj_a, traj_r, t, gamma, goal, lr)
    stats[STEPS] = t
    stats[REACHED] = 1 if reached else 0
    stats[Q_UPDATES] = q_up
    stats[PLANNING_UPDATES] = plan_up
    return ret


# record rows written by run_block (the order of qpp.learn.loop.RECORD_FIELDS)
(R_EPISODE, R_STEPS, R_RETURN, R_EPSILON, R_LR, R_Q_UPDATES, R_PLANNING, R_GREEDY, R_REACHED,
 R_SHARE_SIZE, R_SHARE_LENGTH, R_SUBTARGETS) = range(12)


@njit(cache=True)
def run_block(e_first, e_last, lr_mode, alpha, lambda_a, eps_mode, eps_initial, eps_given, patience, stop,
              judge, budget, steps_before, width, metric, optimal, Q, next_state, reward, gamma, start, goal, max_steps, rng,
              bonus, has_bonus, bt_mode, d2_rollouts, d2_depth,
              model_kind, model_n, theta, m_next, m_reward, obs_list, obs_count,
              pred, pred_count, heap_p, heap_i, heap_size, queued,
              lam, tr_idx, tr_val, tr_pos, tr_count,
              traj_s, traj_a, traj_r, obs_reward, stats, rec, path_buf, prev_path, conv):
    """Episodes e_first..e_last with their schedules and records; returns the last episode run.

    With `judge` the greedy path and convergence follow each episode here (variants without episode-level
    Python pieces run whole in one call, stopping when `stop` and ``convergence.stopped``); without it the
    caller does its share-set work first and then calls ``convergence.after_episode`` itself (`width`,
    `metric` and `optimal` are its path-cost arguments). `budget` > 0 stops after
    the episode at which the run's environment steps (`steps_before` of the episodes before e_first,
    plus these) reach it.
    """
    total = steps_before
    for e in range(e_first, e_last + 1):
        lr = learning_rate.rate(lr_mode, alpha, lambda_a, e)
        eps = pathnum.scheduled(eps_mode, eps_initial, e, eps_given)
        ret = run_episode(Q, next_state, reward, gamma, start, goal, max_steps, eps, lr, rng,
                          bonus, has_bonus, bt_mode, d2_rollouts, d2_depth,
                          model_kind, model_n, theta, m_next, m_reward, obs_list, obs_count,
                          pred, pred_count, heap_p, heap_i, heap_size, queued,
                          lam, tr_idx, tr_val, tr_pos, tr_count,
                          traj_s, traj_a, traj_r, obs_reward, stats)
        i = e - 1
        rec[R_EPISODE, i] = e
        rec[R_STEPS, i] = stats[STEPS]
        rec[R_RETURN, i] = ret
        rec[R_EPSILON, i] = eps
        rec[R_LR, i] = lr
        rec[R_Q_UPDATES, i] = stats[Q_UPDATES]
        rec[R_PLANNING, i] = stats[PLANNING_UPDATES]
        rec[R_REACHED, i] = stats[REACHED]
        if judge:
            rec[R_GREEDY, i] = convergence.after_episode(Q, next_state, start, goal, max_steps, path_buf,
                                                         prev_path, conv, e, patience, width, metric, optimal)
            if stop and convergence.stopped(conv):
                return e
        total += stats[STEPS]
        if budget > 0 and total >= budget:
            return e
    return e_last
