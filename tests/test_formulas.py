"""Worked examples and a reference loop for formulas that once changed unnoticed (mutants that survived):
the backtracking sweep's order, no bootstrap past the goal, Dyna-2's rollouts, prioritized sweeping, the
sub-target bonus on first entry, Watkins's trace cut and Dyna-Q's planning draws. (R's gamma clip:
tests/test_sensitivities.py; the convergence streak: tests/test_convergence.py.)"""

from __future__ import annotations

import numpy as np
import pytest

from qpp.config import algorithm_config
from qpp.env import build_env
from qpp.learn import episode as ep
from qpp.learn import train
from qpp.learn.core import alloc_update, for_episode
from qpp.learn.loop import plain
from qpp.learn.pieces.backtracking import backtrack_sweep
from qpp.maps import parse_layout

ROOM = "\n".join([
    "S....#..",
    ".##..#..",
    "....##.G",
    "..#.....",
])


def update(tables, lr, eps=0.0):
    """The update (``qpp.learn.core.Update``) of plain Q-learning on `tables` with learning rate lr and epsilon eps."""
    return for_episode(alloc_update(tables, algorithm_config()), lr, eps)


def test_greedy_path_breaks_ties_by_the_lowest_action_index():
    """docs/readings.md §2: on S./.G with right and down tied at the start, the greedy path goes right (action 1)
    before down (action 2): start, (0, 1), goal."""
    from qpp.learn.core import greedy_path

    grid = parse_layout("S.\n.G", name="square")
    t = build_env(grid, algorithm_config())
    Q = np.zeros((t.n_states, t.n_actions))
    right, down = 1, 2
    Q[0, right] = Q[0, down] = 1.0
    Q[1, down] = Q[2, right] = 1.0
    out = np.zeros(8, dtype=np.int64)
    n, ok = greedy_path(Q, t.next_state, t.start, t.goal, 10, out)
    assert ok and out[:n].tolist() == [0, 1, 3]


def test_no_bootstrap_past_the_goal_even_when_its_q_is_not_zero():
    """docs/readings.md §3: the move into the goal backs up its reward alone. P's initial Q gives the goal's own
    row U(goal) = 40 (it is never acted from, so it stays): Q(2, right) = 0.5 U(2) + 0.5 * 10, no 0.95 * 40 added."""
    from qpp.learn.core import q_update, td_target

    grid = parse_layout("S..G", name="corridor4")
    algo = algorithm_config({"apf": {"enabled": True}})
    t = build_env(grid, algo)
    Q = train(algo, grid, seed=0, train_cfg={"max_episodes": 1}, convergence_cfg={"stop": False}).q_table
    assert np.all(Q[t.goal] == pytest.approx(40.0))  # U(goal) = C_sc: no attraction, no obstacle
    right = 1
    q0 = Q[2, right]
    u = update(t, 0.5)
    assert td_target(Q, u, t.goal, 10.0) == 10.0
    q_update(Q, u, 2, right, t.goal, 10.0)
    assert Q[2, right] == pytest.approx(0.5 * q0 + 5.0)


def test_backtracking_sweeps_from_the_newest_step_back():
    """B (2.1): with a memory of 3 steps the sweep runs k = 1 then k = 0, so the goal's value reaches the start
    in one sweep: Q(1, right) = 0.5 (-1 + 0.95 * 5) = 1.875, then Q(0, right) = 0.5 (-1 + 0.95 * 1.875).
    (Run k = 0 first and Q(0, right) would see Q(1, .) = 0 and get -0.5.)"""
    grid = parse_layout("S..G", name="corridor4")
    t = build_env(grid, algorithm_config())
    Q = np.zeros((t.n_states, t.n_actions))
    right = 1
    traj_s = np.array([0, 1, 2, 3])
    traj_a = np.array([right, right, right])
    traj_r = np.array([-1.0, -1.0, 10.0])
    Q[2, right] = 0.5 * 10  # the one-step update of the last step (t = 2), lr 0.5
    assert backtrack_sweep(Q, update(t, 0.5), traj_s, traj_a, traj_r, 2) == 2
    assert Q[1, right] == pytest.approx(1.875)
    assert Q[0, right] == pytest.approx(0.5 * (-1 + 0.95 * 1.875))
    assert Q[2, right] == 5.0 and np.count_nonzero(Q) == 3


