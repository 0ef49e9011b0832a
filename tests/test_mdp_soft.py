"""Soft value iteration and occupancy measures against independent dense computations."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.special import logsumexp
from shared_data import shared_data

from rewardlab.errors import InvalidParameterError
from rewardlab.mdp import (
    TabularMDP,
    occupancy,
    policy_evaluation,
    random_mdp,
    soft_value_iteration,
    value_iteration,
)


def small_mdp() -> tuple[TabularMDP, np.ndarray, int]:
    spec = json.loads(shared_data("small_mdp_5x3.json").read_text())["mdp"]
    p = np.asarray(spec["transition_matrix"], dtype=float)
    r = np.asarray(spec["reward_matrix"], dtype=float)
    mdp = TabularMDP(
        p, np.repeat(r[:, None], p.shape[1], axis=1), 1.0, initial=spec["initial_state_dist"]
    )
    return mdp, r, int(spec["horizon"])


def dense_soft_vi(p: np.ndarray, r_sa: np.ndarray, gamma: float, horizon: int) -> tuple:
    """The recursion written out densely (reference)."""
    n_s, n_a = r_sa.shape
    q = np.zeros((horizon, n_s, n_a))
    v = np.zeros((horizon, n_s))
    q[horizon - 1] = r_sa
    v[horizon - 1] = logsumexp(q[horizon - 1], axis=1)
    for t in range(horizon - 2, -1, -1):
        q[t] = r_sa + gamma * np.einsum("sat,t->sa", p, v[t + 1])
        v[t] = logsumexp(q[t], axis=1)
    pi = np.exp(q - v[..., None])
    return v, q, pi


def dense_occupancy(p: np.ndarray, pi: np.ndarray, mu: np.ndarray, gamma: float) -> tuple:
    horizon = pi.shape[0]
    d = np.zeros((horizon, mu.size))
    d[0] = mu
    for t in range(horizon - 1):
        d[t + 1] = np.einsum("s,sa,sat->t", d[t], pi[t], p)
    disc = (gamma ** np.arange(horizon))[:, None] * d
    return d, disc.sum(axis=0)


def test_finite_horizon_matches_dense_reference_on_shared_mdp() -> None:
    mdp, r, horizon = small_mdp()
    p = mdp.dense_transitions()
    for gamma in (1.0, 0.9):
        m = mdp.with_gamma(gamma)
        res = soft_value_iteration(m, reward=r, horizon=horizon)
        v_ref, q_ref, pi_ref = dense_soft_vi(p, m.expected_reward, gamma, horizon)
        np.testing.assert_allclose(res.values, v_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(res.q, q_ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(res.policy, pi_ref, atol=1e-12)
        np.testing.assert_allclose(res.policy.sum(axis=2), 1.0)
        occ = occupancy(m, res.policy)
        d_ref, disc_ref = dense_occupancy(p, res.policy, m.initial, gamma)
        assert occ.per_step is not None
        np.testing.assert_allclose(occ.per_step, d_ref, atol=1e-12)
        np.testing.assert_allclose(occ.state, disc_ref, atol=1e-12)
        np.testing.assert_allclose(occ.per_step.sum(axis=1), 1.0)
        np.testing.assert_allclose(occ.state_action.sum(axis=1), occ.state)


def test_single_state_closed_form() -> None:
    p = np.ones((1, 3, 1))
    mdp = TabularMDP(p, [[0.0, 1.0, 2.0]], 0.5)
    lse = float(logsumexp([0.0, 1.0, 2.0]))
    res = soft_value_iteration(mdp, epsilon=1e-12)
    # V = lse + γV  =>  V = lse / (1 − γ)
    assert res.values[0] == pytest.approx(lse / 0.5, abs=1e-11)
    np.testing.assert_allclose(
        res.policy[0], np.exp([0.0, 1.0, 2.0]) / np.exp([0.0, 1.0, 2.0]).sum()
    )
    cold = soft_value_iteration(mdp, temperature=1e-3, epsilon=1e-10)
    assert cold.values[0] == pytest.approx(2.0 / 0.5, abs=1e-2)  # τ → 0 is the hard max


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), gamma=st.sampled_from([0.5, 0.9]))
def test_infinite_horizon_is_the_fixed_point_and_the_long_horizon_limit(
    seed: int, gamma: float
) -> None:
    mdp = random_mdp(12, 3, 4, seed=seed, gamma=gamma, n_terminal=1)
    res = soft_value_iteration(mdp, epsilon=1e-11)
    backup = logsumexp(mdp.expected_reward + gamma * mdp.expected_next(res.values), axis=1)
    backup[mdp.terminal] = 0.0
    np.testing.assert_allclose(res.values, backup, atol=1e-10)
    assert res.error_bound < 1e-10
    long = soft_value_iteration(mdp, horizon=400)
    np.testing.assert_allclose(long.values[0], res.values, atol=1e-9)
    assert np.all(res.values >= value_iteration(mdp).values - 1e-9)  # soft max ≥ max
    assert np.all(res.values[mdp.terminal] == 0.0)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), gamma=st.sampled_from([0.0, 0.6, 0.95]))
def test_occupancy_gives_the_policy_return(seed: int, gamma: float) -> None:
    mdp = random_mdp(15, 3, 4, seed=seed, gamma=gamma, n_terminal=2, transition_rewards=True)
    pi = np.random.default_rng(seed).dirichlet(np.ones(3), size=15)
    v = policy_evaluation(mdp, pi, method="direct")
    for method in ("direct", "iterative"):
        occ = occupancy(mdp, pi, method=method)
        assert float((occ.state_action * mdp.expected_reward).sum()) == pytest.approx(
            float(mdp.initial @ v), abs=1e-9
        )
        assert np.all(occ.state[mdp.terminal] == 0.0)
        # mass conservation a_t − a_{t+1} = b_{t+1} summed with weights γ^t:
        # (1 − γ)·Σγ^t a_t + Σγ^t b_t = a_0 + b_0 = 1
        alive = occ.state.sum()
        arrived = occ.terminal_arrival.sum()
        assert (1 - gamma) * alive + arrived == pytest.approx(1.0, abs=1e-9)


def test_finite_horizon_occupancy_with_terminal_states_conserves_mass() -> None:
    mdp = random_mdp(10, 2, 3, seed=0, gamma=1.0, n_terminal=3)
    res = soft_value_iteration(mdp, horizon=30)
    occ = occupancy(mdp, res.policy)
    assert occ.per_step is not None
    arrived_total = occ.terminal_arrival.sum()
    assert occ.per_step[-1].sum() + arrived_total == pytest.approx(1.0, abs=1e-12)
    assert np.all(np.diff(occ.per_step.sum(axis=1)) <= 1e-12)  # mass only leaves


def test_deterministic_stationary_policy_over_a_horizon() -> None:
    p = np.zeros((3, 1, 3))
    p[0, 0, 1] = p[1, 0, 2] = p[2, 0, 0] = 1.0  # a 3-cycle
    mdp = TabularMDP(p, np.zeros((3, 1)), 0.5, initial=[1.0, 0.0, 0.0])
    occ = occupancy(mdp, np.zeros(3, dtype=np.int64), horizon=4)
    assert occ.per_step is not None
    assert occ.per_step.argmax(axis=1).tolist() == [0, 1, 2, 0]
    np.testing.assert_allclose(occ.state, [1 + 0.125, 0.5, 0.25])


def test_errors() -> None:
    mdp = random_mdp(5, 2, 2, seed=0, gamma=1.0, n_terminal=1)
    with pytest.raises(InvalidParameterError, match="needs gamma < 1"):
        soft_value_iteration(mdp)
    with pytest.raises(InvalidParameterError, match=r"horizon must be an integer >= 1 or None"):
        soft_value_iteration(mdp, horizon=0)
    with pytest.raises(InvalidParameterError, match=r"state reward \(S,\) = \(5,\)"):
        soft_value_iteration(mdp, reward=np.zeros(4), horizon=3)
    with pytest.raises(InvalidParameterError, match="does not match"):
        occupancy(mdp, np.full((3, 5, 2), 0.5), horizon=4)
    with pytest.raises(InvalidParameterError, match="sum to"):
        occupancy(mdp, np.full((5, 2), 0.3), horizon=4)
