"""EPIC distance: invariances, metric axioms, closed forms, and the sample-based estimator."""

from __future__ import annotations

import json
import re
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shared_data import shared_data

import rewardlab as rl
from rewardlab.epic import EpicEstimate, canonicalize, epic_distance, pearson_distance
from rewardlab.errors import InvalidParameterError


def shaped(r: np.ndarray, phi: np.ndarray, gamma: float) -> np.ndarray:
    return r + gamma * phi[None, None, :] - phi[:, None, None]


rewards = st.integers(0, 10_000).map(lambda seed: np.random.default_rng(seed))


@settings(max_examples=30, deadline=None)
@given(
    rng=rewards,
    n_states=st.integers(2, 6),
    n_actions=st.integers(1, 3),
    gamma=st.sampled_from([0.0, 0.5, 0.99, 1.0]),
    scale=st.floats(0.01, 100.0),
    shift=st.floats(-10.0, 10.0),
)
def test_invariant_to_shaping_positive_scaling_and_constants(
    rng: np.random.Generator,
    n_states: int,
    n_actions: int,
    gamma: float,
    scale: float,
    shift: float,
) -> None:
    r = rng.normal(size=(n_states, n_actions, n_states))
    phi = rng.normal(scale=5.0, size=n_states)
    r2 = scale * shaped(r, phi, gamma) + shift
    assert epic_distance(r, r2, gamma) == pytest.approx(0.0, abs=1e-7)
    assert epic_distance(r, -r2, gamma) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(
        canonicalize(shaped(r, phi, gamma), gamma), canonicalize(r, gamma), atol=1e-9
    )


@settings(max_examples=30, deadline=None)
@given(rng=rewards, gamma=st.sampled_from([0.5, 0.9, 1.0]))
def test_pseudometric_axioms(rng: np.random.Generator, gamma: float) -> None:
    a, b, c = (rng.normal(size=(4, 2, 4)) for _ in range(3))
    w = rng.random((4, 2, 4))
    for cov in (None, w):
        ab = epic_distance(a, b, gamma, coverage=cov)
        ba = epic_distance(b, a, gamma, coverage=cov)
        ac = epic_distance(a, c, gamma, coverage=cov)
        cb = epic_distance(c, b, gamma, coverage=cov)
        assert ab == pytest.approx(ba, abs=1e-12)
        assert 0.0 <= ab <= 1.0
        assert ab <= ac + cb + 1e-12
        assert epic_distance(a, a, gamma, coverage=cov) == pytest.approx(0.0, abs=1e-7)


def test_closed_form_hand_computed() -> None:
    """Two state rewards on 2 states, one action: every quantity by hand.

    R1(s, a, s') = 1 if s = 0 (f1 = (1, 0)); R2 = 1 if s' = 0 (g = (1, 0) on the next state).
    m1(x) = f1(x), M1 = 1/2, so C(R1) = f1(s) + γ f1(s') − f1(s) − γ/2 = γ (f1(s') − 1/2).
    m2(x) = 1/2 for every x, so C(R2) = R2 = 1[s' = 0] − ... up to a constant: g(s').
    Both depend on s' alone and are increasing in 1[s' = 0]: ρ = 1, distance 0 for γ > 0.
    With γ = 0, C(R1) = 0 (a constant) and C(R2) = g(s') − 1/2 is not: the distance is undefined.
    """
    r1 = np.zeros((2, 1, 2))
    r1[0] = 1.0
    r2 = np.zeros((2, 1, 2))
    r2[:, :, 0] = 1.0
    assert epic_distance(r1, r2, 0.9) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(InvalidParameterError, match="first input is constant"):
        epic_distance(r1, r2, 0.0)
    # R3 = 1 if s' = 1: C(R3) = −C(R2) up to a constant, so the distance is exactly 1
    r3 = 1.0 - r2
    assert epic_distance(r2, r3, 0.9) == pytest.approx(1.0)
    # R4 = 1 only for the transition 0 -> 0: C(R4) over (s, s') in {00, 01, 10, 11} with γ = 1:
    # m(0) = 1/2, m(1) = 0, M = 1/4: C = R4 + m(s') − m(s) − 1/4
    #   00: 1 + 1/2 − 1/2 − 1/4 = 3/4;  01: 0 + 0 − 1/2 − 1/4 = −3/4
    #   10: 0 + 1/2 − 0 − 1/4 = 1/4;    11: 0 + 0 − 0 − 1/4 = −1/4
    r4 = np.zeros((2, 1, 2))
    r4[0, 0, 0] = 1.0
    np.testing.assert_allclose(canonicalize(r4, 1.0)[:, 0, :], [[0.75, -0.75], [0.25, -0.25]])
    # against C(R2) = (1/2, −1/2, 1/2, −1/2): ρ = (1/4) / sqrt(5/16 · 1/4) = 2/√5
    rho = 1.0 / np.sqrt(1.25)
    assert epic_distance(r4, r2, 1.0) == pytest.approx(np.sqrt((1 - rho) / 2), abs=1e-12)


