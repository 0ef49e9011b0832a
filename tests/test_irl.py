"""Inverse RL: forward passes against an independent dense implementation, and IRL recovery."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.special import logsumexp
from shared_data import shared_data

import rewardlab as rl
from rewardlab.errors import InvalidParameterError
from rewardlab.irl.kernel import Dynamics
from rewardlab.irl.objective import Objective

GAMMAS = (0.0, 0.5, 0.9, 0.99, 1.0)


def small_mdp_spec() -> dict:
    return json.loads(shared_data("small_mdp_5x3.json").read_text())["mdp"]


def small_mdp(gamma: float) -> tuple[rl.mdp.TabularMDP, np.ndarray, np.ndarray, int]:
    spec = small_mdp_spec()
    p = np.asarray(spec["transition_matrix"], dtype=float)
    mdp = rl.mdp.TabularMDP(p, np.zeros(p.shape[:2]), gamma, initial=spec["initial_state_dist"])
    x = np.asarray(spec["observation_matrix"], dtype=float)
    r = np.asarray(spec["reward_matrix"], dtype=float)
    return mdp, x, r, int(spec["horizon"])


# --- an independent dense reference, written out from the recursions in the issue ------------
def dense_soft_vi(p: np.ndarray, r: np.ndarray, gamma: float, h: int) -> tuple:
    n_s, n_a = p.shape[:2]
    r_sa = np.repeat(r[:, None], n_a, axis=1) if r.ndim == 1 else r
    q = np.zeros((h, n_s, n_a))
    v = np.zeros((h, n_s))
    for t in reversed(range(h)):
        q[t] = r_sa if t == h - 1 else r_sa + gamma * np.einsum("sak,k->sa", p, v[t + 1])
        v[t] = logsumexp(q[t], axis=1)
    return v, q, np.exp(q - v[:, :, None])


def dense_occupancy(p: np.ndarray, pi: np.ndarray, mu: np.ndarray, gamma: float) -> tuple:
    h = pi.shape[0]
    d = np.zeros((h + 1, p.shape[0]))
    d[0] = mu
    for t in range(h):
        d[t + 1] = np.einsum("s,sa,sak->k", d[t], pi[t], p)
    return d, sum(gamma**t * d[t] for t in range(h))


@pytest.mark.parametrize("gamma", GAMMAS)
def test_soft_vi_and_occupancy_match_dense_reference(gamma: float) -> None:
    mdp, _, r, h = small_mdp(gamma)
    p = mdp.dense_transitions()
    v_ref, q_ref, pi_ref = dense_soft_vi(p, r, gamma, h)
    v, q, pi = rl.irl.soft_value_iteration(mdp, reward=r, horizon=h)
    assert v.shape == (h, 5) and q.shape == (h, 5, 3) and pi.shape == (h, 5, 3)
    np.testing.assert_allclose(v, v_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(q, q_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pi, pi_ref, rtol=1e-12, atol=1e-12)
    d_ref, disc_ref = dense_occupancy(p, pi_ref, mdp.initial, gamma)
    d, d_disc = rl.irl.visitation(mdp, pi, horizon=h)
    assert d is not None and d.shape == (h + 1, 5)
    np.testing.assert_allclose(d[0], mdp.initial)
    np.testing.assert_allclose(d, d_ref, atol=1e-12)
    np.testing.assert_allclose(d_disc, disc_ref, atol=1e-12)
    want = h if gamma == 1.0 else (1 - gamma**h) / (1 - gamma)
    assert d_disc.sum() == pytest.approx(want, rel=1e-12)
    # the fast kernel used inside maxent computes the same numbers
    dyn = Dynamics(mdp)
    kv, _, kpi = dyn.soft_backward(r[:, None], h)
    np.testing.assert_allclose(kv, v_ref, atol=1e-12)
    np.testing.assert_allclose(kpi, pi_ref, atol=1e-12)
    kd, _ = dyn.visitation(kpi, h, mdp.initial)
    np.testing.assert_allclose(kd, d_ref, atol=1e-12)
    # state-action occupancy and feature expectations
    d_sa = rl.irl.state_action_occupancy(mdp, pi, horizon=h)
    np.testing.assert_allclose(d_sa.sum(axis=1), disc_ref, atol=1e-12)
    x = small_mdp_spec()["observation_matrix"]
    np.testing.assert_allclose(rl.irl.feature_expectations(mdp, pi, x), disc_ref @ np.asarray(x))


@pytest.mark.parametrize("gamma", [0.0, 0.5, 0.9, 0.99])
def test_infinite_horizon_against_dense_reference(gamma: float) -> None:
    mdp, _, r, _ = small_mdp(gamma)
    p = mdp.dense_transitions()
    v, q, pi = rl.irl.soft_value_iteration(mdp, reward=r, horizon=None, epsilon=1e-12)
    assert v.shape == (5,) and q.shape == (5, 3) and pi.shape == (5, 3)
    # the soft Bellman fixed point
    np.testing.assert_allclose(v, logsumexp(r[:, None] + gamma * p @ v, axis=1), atol=1e-10)
    d, d_disc = rl.irl.visitation(mdp, pi)
    assert d is None
    p_pi = np.einsum("sa,sak->sk", pi, p)
    ref = np.linalg.solve(np.eye(5) - gamma * p_pi.T, mdp.initial)
    np.testing.assert_allclose(d_disc, ref, atol=1e-10)
    assert d_disc.sum() == pytest.approx(1 / (1 - gamma), rel=1e-10)
    # sparse path of the kernel (forced) agrees with the dense one
    sparse = Dynamics(mdp, dense=False)
    np.testing.assert_allclose(sparse.visitation_infinite(pi, mdp.initial), ref, atol=1e-10)


@pytest.mark.parametrize("gamma", [0.5, 0.99, 1.0])
def test_irl_from_exact_occupancy_recovers_expert_small_mdp(gamma: float) -> None:
    mdp, x, r, h = small_mdp(gamma)
    _, _, pi_e = rl.irl.soft_value_iteration(mdp, reward=r, horizon=h)
    _, expert = rl.irl.visitation(mdp, pi_e, horizon=h)
    res = rl.irl.maxent(mdp, x, expert, horizon=h)
    assert res.converged, res.message
    # recompute independently: the soft-optimal policy of the learned reward
    _, _, pi = dense_soft_vi(mdp.dense_transitions(), res.reward, gamma, h)
    _, d = dense_occupancy(mdp.dense_transitions(), pi, mdp.initial, gamma)
    assert np.max(np.abs(d - expert)) <= 1e-3
    # the learned weights are a reward over the features
    np.testing.assert_allclose(res.reward, x @ res.weights)
    ev = res.evaluate(r)
    assert ev.occupancy_gap <= 1e-3 and ev.regret >= -1e-9
    assert abs(ev.learned_soft_return - ev.expert_return) < 1e-2 * max(1.0, abs(ev.expert_return))


def test_irl_from_exact_occupancy_gridworld_with_terminal_states() -> None:
    mdp = rl.mdp.gridworld(["S..#.", "..H..", "....G"], gamma=0.95, slip=0.2)
    true_r = np.zeros(mdp.n_states)
    true_r[mdp.meta["cells"].index("G")] = 3.0  # entering the goal
    true_r[mdp.meta["cells"].index("H")] = -3.0  # entering the hazard
    truth = rl.irl.objective.effective_reward(mdp, true_r)
    for horizon in (15, None):
        _, _, pi_e = rl.irl.soft_value_iteration(mdp, reward=truth, horizon=horizon)
        expert = rl.irl.visitation(mdp, pi_e, horizon=horizon)
        res = rl.irl.maxent(mdp, None, expert, horizon=horizon)
        assert res.converged and res.occupancy_gap <= 1e-3, res.message
        _, _, pi = rl.irl.soft_value_iteration(mdp, reward=res.effective_reward(), horizon=horizon)
        _, d = rl.irl.visitation(mdp, pi, horizon=horizon)
        live = ~mdp.terminal
        assert np.max(np.abs(d - expert.discounted)[live]) <= 1e-3
        # an absolute gap of 1e-4 leaves the reward of rarely visited states loose; fitted
        # tighter, the reward itself is recovered and its optimal policy is optimal for the truth
        tight = rl.irl.maxent(
            mdp, None, expert, horizon=horizon, occupancy_tol=1e-8, grad_tol=1e-10
        )
        ev = tight.evaluate(rl.irl.objective.transition_reward(mdp, true_r))
        assert ev.regret <= 1e-6 and ev.epic < 0.1, ev.summary()
        assert np.max(np.abs(tight.reward - true_r)) < 0.05


def test_state_action_features_and_trajectory_method_agree_on_deterministic_grid() -> None:
    mdp = rl.mdp.gridworld(["S...", ".#..", "...G"], gamma=1.0, terminal_cells="")
    goal = np.zeros(mdp.n_states)
    goal[-1] = 1.0
    _, _, pi_e = rl.irl.soft_value_iteration(mdp, reward=goal, horizon=8)
    d_sa = rl.irl.state_action_occupancy(mdp, pi_e, horizon=8)
    causal = rl.irl.maxent(mdp, rl.irl.onehot_features(mdp, per_action=True), d_sa, horizon=8)
    assert causal.converged and causal.reward.shape == (mdp.n_states, 4)
    _, expert = rl.irl.visitation(mdp, pi_e)
    a = rl.irl.maxent(mdp, None, expert, horizon=8, method="causal")
    b = rl.irl.maxent(mdp, None, expert, horizon=8, method="trajectory")
    np.testing.assert_allclose(a.policy, b.policy, atol=1e-12)
    slippery = rl.mdp.gridworld(["S.G"], gamma=1.0, slip=0.2)
    with pytest.raises(InvalidParameterError, match="deterministic"):
        rl.irl.maxent(slippery, None, np.ones(3), horizon=3, method="trajectory")


def test_sampled_demonstrations_gap_shrinks_with_more_data() -> None:
    mdp = rl.mdp.gridworld(["S...", "..H.", "...G"], gamma=0.95, slip=0.1)
    goal = np.array([c == "G" for c in mdp.meta["cells"]], dtype=float)
    true_r = rl.irl.objective.effective_reward(mdp, 2.0 * goal)
    h = 12
    _, _, pi_e = rl.irl.soft_value_iteration(mdp, reward=true_r, horizon=h)
    _, d_true = rl.irl.visitation(mdp, pi_e, horizon=h)
    live = ~mdp.terminal
    gaps = []
    for n in (20, 200, 2000):
        demos = rl.irl.rollouts(mdp, pi_e, n, horizon=h, seed=7)
        res = rl.irl.maxent(mdp, None, demos, horizon=h, l2=1e-3)
        _, d = rl.irl.visitation(mdp, res.policy)
        gaps.append(float(np.max(np.abs(d - d_true)[live])))
    assert gaps[0] > gaps[1] > gaps[2], gaps
    assert gaps[2] < gaps[0] / 3, gaps


@pytest.mark.parametrize("horizon", [4, None])
@pytest.mark.parametrize("per_action", [False, True])
@pytest.mark.parametrize("likelihood", [False, True])
def test_objective_gradient_matches_finite_differences(
    horizon: int | None, per_action: bool, likelihood: bool
) -> None:
    mdp = rl.mdp.random_mdp(6, 3, 3, seed=1, gamma=0.9, n_terminal=2)
    rng = np.random.default_rng(0)
    demos = rl.irl.rollouts(mdp, rng.dirichlet(np.ones(3), size=6), 7, horizon=5, seed=2)
    occ = demos.occupancy(mdp, horizon)
    obj = Objective(
        Dynamics(mdp),
        horizon=horizon,
        initial=occ.initial,
        expert_omega=np.where(mdp.terminal, occ.arrival, occ.state),
        expert_sa=occ.state_action,
        per_action=per_action,
        expert_per_step_sa=occ.per_step_state_action if likelihood else None,
        epsilon=1e-13,
    )
    shape = (6, 3) if per_action else (6,)
    r = rng.normal(size=shape)
    grad = obj.table_pass(r).grad
    num = np.zeros(shape)
    for idx in np.ndindex(shape):
        e = np.zeros(shape)
        e[idx] = 1e-6
        num[idx] = (obj.table_pass(r + e).value - obj.table_pass(r - e).value) / 2e-6
    np.testing.assert_allclose(grad, num, atol=1e-6)


def test_adam_and_lbfgs_reach_the_same_fit_and_history_is_recorded() -> None:
    mdp, x, r, h = small_mdp(0.9)
    _, _, pi_e = rl.irl.soft_value_iteration(mdp, reward=r, horizon=h)
    _, expert = rl.irl.visitation(mdp, pi_e, horizon=h)
    adam = rl.irl.maxent(
        mdp, x, expert, horizon=h, optimizer="adam", learning_rate=0.05, max_iter=3000
    )
    assert adam.converged and adam.occupancy_gap <= 1e-4
    hist = adam.history
    assert hist.occupancy_gap.shape == (adam.iterations + 1,)
    assert hist.snapshot_rewards.shape[1:] == (5,)
    stopped = rl.irl.maxent(mdp, x, expert, horizon=h, optimizer="adam", max_iter=5)
    assert not stopped.converged and stopped.iterations == 5 and "max_iter" in stopped.message
    ev = adam.evaluate(r, curve_points=5)
    assert set(ev.curve) == {"iteration", "epic", "learned_return", "occupancy_gap", "feature_gap"}
    assert ev.curve["iteration"][0] == 0 and np.isnan(ev.curve["epic"][0])  # θ = 0: constant
    json.dumps(ev.to_dict())


def test_mlp_reward_option() -> None:
    pytest.importorskip("torch")
    mdp = rl.mdp.gridworld(["S..", "...", "..G"], gamma=1.0, terminal_cells="")
    goal = np.zeros(mdp.n_states)
    goal[-1] = 1.0
    _, _, pi_e = rl.irl.soft_value_iteration(mdp, reward=goal, horizon=6)
    _, expert = rl.irl.visitation(mdp, pi_e)
    x = rl.irl.onehot_features(mdp)
    res = rl.irl.maxent(
        mdp,
        x,
        expert,
        horizon=6,
        reward_model="mlp",
        hidden=(8,),
        learning_rate=0.05,
        max_iter=3000,
        seed=0,
    )
    assert res.converged and res.weights is None and res.mlp is not None, res.message
    np.testing.assert_allclose(res.reward_of(x), res.reward, atol=1e-12)
    again = rl.irl.maxent(
        mdp,
        x,
        expert,
        horizon=6,
        reward_model="mlp",
        hidden=(8,),
        learning_rate=0.05,
        max_iter=3000,
        seed=0,
    )
    np.testing.assert_array_equal(again.reward, res.reward)  # seeded


def test_bad_arguments_are_rejected_with_messages() -> None:
    mdp, x, _, h = small_mdp(0.9)
    good = np.full(5, (1 - 0.9**h) / (1 - 0.9) / 5)
    with pytest.raises(InvalidParameterError, match="sums to"):
        rl.irl.maxent(mdp, x, good * 1.05, horizon=h)  # e.g. D[H] added to D_disc
    with pytest.raises(InvalidParameterError, match="features must be"):
        rl.irl.maxent(mdp, x[:3], good, horizon=h)
    with pytest.raises(InvalidParameterError, match="gamma < 1"):
        rl.irl.maxent(mdp.with_gamma(1.0), x, good, horizon=None)
    with pytest.raises(InvalidParameterError, match="state-action occupancy"):
        rl.irl.maxent(mdp, np.zeros((5, 3, 2)), good, horizon=h)
    with pytest.raises(InvalidParameterError, match="fit='likelihood' needs trajectories"):
        rl.irl.maxent(mdp, x, good, horizon=h, fit="likelihood")
