"""Tabular MDPs: construction, validation, constructors, simulator, exact solvers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import rewardlab as rl
from rewardlab.errors import (
    ConvergenceError,
    EnvInterfaceError,
    InvalidParameterError,
    NonFiniteRewardError,
)
from rewardlab.mdp import (
    TabularMDP,
    from_gymnasium,
    gridworld,
    optimal_action_sets,
    policy_evaluation,
    q_values,
    random_mdp,
    value_iteration,
)

FROZEN_4X4 = ["SFFF", "FHFH", "FFFH", "HFFG"]


def two_state(gamma: float = 0.9) -> TabularMDP:
    """State 0: action 0 stays (reward 0), action 1 goes to terminal state 1 (reward 1)."""
    p = np.zeros((2, 2, 2))
    p[0, 0, 0] = p[0, 1, 1] = 1.0
    p[1, :, 1] = 1.0
    return TabularMDP(p, [[0.0, 1.0], [0.0, 0.0]], gamma, terminal=[1])


def dense_value_iteration(p: np.ndarray, r: np.ndarray, gamma: float, n: int) -> np.ndarray:
    """Independent reference: dense Bellman backups with R(s, a, s')."""
    v = np.zeros(p.shape[0])
    for _ in range(n):
        v = np.einsum("sat,sat->sa", p, r + gamma * v[None, None, :]).max(axis=1)
    return v


# ------------------------------------------------------------------------------------ construction
def test_sparse_and_dense_inputs_agree() -> None:
    rng = np.random.default_rng(0)
    p = rng.random((4, 3, 4))
    p /= p.sum(axis=2, keepdims=True)
    r = rng.normal(size=(4, 3, 4))
    a = TabularMDP(p, r, 0.9)
    b = TabularMDP(sp.csr_matrix(p.reshape(12, 4)), sp.csr_matrix(r.reshape(12, 4)), 0.9)
    np.testing.assert_allclose(a.expected_reward, (p * r).sum(axis=2))
    np.testing.assert_allclose(a.expected_reward, b.expected_reward)
    np.testing.assert_allclose(a.dense_transitions(), p)
    np.testing.assert_allclose(a.dense_reward(), r)
    assert a.transitions.shape == (12, 4) and a.n_transitions == 48
    assert a.has_transition_reward


def test_duplicates_are_summed_and_rows_renormalized() -> None:
    rows = np.array([0, 0, 1])
    cols = np.array([1, 1, 1])
    m = sp.coo_matrix((np.array([0.5, 0.5 + 1e-10, 1.0]), (rows, cols)), shape=(2, 2))
    mdp = TabularMDP(m, np.zeros((2, 1)), 0.9)
    assert mdp.n_transitions == 2
    np.testing.assert_allclose(np.asarray(mdp.transitions.sum(axis=1)).ravel(), 1.0, atol=1e-15)


@pytest.mark.parametrize(
    ("bad", "match"),
    [
        ("sum", r"state 1, action 0 sum to 0\.5"),
        ("negative", r"negative transition probability -0\.5 for P\(s'=0\|state 0, action 1\)"),
        ("nan", r"is nan"),
        ("shape", r"shape \(S, A, S\)"),
    ],
)
def test_invalid_transitions_name_the_state_and_action(bad: str, match: str) -> None:
    p = np.zeros((2, 2, 2))
    p[:, :, 1] = 1.0
    if bad == "sum":
        p[1, 0, 1] = 0.5
    elif bad == "negative":
        p[0, 1] = [-0.5, 1.5]
    elif bad == "nan":
        p[0, 0, 0] = np.nan
    elif bad == "shape":
        p = p[:, :, :1]
    with pytest.raises(InvalidParameterError, match=match):
        TabularMDP(p, np.zeros((2, 2)), 0.9)


def test_terminal_must_be_absorbing_or_absorbed() -> None:
    p = np.zeros((2, 1, 2))
    p[:, 0, 0] = 1.0  # state 1 moves to 0: not absorbing
    with pytest.raises(InvalidParameterError, match=r"terminal state 1 is not absorbing: action 0"):
        TabularMDP(p, np.zeros((2, 1)), 0.9, terminal=[1])
    mdp = TabularMDP(p, np.ones((2, 1)), 0.9, terminal=[1], absorb_terminal=True)
    np.testing.assert_allclose(mdp.dense_transitions()[1, 0], [0.0, 1.0])
    assert mdp.expected_reward.tolist() == [[1.0], [0.0]]  # no reward out of a terminal state
    np.testing.assert_allclose(mdp.initial, [1.0, 0.0])  # uniform over non-terminal states


def test_reward_validation() -> None:
    p = np.zeros((2, 1, 2))
    p[:, 0, 1] = 1.0
    with pytest.raises(NonFiniteRewardError, match=r"r\(s=1, a=0\) is inf"):
        TabularMDP(p, [[0.0], [np.inf]], 0.9)
    with pytest.raises(InvalidParameterError, match=r"got shape \(3,\)"):
        TabularMDP(p, [0.0, 1.0, 2.0], 0.9)
    with pytest.raises(InvalidParameterError, match="gamma must be in"):
        TabularMDP(p, np.zeros((2, 1)), 1.5)
    with pytest.raises(InvalidParameterError, match=r"initial sums to 2\.0"):
        TabularMDP(p, np.zeros((2, 1)), 0.9, initial=[1.0, 1.0])


def test_with_reward_gamma_and_views_share_transitions() -> None:
    mdp = two_state()
    other = mdp.with_reward(np.array([[2.0, 3.0], [9.0, 9.0]]))
    assert other.transitions is mdp.transitions
    assert other.expected_reward.tolist() == [[2.0, 3.0], [0.0, 0.0]]
    assert mdp.with_gamma(0.5).gamma == 0.5 and mdp.gamma == 0.9
    aligned = other.with_reward(np.arange(mdp.n_transitions, dtype=float))
    np.testing.assert_allclose(aligned.transition_reward[:2], [0.0, 1.0])
    with pytest.raises(InvalidParameterError, match="max_bytes"):
        mdp.dense_transitions(max_bytes=8)
    assert not mdp.expected_reward.flags.writeable


# ---------------------------------------------------------------------------------- constructors
def test_frozenlake_8x8_value_matches_independent_dense_computation() -> None:
    env = gym.make("FrozenLake-v1", map_name="8x8", is_slippery=True)
    mdp = from_gymnasium(env, gamma=0.99)
    assert mdp.n_states == 64 and mdp.n_actions == 4
    desc = np.asarray(env.unwrapped.desc).astype(str).ravel()  # type: ignore[attr-defined]
    assert np.array_equal(np.flatnonzero(mdp.terminal), np.flatnonzero(np.isin(desc, ["H", "G"])))
    # independent model: FrozenLake's rules written out densely (1/3 intended, 1/3 each side)
    moves = [(0, -1), (1, 0), (0, 1), (-1, 0)]
    p = np.zeros((64, 4, 64))
    r = np.zeros((64, 4, 64))
    for s in range(64):
        if desc[s] in "HG":
            p[s, :, s] = 1.0
            continue
        row, col = divmod(s, 8)
        for a in range(4):
            for b in ((a - 1) % 4, a, (a + 1) % 4):
                nr = min(max(row + moves[b][0], 0), 7)
                nc = min(max(col + moves[b][1], 0), 7)
                p[s, a, nr * 8 + nc] += 1.0 / 3.0
                r[s, a, nr * 8 + nc] = float(desc[nr * 8 + nc] == "G")
    v_ref = dense_value_iteration(p, r, 0.99, 3000)
    res = value_iteration(mdp, epsilon=1e-10)
    assert res.values[0] == pytest.approx(v_ref[0], abs=1e-9)
    assert res.values[0] == pytest.approx(0.41464036, abs=1e-7)
    np.testing.assert_allclose(res.values, v_ref, atol=1e-9)
    assert res.error_bound < 1e-10


def test_from_gymnasium_env_id_cliffwalking_and_taxi() -> None:
    cliff = from_gymnasium("CliffWalking-v1", gamma=0.99)
    assert cliff.n_states == 48 and np.flatnonzero(cliff.terminal).tolist() == [47]
    v = value_iteration(cliff).values
    # the optimal path from the start (36) walks along the cliff: 13 steps of -1
    assert v[36] == pytest.approx(-sum(0.99**t for t in range(13)), abs=1e-7)
    taxi = from_gymnasium("Taxi-v4", gamma=0.99)
    assert taxi.n_states == 500 and taxi.n_actions == 6 and int(taxi.terminal.sum()) == 4
    assert value_iteration(taxi).converged
    with pytest.raises(InvalidParameterError, match="only used when env is an env id"):
        from_gymnasium(gym.make("CliffWalking-v1"), gamma=0.9, foo=1)
    with pytest.raises(EnvInterfaceError, match="no tabular model"):
        from_gymnasium(gym.make("CartPole-v1"), gamma=0.9)


def test_gridworld_reproduces_frozenlake() -> None:
    grid = gridworld(FROZEN_4X4, gamma=0.99, slip=2 / 3)
    env = from_gymnasium(gym.make("FrozenLake-v1", is_slippery=True), gamma=0.99)
    np.testing.assert_allclose(grid.dense_transitions(), env.dense_transitions(), atol=1e-12)
    np.testing.assert_allclose(grid.dense_reward(), env.dense_reward())
    np.testing.assert_array_equal(grid.terminal, env.terminal)
    np.testing.assert_allclose(grid.initial, env.initial)


def test_gridworld_walls_rewards_and_errors() -> None:
    mdp = gridworld(["S#G", "..H"], gamma=0.9, rewards={"G": 1.0, "H": -1.0}, step_reward=-0.1)
    # states (row-major, walls skipped): 0=S(0,0) 1=G(0,2) 2=(1,0) 3=(1,1) 4=H(1,2)
    assert mdp.meta["coords"].tolist() == [[0, 0], [0, 2], [1, 0], [1, 1], [1, 2]]
    dense_p, dense_r = mdp.dense_transitions(), mdp.dense_reward()
    assert dense_p[0, 2, 0] == 1.0  # right from S bumps into the wall
    assert dense_r[3, 2, 4] == pytest.approx(-1.1)  # entering H
    assert dense_r[3, 3, 3] == pytest.approx(-0.1)  # up from (1,1) hits the wall
    with pytest.raises(InvalidParameterError, match=r"unknown map character '\?' at row 0"):
        gridworld(["S?G"], gamma=0.9)
    with pytest.raises(InvalidParameterError, match="same length"):
        gridworld(["S.G", "."], gamma=0.9)


def test_random_mdp_is_valid_and_deterministic() -> None:
    a = random_mdp(50, 3, 4, seed=1, n_terminal=2, transition_rewards=True)
    b = random_mdp(50, 3, 4, seed=1, n_terminal=2, transition_rewards=True)
    assert a.n_transitions == 48 * 3 * 4 + 2 * 3
    np.testing.assert_array_equal(a.transitions.indices, b.transitions.indices)
    np.testing.assert_array_equal(a.transition_reward, b.transition_reward)
    lengths = np.diff(a.transitions.indptr)[: 48 * 3]
    assert np.all(lengths == 4)  # distinct successors
    with pytest.raises(InvalidParameterError, match="exceeds n_states"):
        random_mdp(3, 2, 5, seed=0)


def test_sample_next_matches_probabilities() -> None:
    mdp = random_mdp(20, 2, 5, seed=3)
    rng = np.random.default_rng(0)
    n = 200_000
    states = np.full(n, 7)
    actions = np.ones(n, dtype=int)
    nxt, rew, term = mdp.sample_step(states, actions, rng)
    row = mdp.transitions[7 * 2 + 1]
    freq = np.bincount(nxt, minlength=20)[row.indices] / n
    np.testing.assert_allclose(freq, row.data, atol=4 * np.sqrt(0.25 / n))
    assert np.all(np.isin(nxt, row.indices)) and not term.any()
    np.testing.assert_allclose(rew, mdp.expected_reward[7, 1])
    grid = mdp.sample_next(np.arange(20).repeat(2).reshape(20, 2), np.zeros((20, 2), int), rng)
    assert grid.shape == (20, 2)
    with pytest.raises(InvalidParameterError, match="state 20 is out of range"):
        mdp.sample_next([20], [0], rng)


# -------------------------------------------------------------------------------------- solvers
def test_value_iteration_hand_computed() -> None:
    res = value_iteration(two_state(0.9))
    assert res.policy.tolist() == [1, 0]
    assert res.values[0] == pytest.approx(1.0, abs=1e-8)
    np.testing.assert_allclose(res.q[0], [0.9, 1.0], atol=1e-8)
    assert res.converged and res.iterations <= 3


def exact_optimum(mdp: TabularMDP) -> np.ndarray:
    """Policy iteration with exact linear solves: V* to rounding."""
    pi = np.zeros(mdp.n_states, dtype=np.int64)
    for _ in range(100):
        v = policy_evaluation(mdp, pi, method="direct")
        q = q_values(mdp, v)
        new = np.where(q[np.arange(mdp.n_states), pi] >= q.max(axis=1) - 1e-12, pi, q.argmax(1))
        if np.array_equal(new, pi):
            return v
        pi = new
    raise AssertionError("policy iteration did not converge")


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n_states=st.integers(2, 12),
    n_actions=st.integers(1, 4),
    gamma=st.sampled_from([0.0, 0.5, 0.9, 0.99]),
    epsilon=st.sampled_from([1e-2, 1e-5, 1e-9]),
)
def test_value_iteration_guarantee_holds(
    seed: int, n_states: int, n_actions: int, gamma: float, epsilon: float
) -> None:
    mdp = random_mdp(n_states, n_actions, min(3, n_states), seed=seed, gamma=gamma)
    res = value_iteration(mdp, epsilon=epsilon)
    v_star = exact_optimum(mdp)
    err = np.max(np.abs(res.values - v_star))
    slack = 1e-12 * max(1.0, float(np.max(np.abs(v_star))))  # rounding of both computations
    assert err <= res.error_bound + slack  # the bound can be tight: 2-state MDPs reach it
    assert err < epsilon / 2 + slack
    v_greedy = policy_evaluation(mdp, res.policy, method="direct")
    assert np.max(v_star - v_greedy) < epsilon + slack  # the greedy policy is ε-optimal


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), gamma=st.sampled_from([0.5, 0.95]))
def test_policy_evaluation_methods_agree_for_stochastic_policies(seed: int, gamma: float) -> None:
    mdp = random_mdp(15, 3, 4, seed=seed, gamma=gamma, n_terminal=2, transition_rewards=True)
    pi = np.random.default_rng(seed).dirichlet(np.ones(3), size=15)
    direct = policy_evaluation(mdp, pi, method="direct")
    iterative = policy_evaluation(mdp, pi, method="iterative", epsilon=1e-12)
    np.testing.assert_allclose(direct, iterative, atol=1e-10)
    assert np.all(direct[mdp.terminal] == 0.0)
    # Bellman equation of the policy
    q = q_values(mdp, direct)
    np.testing.assert_allclose((pi * q).sum(axis=1)[~mdp.terminal], direct[~mdp.terminal])