def test_dyna2_rollout_ends_at_the_goal():
    """D (6.1): a rollout stops at the goal: from the cell next to it, greedy, depth 3, each of 2 rollouts makes
    one update, Q(1, right) = 1 + 0.5 (10 - 1) = 5.5, then 5.5 + 0.5 (10 - 5.5) = 7.75."""
    from qpp.learn.pieces.dyna2 import search

    grid = parse_layout("S.G", name="corridor3")
    t = build_env(grid, algorithm_config())
    Q = np.zeros((t.n_states, t.n_actions))
    Q[1] = [0, 1, 0, 0]  # greedy: right, into the goal
    n = search(Q, update(t, 0.5), t.next_state, t.reward, 1, 2, 3, np.random.default_rng(0))
    assert n == 2 and Q[1, 1] == pytest.approx(7.75)
    assert np.count_nonzero(Q) == 1


def test_prioritized_sweeping_hand_worked():
    """S&B 8.4 on S.G with a known model: the real pair (1, right) enters with priority 10; n = 1 updates it,
    Q = 5, and queues its predecessor (0, right) with priority |-1 + 0.95 * 5 - 0| = 3.75; the next real
    pair is (0, right) itself, already queued as high: its sweep updates it, Q = 0.5 * 3.75, and the queue
    is empty."""
    from qpp.learn.baselines.prioritized import alloc, learn_predecessor, sweep

    grid = parse_layout("S.G", name="corridor3")
    t = build_env(grid, algorithm_config())
    S, A = t.n_states, t.n_actions
    right = 1
    Q = np.zeros((S, A))
    sw = alloc(t, plain(algorithm_config({"model": {"kind": "prioritized", "n": 1, "theta": 1e-4}})), 10)
    m_next, m_reward, pred, pred_count, queued = sw.m_next, sw.m_reward, sw.pred, sw.pred_count, sw.queued
    for s in (0, 1):  # the model after the real steps 0 -> 1 -> 2
        learn_predecessor(m_next, pred, pred_count, s, right, s + 1)
        m_next[s, right], m_reward[s, right] = s + 1, t.reward[s, right]
    u = update(t, 0.5)
    assert sweep(Q, u, sw, 1, right) == 1
    assert Q[1, right] == 5.0 and np.count_nonzero(Q) == 1
    assert queued[0 * A + right] == pytest.approx(3.75) and np.count_nonzero(queued) == 1
    assert sweep(Q, u, sw, 0, right) == 1
    assert Q[0, right] == pytest.approx(0.5 * 3.75) and np.count_nonzero(queued) == 0


def test_prioritized_sweeping_queues_a_pair_only_if_its_priority_exceeds_theta():
    """S&B 8.4 on S.G from Q = 0: a real step's priority is |r|, so 1 for a move, 2 for a collision and 10 into the
    goal. With theta = 10 the goal step sits exactly at theta and is not queued: nothing is ever updated. With theta
    = 9.5 it is: Q(1, right) = 0.3 * 10 = 3, after which no priority exceeds 9.5 again (|10 - 3| = 7 for that step,
    |-1 + 0.95 * 3| = 1.85 for its predecessor)."""
    grid = parse_layout("S.G", name="corridor3")
    right = 1
    for theta, q_goal_step, planned in ((10.0, 0.0, 0), (9.5, 3.0, 1)):
        algo = algorithm_config({"model": {"kind": "prioritized", "n": 10, "theta": theta}})
        res = train(algo, grid, seed=0, train_cfg={"max_episodes": 3, "max_steps": 500},
                    convergence_cfg={"stop": False})
        assert res.episodes["reached_goal"].tolist() == [1, 1, 1]
        assert res.q_table[1, right] == pytest.approx(q_goal_step), theta
        assert np.count_nonzero(res.q_table) == (q_goal_step != 0.0)
        assert res.planning_updates == planned