def parse_grid_expr(expr: str, grids: dict[str, np.ndarray]) -> np.ndarray:
    m = re.fullmatch(r"([+-]?\d*\.?\d*)\*?([A-Z_]+)([+-]\d+(?:\.\d+)?)?", expr)
    assert m, expr
    coef = {"": 1.0, "+": 1.0, "-": -1.0}.get(m.group(1), None)
    coef = float(m.group(1)) if coef is None else coef
    return coef * grids[m.group(2)].ravel() + float(m.group(3) or 0.0)


def test_gridworld_rewards_closed_form() -> None:
    """Every reward in the data is f(s) + γΦ(s') − Φ(s); canonicalization leaves γ(f(s') − f̄),
    so under uniform coverage D_EPIC = sqrt((1 − corr(f1, f2)) / 2) over the 9 states."""
    data = json.loads(shared_data("gridworld_3x3_rewards.json").read_text())
    gamma = float(data["discount"])
    grids = {k: np.asarray(v, dtype=float) for k, v in data["grids_3x3_row_major"].items()}
    tables, state_rewards = {}, {}
    for name, (state_expr, pot_expr) in data["rewards"].items():
        f = parse_grid_expr(state_expr, grids)
        phi = parse_grid_expr(pot_expr, grids)
        r = np.broadcast_to(f[:, None, None], (9, 5, 9))
        tables[name] = shaped(r, phi, gamma)
        state_rewards[name] = f
    # sparse goal and center goal: two different indicators over 9 states, ρ = −1/8, D = 3/4
    assert epic_distance(tables["sparse_goal"], tables["center_goal"], gamma) == pytest.approx(
        0.75, abs=1e-12
    )
    for n1 in ("sparse_goal_shift", "sparse_goal_scale", "dense_goal", "transformed_goal"):
        assert epic_distance(tables["sparse_goal"], tables[n1], gamma) == pytest.approx(0, abs=1e-7)
    assert epic_distance(tables["sparse_goal"], tables["sparse_penalty"], gamma) == pytest.approx(1)
    names = list(tables)
    for a in names:
        for b in names:
            fa, fb = state_rewards[a], state_rewards[b]
            rho = np.corrcoef(fa, fb)[0, 1]
            expected = np.sqrt(max(0.0, (1 - rho) / 2))
            assert epic_distance(tables[a], tables[b], gamma) == pytest.approx(expected, abs=1e-7)


def test_coverage_forms() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(3, 2, 3)), rng.normal(size=(3, 2, 3))
    uniform = epic_distance(a, b, 0.9)
    assert epic_distance(a, b, 0.9, coverage=np.ones(3)) == pytest.approx(uniform)
    assert epic_distance(a, b, 0.9, coverage=np.ones((3, 2, 3))) == pytest.approx(uniform)
    w = np.array([1.0, 0.0, 3.0])
    prod = np.einsum("s,a,t->sat", w, np.full(2, 0.5), w)
    assert epic_distance(a, b, 0.9, coverage=w) == pytest.approx(
        epic_distance(a, b, 0.9, coverage=prod)
    )
    # (S, A) rewards are R(s, a) for every s'
    ra = rng.normal(size=(3, 2))
    assert epic_distance(ra, np.repeat(ra[:, :, None], 3, axis=2), 0.9) == pytest.approx(0.0)
    assert pearson_distance([1.0, 2.0], [3.0, 1.0]) == pytest.approx(1.0)
    assert pearson_distance([1.0, 1.0], [2.0, 2.0]) == 0.0


