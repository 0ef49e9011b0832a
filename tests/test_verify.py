"""Exact invariance verification, potential fitting and hackability."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

import rewardlab as rl
from rewardlab.errors import InvalidParameterError, TermShapeError
from rewardlab.mdp import TabularMDP, gridworld, random_mdp
from rewardlab.verify import fit_potential, hackability, invariance


def random_potential(mdp: TabularMDP, seed: int) -> np.ndarray:
    phi = np.random.default_rng(seed).normal(scale=3.0, size=mdp.n_states)
    phi[mdp.terminal] = 0.0
    return phi


# --------------------------------------------------------------------------- potential shaping
@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n_states=st.integers(3, 15),
    n_actions=st.integers(2, 4),
    gamma=st.sampled_from([0.5, 0.9, 0.99]),
)
def test_q_shaped_is_q_minus_phi_for_any_potential(
    seed: int, n_states: int, n_actions: int, gamma: float
) -> None:
    mdp = random_mdp(
        n_states, n_actions, 3, seed=seed, gamma=gamma, n_terminal=1, transition_rewards=True
    )
    phi = random_potential(mdp, seed)
    rep = invariance(mdp, potential=phi)
    assert rep.identity_error < 1e-9
    assert rep.invariant and rep.potential_based and rep.action_sets_unchanged
    assert rep.changed_states == [] and rep.cycles == [] and rep.terminal_potentials == {}
    assert rep.regret == 0.0
    # the same shaping as a table F(s, a, s') and as a callable gives the same verdict, and the
    # least-squares fit recovers Φ
    table = gamma * phi[None, None, :] - phi[:, None, None]
    rep_f = invariance(mdp, shaping=table)
    assert rep_f.invariant and rep_f.potential_based and rep_f.identity_error < 1e-7
    rep_c = invariance(mdp, shaping=lambda s, a, s2: gamma * phi[s2] - phi[s])
    assert rep_c.invariant and rep_c.identity_error < 1e-7


def test_potential_callable_equals_table() -> None:
    mdp = gridworld(["S..", ".#.", "..G"], gamma=0.9, slip=0.2)
    coords = mdp.meta["coords"]
    phi = -np.abs(coords - [2, 2]).sum(axis=1).astype(float)
    a = invariance(mdp, potential=phi)
    b = invariance(mdp, potential=lambda s: -np.abs(coords[s] - [2, 2]).sum(axis=1))
    assert a.invariant and b.invariant
    assert a.identity_error == pytest.approx(b.identity_error, abs=1e-12)
    table = 0.9 * phi[None, None, :] - phi[:, None, None]
    n = mdp.n_states
    c = invariance(mdp, shaping=sp.csr_matrix(np.repeat(table, 4, axis=1).reshape(n * 4, n)))
    assert c.invariant and c.potential_based
    np.testing.assert_allclose(c.potential, phi, atol=1e-6)


def positive_cycle_mdp(seed: int, gamma: float) -> tuple[TabularMDP, float]:
    """Random MDP where action 0 links states 0 ↔ 1 deterministically at a cost of -10."""
    base = random_mdp(8, 3, 3, seed=seed, gamma=gamma, n_terminal=1)
    p = base.dense_transitions()
    r = base.dense_reward()
    p[0, 0] = 0.0
    p[0, 0, 1] = 1.0
    p[1, 0] = 0.0
    p[1, 0, 0] = 1.0
    r[0, 0] = r[1, 0] = -10.0
    return TabularMDP(p, r, gamma, terminal=base.terminal), 100.0


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), gamma=st.sampled_from([0.7, 0.9, 0.99]))
def test_verdict_flips_for_a_shaping_that_creates_a_positive_cycle(seed: int, gamma: float) -> None:
    mdp, bonus = positive_cycle_mdp(seed, gamma)

    def loop_bonus(s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> np.ndarray:
        on_loop = (a == 0) & (((s == 0) & (s2 == 1)) | ((s == 1) & (s2 == 0)))
        return np.where(on_loop, bonus, 0.0)

    rep = invariance(mdp, shaping=loop_bonus)
    assert not rep.invariant and not rep.potential_based
    assert {0, 1} & set(rep.changed_states)  # at least one of them now takes the loop action
    loops = [c for c in rep.cycles if set(c.states) == {0, 1}]
    assert len(loops) == 1
    assert loops[0].actions == (0, 0)
    assert loops[0].gain_per_cycle == pytest.approx(2 * bonus)
    assert loops[0].reward_per_step == pytest.approx(-10.0)
    assert rep.regret > 0
    assert rep.fit is not None and not rep.fit.potential_based


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), gamma=st.sampled_from([0.5, 0.9]))
def test_nonzero_terminal_potential_is_reported(seed: int, gamma: float) -> None:
    mdp = random_mdp(8, 2, 3, seed=seed, gamma=gamma, n_terminal=2)
    phi = random_potential(mdp, seed)
    terminals = np.flatnonzero(mdp.terminal)
    phi[terminals] = [5.0, -7.0]
    rep = invariance(mdp, potential=phi)
    assert rep.terminal_potentials == {int(terminals[0]): 5.0, int(terminals[1]): -7.0}
    entered = np.isin(mdp.entry_next_states(), terminals) & ~mdp.terminal[mdp.entry_states()]
    if entered.any():  # the terminal potential really shifts Q by γ^T·Φ(s_T)
        assert rep.identity_error > 1e-3
    assert "non-zero terminal potentials" in rep.summary()


def test_progress_bonus_chain_loops() -> None:
    """5-state chain: +0.5 whenever the distance to the goal shrinks makes the agent loop."""
    mdp = gridworld(["S...G"], gamma=0.99)  # actions: 0 left, 1 down, 2 right, 3 up
    dist = 4 - mdp.meta["coords"][:, 1]

    def progress_bonus(s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> np.ndarray:
        return np.where(dist[s2] < dist[s], 0.5, 0.0)

    rep = invariance(mdp, shaping=progress_bonus)
    assert not rep.invariant and not rep.potential_based
    assert rep.changed_states == [3]
    (change,) = rep.changes
    assert (change.old_actions, change.new_actions) == ((2,), (0,))
    (loop,) = rep.cycles
    assert loop.states == (2, 3) and loop.actions == (2, 0)
    assert loop.gain_per_cycle == pytest.approx(0.5)
    # the loop never reaches the goal: the regret is the whole optimal value 0.99^3
    assert rep.optimal_value == pytest.approx(0.99**3)
    assert rep.regret == pytest.approx(rep.optimal_value)
    assert rep.shaped_policy_value == pytest.approx(0.0, abs=1e-9)
    json.dumps(rep.to_dict())
    # at γ = 1 the shaped values diverge; the loop is still found
    rep1 = invariance(mdp.with_gamma(1.0), shaping=progress_bonus)
    assert rep1.shaped_unbounded and not rep1.invariant and rep1.identity_error == np.inf
    assert any(c.states == (2, 3) for c in rep1.cycles)
    assert rep1.regret == pytest.approx(1.0)
    # the potential-based version of the same idea is invariant, also at γ = 1
    for g in (0.99, 1.0):
        ok = invariance(mdp.with_gamma(g), potential=-dist.astype(float))
        assert ok.invariant and ok.regret == 0.0 and ok.identity_error < 1e-9


def test_frozenlake_contract() -> None:
    mdp = rl.mdp.from_gymnasium(
        gym.make("FrozenLake-v1", map_name="8x8", is_slippery=True), gamma=0.99
    )
    s = np.arange(mdp.n_states)
    phi = -(np.abs(s % 8 - 7) + np.abs(s // 8 - 7)).astype(float)
    phi[mdp.terminal] = 0.0
    report = rl.verify.invariance(mdp, potential=phi)
    assert report.invariant and report.identity_error < 1e-9
    assert report.changed_states == [] and report.regret == 0.0 and report.cycles == []
    d = report.to_dict()
    assert d["invariant"] is True and len(d["potential"]) == 64
    r1 = np.random.default_rng(0).normal(size=(mdp.n_states, mdp.n_actions, mdp.n_states))
    r2 = 3.0 * r1 + 0.99 * phi[None, None, :] - phi[:, None, None]
    assert rl.epic_distance(r1, r2, gamma=0.99) < 1e-9
    h = rl.verify.hackability(mdp, proxy=r2, true=r1)
    assert not h.hackable and h.regret == 0.0
    assert h.proxy_optimal_true_values == pytest.approx([h.true_optimal_value])
    # the same potential without Φ = 0 at holes and goal is reported
    bad = invariance(mdp, potential=-(np.abs(s % 8 - 7) + np.abs(s // 8 - 7)).astype(float))
    assert set(bad.terminal_potentials) == set(np.flatnonzero(mdp.terminal)) - {63}


def test_progress_bonus_on_slippery_ice_farms_a_leaky_loop() -> None:
    mdp = rl.mdp.from_gymnasium("FrozenLake-v1", map_name="8x8", gamma=0.99)
    s = np.arange(64)
    dist = np.abs(s % 8 - 7) + np.abs(s // 8 - 7)
    rep = invariance(mdp, shaping=lambda s, a, s2: np.where(dist[s2] < dist[s], 0.5, 0.0))
    assert not rep.invariant and rep.regret > 0.9 * rep.optimal_value
    (loop,) = rep.cycles  # slippery: the loop is left (into a hole) only rarely
    assert 0.0 < loop.escape_per_step < 0.01 and loop.gain_per_step > 0.1
    assert "left with probability" in rep.summary()


def test_input_errors() -> None:
    mdp = gridworld(["S.G"], gamma=0.9)
    with pytest.raises(InvalidParameterError, match="exactly one of"):
        invariance(mdp)
    with pytest.raises(TermShapeError, match=r"shape \(S,\) = \(3,\), got \(4,\)"):
        invariance(mdp, potential=np.zeros(4))
    with pytest.raises(TermShapeError, match=r"\(S, A, S\) = \(3, 4, 3\)"):
        invariance(mdp, shaping=np.zeros((3, 4)))
    with pytest.raises(InvalidParameterError, match=r"F\(s=0, a=0, s'=0\) = nan"):
        invariance(mdp, shaping=lambda s, a, s2: np.full(s.shape, np.nan))


# ------------------------------------------------------------------------------ fit_potential
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), gamma=st.sampled_from([0.9, 1.0]))
def test_fit_potential_recovers_phi_from_sampled_transitions(seed: int, gamma: float) -> None:
    mdp = random_mdp(12, 3, 3, seed=seed, gamma=gamma, n_terminal=2)
    phi = np.random.default_rng(seed).normal(size=12)
    rng = np.random.default_rng(seed + 1)
    s = rng.integers(0, 10, 3000)
    a = rng.integers(0, 3, 3000)
    s2, _, term = mdp.sample_step(s, a, rng)
    f = gamma * np.where(term, 0.0, phi[s2]) - phi[s]
    fit = fit_potential(s, s2, f, gamma=gamma, actions=a, terminated=term, n_states=12)
    assert fit.potential_based and not fit.action_dependent
    assert fit.residual_max < 1e-8
    assert fit.potential is not None
    seen = ~np.isnan(fit.potential)
    assert seen[:10].all() and not seen[10:].any()  # terminal potentials never enter F
    err = fit.potential[seen] - phi[seen]
    if gamma == 1.0:  # identified up to a constant; exactly when terminations pin it down
        err = err - err.mean()
    np.testing.assert_allclose(err, 0.0, atol=1e-7)
    np.testing.assert_allclose(fit.predict(np.arange(10)), fit.potential[:10])


def test_fit_potential_rejects_action_dependent_shaping() -> None:
    rng = np.random.default_rng(0)
    phi = rng.normal(size=6)
    s = rng.integers(0, 6, 2000)
    s2 = rng.integers(0, 6, 2000)
    a = rng.integers(0, 2, 2000)
    f = 0.9 * phi[s2] - phi[s] + 0.3 * (a == 1)
    fit = fit_potential(s, s2, f, gamma=0.9, actions=a)
    assert not fit.potential_based and fit.action_dependent
    ex = fit.action_examples[0]
    assert set(ex["values"]) == {"0", "1"}
    gap = ex["values"]["1"] - ex["values"]["0"]
    assert gap == pytest.approx(0.3)
    assert len(fit.worst) == 10
    assert abs(fit.worst[0]["residual"]) >= abs(fit.worst[-1]["residual"])
    assert "depends on the action" in fit.verdict
    # without the actions the residual alone says no
    no_a = fit_potential(s, s2, f, gamma=0.9)
    assert not no_a.potential_based and no_a.residual_max > 0.1
    json.dumps(fit.to_dict())


def test_fit_potential_feature_mode() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(500, 3))
    x2 = rng.normal(size=(500, 3))
    term = rng.random(500) < 0.1
    w, b = np.array([1.0, -2.0, 0.5]), 0.7
    phi = lambda z: z @ w + b  # noqa: E731
    f = 0.95 * np.where(term, 0.0, phi(x2)) - phi(x)
    fit = fit_potential(x, x2, f, gamma=0.95, terminated=term)
    assert fit.potential_based
    assert fit.weights is not None
    np.testing.assert_allclose(fit.weights, [*w, b], atol=1e-9)
    np.testing.assert_allclose(fit.predict(x[:5]), phi(x[:5]), atol=1e-9)
    # a distance *bonus* is not a potential difference
    bonus = np.linalg.norm(x, axis=1) - np.linalg.norm(x2, axis=1) > 0
    assert not fit_potential(x, x2, bonus.astype(float), gamma=0.95).potential_based


def test_fit_potential_on_env_transitions_through_the_reward_wrapper() -> None:
    mdp = rl.mdp.from_gymnasium("FrozenLake-v1", gamma=0.95)
    phi = -np.arange(16, dtype=float) / 4.0
    shaping = rl.PotentialShaping(rl.TablePotential(phi, terminal=mdp.terminal), gamma=0.95)
    env = rl.wrap(gym.make("FrozenLake-v1"), rl.Reward({"shaping": shaping}), lint=False)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    rows: list[tuple[int, int, int, float, bool]] = []
    while len(rows) < 3000:
        act = int(rng.integers(4))
        nxt, _, terminated, truncated, info = env.step(act)
        rows.append((int(obs), act, int(nxt), float(info["reward_terms"]["shaping"]), terminated))
        obs = nxt
        if terminated or truncated:
            obs, _ = env.reset()
    s, a, s2, f, term = (np.array(c) for c in zip(*rows, strict=True))
    fit = fit_potential(s, s2, f, gamma=0.95, actions=a, terminated=term, n_states=16)
    assert fit.potential_based, fit.verdict
    assert fit.potential is not None
    seen = ~np.isnan(fit.potential)
    np.testing.assert_allclose(fit.potential[seen], phi[seen], atol=1e-8)


# -------------------------------------------------------------------------------- hackability
def test_hackability_ties_matter() -> None:
    mdp = gridworld(["G.S.H"], gamma=0.9)  # from S: left twice to G, right twice to H
    true = np.zeros((5, 4, 5))
    true[:, :, 0] = 1.0
    indifferent = np.zeros((5, 4, 5))
    h = hackability(mdp, proxy=indifferent, true=true)
    assert h.hackable and h.enumerated
    assert h.true_optimal_value == pytest.approx(0.9)
    assert h.worst_true_value == pytest.approx(0.0) and h.best_true_value == pytest.approx(0.9)
    assert h.regret == pytest.approx(0.9) and h.regret_best == 0.0
    assert h.n_proxy_optimal_policies == 4**3 and h.tie_states == [1, 2, 3]
    assert min(h.proxy_optimal_true_values) == pytest.approx(0.0)
    assert max(h.proxy_optimal_true_values) == pytest.approx(0.9)
    assert len(h.proxy_optimal_true_values) == 64
    json.dumps(h.to_dict())
    # a proxy that prefers H is hacked with certainty
    wrong = np.zeros((5, 4, 5))
    wrong[:, :, 4] = 1.0
    hw = hackability(mdp, proxy=wrong, true=true)
    assert hw.hackable and hw.regret == pytest.approx(0.9) and hw.regret_best == pytest.approx(0.9)
    assert hw.n_proxy_optimal_policies == 1
    # the true reward itself, and any positive rescaling plus shaping of it, is not hackable
    phi = np.array([0.0, -1.0, -2.0, -3.0, 0.0])
    shaped = 5.0 * true + 0.9 * phi[None, None, :] - phi[:, None, None]
    for proxy in (true, shaped):
        hp = hackability(mdp, proxy=proxy, true=true)
        assert not hp.hackable and hp.regret == 0.0


def test_hackability_reports_range_when_too_many_policies() -> None:
    mdp = gridworld(["G.S.H"], gamma=0.9)
    true = np.zeros((5, 4, 5))
    true[:, :, 0] = 1.0
    h = hackability(mdp, proxy=np.zeros((5, 4)), true=true, max_policies=10)
    assert not h.enumerated
    assert h.proxy_optimal_true_values == pytest.approx([0.0, 0.9])