def test_dyna2_rollouts_act_epsilon_greedily_with_the_episodes_epsilon():
    """D (6.1) on SG, one real step after 40 rollouts of depth 1 from the start, greedy action right (Q(0, right) = 1).
    Epsilon 0: every rollout goes right, Q(0, right) = 10 - 9 * 0.7^40, then the real step once more, and no other
    value moves. Epsilon 1: the rollouts act at random, so every action of the start is tried and changes (greedy
    rollouts would touch right only, and the real step one more)."""
    grid = parse_layout("SG", name="corridor2")
    right = 1
    init = np.zeros((2, 4))
    init[0, right] = 1.0
    runs = {}
    for eps in (0.0, 1.0):
        algo = algorithm_config({"dyna2": {"enabled": True, "rollouts": 40, "depth": 1},
                                 "epsilon": {"schedule": "constant", "initial": eps}})
        runs[eps] = train(algo, grid, seed=0, train_cfg={"max_episodes": 1, "max_steps": 1},
                          convergence_cfg={"stop": False}, init_q=init)
        assert runs[eps].planning_updates == 40 and runs[eps].env_steps == 1
    greedy = runs[0.0].q_table
    assert greedy[0, right] == pytest.approx(10.0 - 9.0 * 0.7 ** 41)
    assert np.count_nonzero(greedy) == 1
    assert np.all(runs[1.0].q_table[0] != init[0])


def test_the_share_set_reads_the_last_observed_reward_of_each_pair():
    """S (3.3) with the count bonus X (beta 1) on S.G, greedy right (epsilon 0, alpha 0.5): each pair's observed
    reward changes at every visit, -1 + 1/sqrt(n) and 10 + 1/sqrt(n). Episode 1: the steps give Q(0, right) =
    0.975 and Q(1, right) = 6, the SQ update (goal outward) 8.5 and 4.525. Episode 2: the steps learn from the
    second visit's rewards, and so does the SQ update over the stored chain (the last observed reward, not the
    first)."""
    grid = parse_layout("S.G", name="corridor3")
    algo = algorithm_config({"alpha": 0.5, "epsilon": {"schedule": "constant", "initial": 0.0},
                             "count_bonus": {"enabled": True, "beta": 1.0},
                             "chains": {"enabled": True, "share": True}})
    right = 1
    init = np.zeros((3, 4))
    init[0, right] = init[1, right] = 1.0
    res = []
    for episodes in (1, 2):
        res.append(train(algo, grid, seed=0, train_cfg={"max_episodes": episodes}, convergence_cfg={"stop": False},
                         init_q=init).q_table)
    assert res[0][0, right] == pytest.approx(4.525) and res[0][1, right] == pytest.approx(8.5)
    b = 1.0 / np.sqrt(2.0)
    q0 = 4.525 + 0.5 * ((-1.0 + b) + 0.95 * 8.5 - 4.525)  # the two real steps of episode 2
    q1 = 8.5 + 0.5 * ((10.0 + b) - 8.5)
    q1 += 0.5 * ((10.0 + b) - q1)  # the SQ update, goal outward
    q0 += 0.5 * ((-1.0 + b) + 0.95 * q1 - q0)
    assert res[1][1, right] == pytest.approx(q1) and res[1][0, right] == pytest.approx(q0)
    assert np.count_nonzero(res[1]) == 2


def test_count_episodes_counts_only_episodes_that_bring_a_new_start_goal_chain(monkeypatch):
    """docs/readings.md §8 epsilon.count: episodes: on S...G every goal-reaching walk yields the same start-goal
    chain, so the n passed to Eq. 8 is 1 from the first goal-reaching episode on (counting every goal-reaching
    episode would give 1, 2, 3, ...)."""
    from qpp.learn.pieces import pathnum

    seen = []
    real = pathnum.path_number_update

    def update(cfg, previous, n_paths, episode):
        seen.append(n_paths)
        return real(cfg, previous, n_paths, episode)

    monkeypatch.setattr(pathnum, "path_number_update", update)
    grid = parse_layout("S...G", name="corridor5")
    algo = algorithm_config({"epsilon": {"schedule": "pathnum", "count": "episodes"}})
    res = train(algo, grid, seed=0, train_cfg={"max_episodes": 20}, convergence_cfg={"stop": False})
    reached = res.episodes["reached_goal"].astype(bool)  # n after episodes 1..20
    assert reached.sum() >= 10
    assert seen == np.maximum.accumulate(reached).astype(int).tolist()


