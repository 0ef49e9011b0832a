"""Look-ahead advice: the formula by hand, the corrected greedy action, and the exact tabular
check that the corrected policy keeps the optimum while the uncorrected one need not."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rewardlab as rl
from rewardlab.errors import EnvInterfaceError, InvalidParameterError, TermShapeError
from rewardlab.mdp import TabularMDP, policy_evaluation, q_values, random_mdp, value_iteration
from rewardlab.shaping import StateActionTable, advice_reward, corrected_greedy
from rewardlab.verify import advice_invariance, shaped_policy_q, shaped_q_iteration


def test_formula_by_hand():
    # 0.99·(−0.5) − (−1.0) = 0.505, not 0.495
    assert advice_reward(-1.0, -0.5, False, 0.99) == pytest.approx(0.505, abs=1e-15)
    assert advice_reward(-1.0, -0.5, True, 0.99) == 1.0  # Φ(s', a') = 0 at termination
    f = advice_reward(np.array([2.0, 2.0]), np.array([np.inf, 1.0]), np.array([True, False]), 0.5)
    assert f.tolist() == [-2.0, -1.5]  # a non-finite terminal potential does not leak


def test_look_ahead_constructor_and_table():
    advice = rl.PotentialShaping.look_ahead([[0.0, 1.0], [2.0, 4.0]], gamma=0.9)
    assert isinstance(advice, rl.LookAheadAdvice)
    f = advice.shaping(
        np.array([0, 1]),
        np.array([1, 0]),
        np.array([1, 1]),
        np.array([1, 1]),
        terminated=np.array([False, True]),
    )
    assert f.tolist() == pytest.approx([0.9 * 4.0 - 1.0, -2.0])
    assert advice.action_potentials(np.array([1, 0]), 2).tolist() == [[2.0, 4.0], [0.0, 1.0]]
    # Q_shaped = [[1.0, 0.0]] at state 1: corrected 1.0 + 2 < 0.0 + 4 picks action 1
    assert advice.act(np.array([[1.0, 0.0]]), np.array([1])).tolist() == [1]


def test_corrected_greedy_ties_and_shapes():
    assert corrected_greedy([[0.0, 0.0]], [[1.0, 1.0]]).tolist() == [0]
    with pytest.raises(TermShapeError, match="same shape"):
        corrected_greedy([[0.0, 0.0]], [[1.0]])


def test_bad_potentials():
    with pytest.raises(InvalidParameterError, match=r"values\[1, 0\]"):
        StateActionTable([[0.0, 1.0], [np.nan, 0.0]])
    with pytest.raises(EnvInterfaceError, match="action of env 1 is 5"):
        StateActionTable([[0.0, 1.0]])(np.array([0, 0]), np.array([0, 5]))
    advice = rl.LookAheadAdvice(lambda obs, a: np.zeros((len(a), 2)), gamma=0.9)
    with pytest.raises(TermShapeError, match=r"expected \(3,\)"):
        advice.phi(np.zeros((3, 1)), np.zeros(3, dtype=int))
    with pytest.raises(InvalidParameterError, match="gamma"):
        rl.LookAheadAdvice(lambda o, a: a, gamma=1.5)
    mdp = rl.mdp.gridworld(["S.G"], gamma=0.9)
    with pytest.raises(TermShapeError, match=r"\(S, A\) = \(3, 4\)"):
        advice_invariance(mdp, np.zeros(3))


def _two_action_mdp(gamma: float = 0.9) -> TabularMDP:
    """State 0: action 0 pays 1, action 1 pays 0; both end in the terminal state 1."""
    p = np.zeros((2, 2, 2))
    p[0, :, 1] = 1.0
    p[1, :, 1] = 1.0
    return TabularMDP(p, np.array([[1.0, 0.0], [0.0, 0.0]]), gamma, terminal=[1])


def test_counterexample_uncorrected_policy_differs():
    mdp = _two_action_mdp()
    phi = np.array([[2.0, 0.0], [0.0, 0.0]])  # advice that favours the right action
    rep = advice_invariance(mdp, phi)
    # Q* = [1, 0]; Q_shaped = Q* − Φ = [−1, 0]
    assert rep.q_shaped[0].tolist() == pytest.approx([-1.0, 0.0], abs=1e-9)
    assert rep.invariant and rep.corrected_regret == 0.0 and not rep.corrected_changes
    # acting greedily on Q_shaped picks action 1 and loses the whole reward
    assert rep.uncorrected_changed_states == [0]
    assert rep.uncorrected_changes[0].old_actions == (0,)
    assert rep.uncorrected_changes[0].new_actions == (1,)
    assert rep.uncorrected_regret == pytest.approx(1.0)
    assert "NOT" not in rep.summary() and rep.to_dict()["uncorrected_regret"] == pytest.approx(1.0)


def test_shaped_policy_q_by_hand():
    # 0 → 1 (any action, reward 0); at 1 action 0 pays 1, action 1 pays 0; then terminal 2.
    p = np.zeros((3, 2, 3))
    p[0, :, 1] = 1.0
    p[1, :, 2] = 1.0
    p[2, :, 2] = 1.0
    r = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    mdp = TabularMDP(p, r, 0.5, terminal=[2])
    phi = np.array([[1.0, 3.0], [2.0, 5.0], [9.0, 9.0]])  # Φ at the terminal state is ignored
    q = shaped_policy_q(mdp, phi, np.array([0, 1, 0]))
    # Q(1, a) = R − Φ(1, a) (terminal next): [1 − 2, 0 − 5];
    # Q(0, a) = 0 + 0.5·Φ(1, π(1) = 1) − Φ(0, a) + 0.5·Q(1, 1) = 2.5 − Φ(0, a) − 2.5
    np.testing.assert_allclose(q, [[-1.0, -3.0], [-1.0, -5.0], [0.0, 0.0]], atol=1e-12)
    rep = advice_invariance(mdp, phi)
    assert rep.terminal_potentials == {(2, 0): 9.0, (2, 1): 9.0}
    assert rep.invariant


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n_states=st.integers(2, 12),
    n_actions=st.integers(2, 4),
    gamma=st.sampled_from([0.5, 0.9, 0.95]),
    scale=st.sampled_from([0.1, 1.0, 10.0]),
)
def test_corrected_policy_invariant_on_random_mdps(seed, n_states, n_actions, gamma, scale):
    rng = np.random.default_rng(seed)
    n_terminal = int(rng.integers(0, n_states // 2 + 1))
    mdp = random_mdp(
        n_states,
        n_actions,
        min(3, n_states),
        rng,
        gamma=gamma,
        n_terminal=n_terminal,
        transition_rewards=bool(seed % 2),
    )
    phi = scale * rng.standard_normal((n_states, n_actions))
    rep = advice_invariance(mdp, phi, tol=1e-6)
    assert rep.identity_error < 1e-6
    assert rep.policy_identity_error < 1e-6
    assert rep.invariant and rep.corrected_regret == 0.0
    live = ~mdp.terminal
    # SARSA-style identity for an arbitrary deterministic policy: Q^π_shaped = Q^π − Φ
    pi = rng.integers(0, n_actions, size=n_states)
    q_sh = shaped_policy_q(mdp, phi, pi)
    q_pi = q_values(mdp, policy_evaluation(mdp, pi))
    np.testing.assert_allclose(q_sh[live], (q_pi - phi)[live], atol=1e-9)
    # and for a stochastic (ε-greedy) behaviour policy, what SARSA with advice learns
    eps_greedy = np.full((n_states, n_actions), 0.2 / n_actions)
    eps_greedy[np.arange(n_states), pi] += 0.8
    q_sh = shaped_policy_q(mdp, phi, eps_greedy)
    q_pi = q_values(mdp, policy_evaluation(mdp, eps_greedy))
    np.testing.assert_allclose(q_sh[live], (q_pi - phi)[live], atol=1e-9)
    # agent side: acting on Q_shaped + Φ with the table potential gives an optimal action
    q_star = value_iteration(mdp, epsilon=1e-10).q
    advice = rl.LookAheadAdvice(phi, gamma=gamma)
    acts = advice.act(rep.q_shaped, np.arange(n_states))
    best = q_star.max(axis=1)
    assert np.all(q_star[np.arange(n_states), acts][live] >= best[live] - 1e-6)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), gamma=st.sampled_from([0.5, 0.9]))
def test_action_independent_advice_is_ng_shaping(seed, gamma):
    """Φ(s, a) = φ(s) for every a: no correction is needed, and the fixed point is Q* − φ."""
    rng = np.random.default_rng(seed)
    mdp = random_mdp(8, 3, 3, rng, gamma=gamma, n_terminal=2)
    phi_s = 5 * rng.standard_normal(8)
    rep = advice_invariance(mdp, np.repeat(phi_s[:, None], 3, axis=1))
    assert rep.invariant and not rep.uncorrected_changes and rep.uncorrected_regret == 0.0
    ng = rl.verify.invariance(mdp, potential=np.where(mdp.terminal, 0.0, phi_s))
    live = ~mdp.terminal
    q_ng = value_iteration(mdp, epsilon=1e-10).q - np.where(live, phi_s, 0.0)[:, None]
    assert ng.invariant
    np.testing.assert_allclose(rep.q_shaped[live], q_ng[live], atol=1e-6)


def test_gridworld_advice_and_gamma_one():
    mdp = rl.mdp.gridworld(["S...", ".#.G"], gamma=1.0)
    rng = np.random.default_rng(3)
    phi = rng.uniform(0, 2, size=(mdp.n_states, mdp.n_actions))
    rep = advice_invariance(mdp, phi)
    assert rep.invariant and rep.identity_error < 1e-6
    q, iters = shaped_q_iteration(mdp.with_gamma(0.9), phi)
    assert iters > 1 and np.all(np.isfinite(q))


def test_q_learning_with_advice_learns_q_star_minus_phi():
    """Sampled Q-learning with advice (a' = the corrected greedy action, as in the bootstrap)
    converges to Q* − Φ; acting on Q_shaped + Φ is optimal, acting on Q_shaped is not."""
    mdp = rl.mdp.gridworld(["S..#", ".H..", "...G"], gamma=0.9, slip=0.2)
    n_s, n_a = mdp.n_states, mdp.n_actions
    rng = np.random.default_rng(0)
    phi = rng.uniform(-1, 1, size=(n_s, n_a))
    advice = rl.LookAheadAdvice(phi, gamma=mdp.gamma)
    q = np.zeros((n_s, n_a))
    s, a = np.repeat(np.arange(n_s), n_a), np.tile(np.arange(n_a), n_s)  # any exploration
    for k in range(1500):
        s2, r, term = mdp.sample_step(s, a, rng)
        b = advice.act(q[s2], s2)
        f = advice.shaping(s, a, s2, b, term)
        target = r + f + np.where(term, 0.0, mdp.gamma * q[s2, b])
        q[s, a] += (1.0 + k) ** -0.7 * (target - q[s, a])
    live = ~mdp.terminal
    q_star = value_iteration(mdp, epsilon=1e-10).q
    assert np.abs(q - (q_star - phi))[live].max() < 0.1
    best = q_star.argmax(axis=1)
    assert np.array_equal(advice.act(q, np.arange(n_s))[live], best[live])
    assert not np.array_equal(q.argmax(axis=1)[live], best[live])