def test_optimal_action_sets_tolerance() -> None:
    q = np.array([[1.0, 1.0 - 1e-9, 0.5], [0.0, 0.0, 0.0]])
    assert optimal_action_sets(q, tol=1e-6).tolist() == [[True, True, False], [True] * 3]
    assert optimal_action_sets(q, tol=1e-12).tolist()[0] == [True, False, False]


def test_gamma_one_needs_reachable_terminals_and_detects_positive_cycles() -> None:
    p = np.zeros((2, 1, 2))
    p[0, 0, 0] = p[1, 0, 1] = 1.0
    with pytest.raises(InvalidParameterError, match="needs terminal states"):
        value_iteration(TabularMDP(p, np.zeros((2, 1)), 1.0))
    with pytest.raises(InvalidParameterError, match=r"1 state\(s\) cannot \(e\.g\. \[0\]\)"):
        value_iteration(TabularMDP(p, np.zeros((2, 1)), 1.0, terminal=[1]))
    # state 0: stay with reward +1 (a positive cycle) or leave to the terminal state
    loop = np.zeros((2, 2, 2))
    loop[0, 0, 0] = loop[0, 1, 1] = loop[1, :, 1] = 1.0
    mdp = TabularMDP(loop, [[1.0, 0.0], [0.0, 0.0]], 1.0, terminal=[1])
    with pytest.raises(ConvergenceError, match="positive-reward cycle"):
        value_iteration(mdp, max_iter=500)
    # without the cycle γ = 1 converges, and the greedy policy terminates
    ok = mdp.with_reward([[0.0, 2.0], [0.0, 0.0]])
    res = value_iteration(ok)
    assert res.values[0] == pytest.approx(2.0) and res.policy[0] == 1
    with pytest.raises(InvalidParameterError, match="never reaches a terminal state"):
        policy_evaluation(mdp, np.array([0, 0]))