def episode_groups(tables, max_steps, bonus):
    """``episode.run_episode``'s env, pieces and memory for plain one-step Q-learning (every other switch off)
    with the sub-target bonus table `bonus` in force."""
    algo = plain(algorithm_config({"subtargets": {"enabled": True}}))
    pieces = ep.alloc_pieces(tables, algo, max_steps)
    pieces.subtargets.table[:] = bonus
    pieces.subtargets.live[0] = True
    return ep.alloc_env(tables, max_steps, 0), pieces, ep.alloc_memory(tables, max_steps, 1)


def test_subtarget_bonus_is_paid_on_the_first_entry_in_each_episode():
    """T (3.4, Eq. 3): a random walk on S...G with a hand-made bonus table (0.5 at cell 1, 0.25 at cell 2) earns
    each bonus once an episode, on the step that first enters the cell, although it enters them many times;
    the next episode pays them again."""
    grid = parse_layout("S...G", name="corridor5")
    t = build_env(grid, algorithm_config())
    bonus = np.array([0.0, 0.5, 0.25, 0.0, 0.0])
    rng = np.random.default_rng(1)
    Q = np.zeros((t.n_states, t.n_actions))
    max_steps = 200
    env, pieces, mem = episode_groups(t, max_steps, bonus)
    for _ in range(2):
        ret = ep.run_episode(Q, rng, env, update(t, 0.1, 1.0), pieces, mem)
        w = mem._asdict()
        steps = int(w["stats"][ep.STEPS])
        assert w["stats"][ep.REACHED] == 1
        s, a, r = w["traj_s"][: steps + 1], w["traj_a"][:steps], w["traj_r"][:steps]
        entered = s[1:]
        for cell in (1, 2):  # entered again and again from another cell: the bonus could repeat
            assert np.count_nonzero((entered == cell) & (s[:-1] != cell)) >= 3
        first = {cell: int(np.flatnonzero(entered == cell)[0]) for cell in (1, 2)}
        expected = t.reward[s[:-1], a].copy()
        for cell, k in first.items():
            expected[k] += bonus[cell]
        assert r.tolist() == expected.tolist()
        assert ret == pytest.approx(expected.sum())


def epsilon_greedy_python(Q, rand, n_actions):
    """act(s, eps): the kernels' epsilon-greedy choice (``qpp.learn.core``) in plain Python: one draw u, the
    exploring action floor(u / eps * A) when u < eps, else the greedy one, one more draw to break a tie."""

    def act(s, eps):
        u = rand()
        if u < eps:
            return min(int(u / eps * n_actions), n_actions - 1)
        best = max(Q[s])
        ties = [i for i in range(n_actions) if Q[s][i] == best]
        return ties[0] if len(ties) == 1 else ties[min(int(rand() * len(ties)), len(ties) - 1)]

    return act


def watkins_python(tables, seed: int, episodes: int, max_steps: int, alpha: float, lam: float):
    """Watkins's Q(lambda) with replacing traces, Sutton & Barto (2nd ed.) 12.10, in plain Python.

    epsilon = 1 / episode, actions drawn as the kernels draw them. Returns (Q, steps per episode).
    """
    rng = np.random.default_rng(seed)
    next_state, reward, gamma = tables.next_state.tolist(), tables.reward.tolist(), tables.gamma.tolist()
    goal = tables.goal
    Q = [[0.0] * tables.n_actions for _ in range(tables.n_states)]
    act = epsilon_greedy_python(Q, rng.random, tables.n_actions)
    steps_per_episode = []
    for e in range(1, episodes + 1):
        eps = 1.0 / e
        z: dict[tuple[int, int], float] = {}
        s = tables.start
        a = act(s, eps)
        t = 0
        while t < max_steps:
            s2, r = next_state[s][a], reward[s][a]
            if s2 == goal:
                a2, delta, greedy = 0, r - Q[s][a], False
            else:
                a2 = act(s2, eps)
                best = max(Q[s2])
                delta = r + gamma[s2] * best - Q[s][a]
                greedy = Q[s2][a2] == best  # A' ties for the max: A* = A'
            z[(s, a)] = 1.0
            for (i, j), trace in z.items():
                Q[i][j] += alpha * delta * trace
            decay = gamma[s2] * lam
            z = {key: trace * decay for key, trace in z.items()} if greedy else {}
            t += 1
            s, a = s2, a2
            if s2 == goal:
                break
        steps_per_episode.append(t)
    return np.array(Q), steps_per_episode