def test_errors() -> None:
    r = np.zeros((2, 1, 2))
    with pytest.raises(InvalidParameterError, match="same shape"):
        epic_distance(r, np.zeros((3, 1, 3)), 0.9)
    with pytest.raises(InvalidParameterError, match=r"shape \(S, A, S\)"):
        epic_distance(np.zeros(3), np.zeros(3), 0.9)
    with pytest.raises(InvalidParameterError, match="two tabular arrays or two vectorized"):
        epic_distance(r, lambda s, a, s2: s, 0.9)  # type: ignore[call-overload]
    with pytest.raises(InvalidParameterError, match="state_sampler"):
        epic_distance(lambda s, a, s2: s, lambda s, a, s2: s, 0.9)  # type: ignore[call-overload]
    with pytest.raises(InvalidParameterError, match=r"coverage must be None"):
        epic_distance(np.ones((2, 1, 2)), np.ones((2, 1, 2)), 0.9, coverage=np.ones(5))


# ----------------------------------------------------------------------------- sample-based
GOAL = np.array([1.0, -2.0])


def dist_reward(s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> np.ndarray:
    return -np.hypot(s2[:, 0] - GOAL[0], s2[:, 1] - GOAL[1]) - 0.1 * (a[:, 0] ** 2 + a[:, 1] ** 2)


def shaped_dist_reward(s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> np.ndarray:
    def phi(x: np.ndarray) -> np.ndarray:
        return -np.abs(x[:, 0] - GOAL[0]) - np.abs(x[:, 1] - GOAL[1])

    return 2.5 * dist_reward(s, a, s2) + 0.99 * phi(s2) - phi(s) + 3.0


def sq_reward(s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> np.ndarray:
    return -((s2[:, 0] - GOAL[0]) ** 2 + (s2[:, 1] - GOAL[1]) ** 2)


def states(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-5.0, 5.0, size=(n, 2))


def actions(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, size=(n, 2))


def test_sampled_epic_is_zero_for_equivalent_rewards_and_one_for_negation() -> None:
    kw: dict[str, Any] = {
        "state_sampler": states,
        "action_sampler": actions,
        "n_samples": 512,
        "n_mean_samples": 256,
        "n_bootstrap": 100,
    }
    est = epic_distance(dist_reward, shaped_dist_reward, 0.99, **kw)
    assert isinstance(est, EpicEstimate)
    assert est.distance < 1e-6 and est.ci[1] < 1e-6
    neg = epic_distance(dist_reward, lambda s, a, s2: -dist_reward(s, a, s2), 0.99, **kw)
    assert neg.distance == pytest.approx(1.0, abs=1e-9)
    other = epic_distance(dist_reward, sq_reward, 0.99, **kw)
    assert 0.02 < other.distance < 0.5
    assert other.ci[0] <= other.distance <= other.ci[1]
    again = epic_distance(dist_reward, sq_reward, 0.99, **kw)
    assert again == other  # deterministic given the seed
    assert float(other) == other.distance


def test_sampled_epic_agrees_with_exact_tabular() -> None:
    rng = np.random.default_rng(3)
    t1, t2 = rng.normal(size=(6, 2, 6)), rng.normal(size=(6, 2, 6))
    t2 = 0.6 * t1 + 0.8 * t2
    exact = epic_distance(t1, t2, 0.9)
    est = epic_distance(
        lambda s, a, s2: t1[s, a, s2],
        lambda s, a, s2: t2[s, a, s2],
        0.9,
        state_sampler=lambda n, g: g.integers(0, 6, n),
        action_sampler=lambda n, g: g.integers(0, 2, n),
        n_samples=4096,
        n_mean_samples=1024,
        n_bootstrap=200,
    )
    assert est.distance == pytest.approx(exact, abs=0.03)
    assert est.ci[0] - 0.01 <= exact <= est.ci[1] + 0.01
    # coverage given as transitions
    s = rng.integers(0, 6, 2000)
    a = rng.integers(0, 2, 2000)
    s2 = rng.integers(0, 6, 2000)
    est2 = epic_distance(
        lambda s, a, s2: t1[s, a, s2],
        lambda s, a, s2: t2[s, a, s2],
        0.9,
        state_sampler=lambda n, g: g.integers(0, 6, n),
        action_sampler=lambda n, g: g.integers(0, 2, n),
        transitions=(s, a, s2),
        n_mean_samples=1024,
        n_bootstrap=0,
    )
    assert est2.distance == pytest.approx(exact, abs=0.04) and est2.n_samples == 2000


def test_top_level_name() -> None:
    assert rl.epic_distance is epic_distance