def test_gamma_one_greedy_policy_is_proper_with_zero_reward_loops() -> None:
    mdp = gridworld(["S..G"], gamma=1.0)  # bumping a wall ties the optimum at γ = 1
    res = value_iteration(mdp)
    np.testing.assert_allclose(res.values[:3], 1.0)
    assert res.policy[:3].tolist() == [2, 2, 2]
    assert policy_evaluation(mdp, res.policy)[0] == pytest.approx(1.0)


def test_max_iter_cap_raises_with_the_numbers() -> None:
    mdp = random_mdp(10, 2, 3, seed=0, gamma=0.99)
    with pytest.raises(ConvergenceError, match=r"max_iter=5 backups .* threshold"):
        value_iteration(mdp, epsilon=1e-9, max_iter=5)
    with pytest.raises(InvalidParameterError, match="epsilon must be a number > 0, got 0"):
        value_iteration(mdp, epsilon=0)


def test_top_level_namespace() -> None:
    assert rl.mdp.TabularMDP is TabularMDP
    assert "mdp" in rl.__all__ and "verify" in rl.__all__ and "epic_distance" in rl.__all__


def test_pymdptoolbox_agrees() -> None:
    mdptoolbox = pytest.importorskip("mdptoolbox.mdp")
    mdp = random_mdp(30, 3, 4, seed=5, gamma=0.9)
    p = mdp.dense_transitions().transpose(1, 0, 2)  # (A, S, S)
    vi = mdptoolbox.ValueIteration(p, mdp.expected_reward, 0.9, epsilon=1e-10, max_iter=10_000)
    vi.run()
    ours = value_iteration(mdp, epsilon=1e-10)
    assert list(vi.policy) == ours.policy.tolist()
    # its value iteration stops on the span of V_k+1 − V_k: its values are off by a constant
    offset = np.asarray(vi.V) - ours.values
    np.testing.assert_allclose(offset, offset.mean(), atol=1e-8)
    pi = mdptoolbox.PolicyIteration(p, mdp.expected_reward, 0.9)
    pi.run()
    np.testing.assert_allclose(np.asarray(pi.V), ours.values, atol=1e-8)