def episodes_python(tables, seed: int, episodes: int, max_steps: int, learn):
    """The kernels' episode loop in plain Python: epsilon = 1 / episode, actions drawn as the kernels draw them
    (`epsilon_greedy_python`), ``learn(Q, s, a, s2, r, eps, rand)`` after each real step (its own draws from the
    same generator), an episode ending at the goal or after `max_steps`. Returns (Q, steps per episode)."""
    rand = np.random.default_rng(seed).random
    next_state, reward = tables.next_state.tolist(), tables.reward.tolist()
    Q = [[0.0] * tables.n_actions for _ in range(tables.n_states)]
    act = epsilon_greedy_python(Q, rand, tables.n_actions)
    steps_per_episode = []
    for e in range(1, episodes + 1):
        eps = 1.0 / e
        s, t = tables.start, 0
        while t < max_steps:
            a = act(s, eps)
            s2, r = next_state[s][a], reward[s][a]
            learn(Q, s, a, s2, r, eps, rand)
            t += 1
            s = s2
            if s2 == tables.goal:
                break
        steps_per_episode.append(t)
    return np.array(Q), steps_per_episode


def dynaq_python(tables, seed: int, episodes: int, max_steps: int, alpha: float, n: int):
    """Tabular Dyna-Q, Sutton & Barto (2nd ed.) 8.2, in plain Python: after each real step's update the model
    records (s, a) -> (r, s'), then n updates on observed pairs drawn uniformly (one draw each). epsilon =
    1 / episode. Returns (Q, steps per episode)."""
    gamma, goal = tables.gamma.tolist(), tables.goal
    model: dict[tuple[int, int], tuple[int, float]] = {}
    observed: list[tuple[int, int]] = []  # in order of first observation

    def update(Q, s, a, s2, r):
        target = r if s2 == goal else r + gamma[s2] * max(Q[s2])
        Q[s][a] += alpha * (target - Q[s][a])

    def learn(Q, s, a, s2, r, eps, rand):
        update(Q, s, a, s2, r)
        if (s, a) not in model:
            observed.append((s, a))
        model[(s, a)] = (s2, r)
        for _ in range(n):
            ps, pa = observed[min(int(rand() * len(observed)), len(observed) - 1)]
            update(Q, ps, pa, *model[(ps, pa)])

    return episodes_python(tables, seed, episodes, max_steps, learn)


def test_dynaq_kernel_equals_plain_python_dyna_q():
    """The Dyna-Q kernel gives bit-identical Q tables and steps to the plain-Python Dyna-Q on the same seed:
    every observed pair, the newest included, is drawn for planning with probability 1 / (pairs observed)."""
    grid = parse_layout(ROOM, name="room")
    algo = algorithm_config({"model": {"kind": "dynaq", "n": 5}})
    tables = build_env(grid, algo)
    res = train(algo, grid, seed=4, train_cfg={"max_episodes": 25, "max_steps": 400},
                convergence_cfg={"stop": False})
    q_ref, steps_ref = dynaq_python(tables, seed=4, episodes=25, max_steps=400, alpha=0.3, n=5)
    assert res.episodes["steps"].astype(int).tolist() == steps_ref
    assert np.array_equal(res.q_table, q_ref)


@pytest.mark.parametrize("lam", [0.9, 0.5])
def test_watkins_kernel_equals_plain_python_q_lambda(lam):
    """The Q(lambda) kernel gives bit-identical Q tables and steps to the plain-Python Watkins loop on the same
    seed: traces decay by gamma lambda after a greedy action and are cut after an exploratory one."""
    grid = parse_layout(ROOM, name="room")
    algo = algorithm_config({"traces": {"enabled": True, "lam": lam}})
    tables = build_env(grid, algo)
    res = train(algo, grid, seed=11, train_cfg={"max_episodes": 30, "max_steps": 400},
                convergence_cfg={"stop": False})
    q_ref, steps_ref = watkins_python(tables, seed=11, episodes=30, max_steps=400, alpha=0.3, lam=lam)
    assert res.episodes["steps"].astype(int).tolist() == steps_ref
    assert np.array_equal(res.q_table, q_ref)
