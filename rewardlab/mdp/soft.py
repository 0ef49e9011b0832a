"""Soft (entropy-regularised) value iteration and occupancy measures, finite or infinite horizon.

These are the forward passes of maximum-(causal-)entropy IRL (Ziebart et al. 2008, 2010).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray
from scipy.special import logsumexp

from rewardlab.checks import check_positive
from rewardlab.errors import ConvergenceError, InvalidParameterError
from rewardlab.mdp.solvers import DIRECT_SOLVE_MAX_STATES, apriori_iterations, as_policy
from rewardlab.mdp.tabular import TabularMDP

__all__ = ["Occupancy", "SoftValueResult", "occupancy", "soft_value_iteration"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SoftValueResult:
    """Result of :func:`soft_value_iteration`; unpacks as ``V, Q, π``.

    Attributes:
        values: ``V`` — ``(H, S)`` for a finite horizon ``H``, ``(S,)`` for the infinite horizon.
        q: ``Q`` — ``(H, S, A)`` or ``(S, A)``.
        policy: ``π(a|s) = exp((Q(s,a) − V(s))/τ)`` — ``(H, S, A)`` or ``(S, A)``.
        horizon: ``H``, or ``None`` for the discounted infinite horizon.
        iterations: backups performed (``H`` for a finite horizon).
        error_bound: bound on ``‖V − V*_soft‖∞`` (0 for a finite horizon: the recursion is exact).
    """

    values: FloatArray
    q: FloatArray
    policy: FloatArray
    horizon: int | None
    iterations: int
    error_bound: float

    def __iter__(self) -> Iterator[FloatArray]:
        """Unpacks as ``V, Q, π = soft_value_iteration(...)``."""
        return iter((self.values, self.q, self.policy))


@dataclass(frozen=True)
class Occupancy:
    """Result of :func:`occupancy` (terminal mass leaves; see :func:`rewardlab.irl.visitation`).

    Attributes:
        state: discounted state visitation ``Σ_t γ^t D_t(s)`` over non-terminal states, ``(S,)``.
        state_action: ``Σ_t γ^t D_t(s)·π_t(a|s)``, ``(S, A)``; ``state = state_action.sum(1)``.
        per_step: ``D_t(s)`` for ``t < H``, ``(H, S)`` (finite horizon only, else ``None``).
        terminal_arrival: ``Σ_t γ^t P(first arrival in terminal s at t)``, ``(S,)``.
    """

    state: FloatArray
    state_action: FloatArray
    per_step: FloatArray | None
    terminal_arrival: FloatArray


def _reward_table(mdp: TabularMDP, reward: ArrayLike | None, where: str) -> FloatArray:
    n_s, n_a = mdp.n_states, mdp.n_actions
    if reward is None:
        return np.array(mdp.expected_reward, dtype=np.float64)
    r = np.asarray(reward, dtype=np.float64)
    if r.shape == (n_s,):
        r = np.repeat(r[:, None], n_a, axis=1)
    elif r.shape != (n_s, n_a):
        raise InvalidParameterError(
            f"{where}: reward must be a state reward (S,) = ({n_s},) or a state-action reward "
            f"(S, A) = ({n_s}, {n_a}), got shape {r.shape}. For R(s,a,s') use mdp.with_reward(R)."
        )
    if not np.all(np.isfinite(r)):
        bad = np.argwhere(~np.isfinite(r))[0]
        raise InvalidParameterError(f"{where}: reward{tuple(int(x) for x in bad)} is not finite.")
    r = r.copy()
    r[mdp.terminal] = 0.0
    return r


def _soft_max(q: FloatArray, tau: float) -> tuple[FloatArray, FloatArray]:
    v = tau * logsumexp(q / tau, axis=-1)
    pi = np.exp((q - v[..., None]) / tau)
    return v, pi


def soft_value_iteration(
    mdp: TabularMDP,
    reward: ArrayLike | None = None,
    *,
    horizon: int | None = None,
    temperature: float = 1.0,
    epsilon: float = 1e-8,
    max_iter: int | None = None,
) -> SoftValueResult:
    """Soft value iteration (maximum causal entropy; Ziebart et al. 2010, Haarnoja et al. 2017).

    Finite horizon ``H`` (time-indexed, exact backward recursion)::

        Q[H−1] = r
        Q[t]   = r + γ · Σ_s' P(s'|s,a) V[t+1](s')
        V[t]   = τ · logsumexp_a (Q[t] / τ)
        π[t]   = exp((Q[t] − V[t]) / τ)

    ``horizon=None`` is the discounted infinite horizon: iterate ``V ← τ·logsumexp((r + γPV)/τ)``
    to its fixed point. The soft Bellman operator is a γ-contraction in ‖·‖∞ (log-sum-exp is
    non-expansive), so stopping at ``δ = ‖V_{k+1} − V_k‖∞ < ε(1−γ)/γ`` guarantees
    ``‖V − V*_soft‖∞ ≤ ε`` (needs γ < 1).

    Args:
        mdp: the MDP (transitions, γ, terminal states).
        reward: ``None`` (the MDP's ``r(s, a)``), a state reward ``(S,)`` or ``(S, A)``.
        horizon: ``H >= 1`` or ``None`` (infinite, discounted).
        temperature: τ > 0 (1 is the maximum-causal-entropy policy).
        epsilon: accuracy ε of the infinite-horizon values.
        max_iter: cap on infinite-horizon backups (default: the a-priori contraction bound).

    Note:
        Terminal states end the episode: their soft value is 0 (not ``τ·log A``), and their
        policy row is uniform (never used).

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import TabularMDP
        >>> P = np.zeros((1, 2, 1)); P[0, :, 0] = 1.0
        >>> res = soft_value_iteration(TabularMDP(P, [[0.0, 0.0]], 0.5), horizon=2)
        >>> np.round(res.values[:, 0], 6).tolist()  # log 2 · (1 + γ), log 2
        [1.039721, 0.693147]
    """
    tau = check_positive(temperature, "temperature", "soft_value_iteration")
    r = _reward_table(mdp, reward, "soft_value_iteration")
    n_s, n_a, gamma = mdp.n_states, mdp.n_actions, mdp.gamma
    term = mdp.terminal
    if horizon is not None:
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise InvalidParameterError(
                f"soft_value_iteration: horizon must be an integer >= 1 or None, got {horizon!r}."
            )
        h = int(horizon)
        q = np.empty((h, n_s, n_a))
        v = np.empty((h, n_s))
        pi = np.empty((h, n_s, n_a))
        q[h - 1] = r
        for t in range(h - 1, -1, -1):
            if t < h - 1:
                q[t] = r + gamma * mdp.expected_next(v[t + 1])
            v[t], pi[t] = _soft_max(q[t], tau)
            v[t, term] = 0.0
            pi[t, term] = 1.0 / n_a
        return SoftValueResult(v, q, pi, h, h, 0.0)
    if gamma >= 1.0:
        raise InvalidParameterError(
            "soft_value_iteration: horizon=None (infinite, discounted) needs gamma < 1, got "
            f"gamma={gamma}. Pass a finite horizon H or use mdp.with_gamma(0.99)."
        )
    if not epsilon > 0:
        raise InvalidParameterError(f"soft_value_iteration: epsilon must be > 0, got {epsilon!r}.")
    vv = np.zeros(n_s)
    thresh = epsilon * (1.0 - gamma) / gamma if gamma > 0 else math.inf
    cap = max_iter
    k = 0
    delta = math.inf
    while True:
        k += 1
        qq = r + gamma * mdp.expected_next(vv)
        v_new = tau * logsumexp(qq / tau, axis=1)
        v_new[term] = 0.0
        delta = float(np.max(np.abs(v_new - vv)))
        vv = v_new
        if delta < thresh:
            break
        if cap is None:
            cap = apriori_iterations(delta, thresh, gamma)
        if k >= cap:
            raise ConvergenceError(
                f"soft_value_iteration: no convergence after {k} backups (last change "
                f"{delta:.3g} ≥ threshold {thresh:.3g}). Raise max_iter or use a larger epsilon."
            )
    qq = r + gamma * mdp.expected_next(vv)
    v_out, pi_out = _soft_max(qq, tau)
    v_out[term] = 0.0
    pi_out[term] = 1.0 / n_a
    bound = gamma / (1.0 - gamma) * delta if gamma > 0 else 0.0
    return SoftValueResult(v_out, qq, pi_out, None, k, bound)


def occupancy(
    mdp: TabularMDP,
    policy: ArrayLike,
    *,
    horizon: int | None = None,
    initial: ArrayLike | None = None,
    method: str = "auto",
) -> Occupancy:
    """Discounted state (and state-action) visitation of a policy.

    Finite horizon ``H``::

        D[0] = initial
        D[t+1](s') = Σ_{s,a} D[t](s) · π[t](a|s) · P(s'|s,a)
        state = Σ_{t<H} γ^t D[t]

    ``horizon=None`` (γ < 1): ``state = Σ_{t≥0} γ^t D[t]`` solves ``(I − γ P_πᵀ) d = initial``
    (sparse LU up to ``DIRECT_SOLVE_MAX_STATES`` states, else the Neumann series to 1e-12).
    The measure is not normalized: ``Σ_s state(s) = Σ_t γ^t P(alive at t)`` (``1/(1−γ)`` without
    terminal states); multiply by ``1 − γ`` for a distribution. The expected return of the policy
    is ``Σ_{s,a} state_action(s,a)·r(s,a)``.

    Args:
        mdp: the MDP.
        policy: an ``(S,)`` int array, an ``(S, A)`` table (stationary), or an ``(H, S, A)``
            time-indexed table (finite horizon; e.g. :func:`soft_value_iteration`'s policy).
        horizon: ``H`` or ``None``; inferred from an ``(H, S, A)`` policy.
        initial: start distribution (default ``mdp.initial``).
        method: ``"auto"``, ``"direct"`` or ``"iterative"`` (infinite horizon only).

    Note:
        A terminal state ends the episode: the mass arriving there is recorded in
        ``terminal_arrival`` and leaves the process, and no action is taken there, so ``state``
        and ``state_action`` are 0 at terminal states. Without terminal states this is exactly the
        recursion above. :func:`rewardlab.irl.visitation` is the other convention (terminal states
        absorbing, each ``D[t]`` sums to 1) that MaxEnt IRL's recursion is written in; both agree
        on non-terminal states.

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import TabularMDP
        >>> P = np.zeros((2, 1, 2)); P[0, 0] = [0.5, 0.5]; P[1, 0, 1] = 1.0
        >>> mdp = TabularMDP(P, [[1.0], [0.0]], 0.9, terminal=[1], initial=[1.0, 0.0])
        >>> occ = occupancy(mdp, np.array([0, 0]))
        >>> round(float(occ.state[0]), 6), round(float(occ.terminal_arrival[1]), 6)
        (1.818182, 0.818182)
    """
    mu = np.asarray(mdp.initial if initial is None else initial, dtype=np.float64)
    n_s, n_a, gamma = mdp.n_states, mdp.n_actions, mdp.gamma
    if mu.shape != (n_s,):
        raise InvalidParameterError(
            f"occupancy: initial must have shape (S,) = ({n_s},), got {mu.shape}."
        )
    pol = np.asarray(policy)
    time_indexed = pol.ndim == 3
    if time_indexed:
        if pol.shape[1:] != (n_s, n_a):
            raise InvalidParameterError(
                f"occupancy: a time-indexed policy must be (H, S, A) with (S, A) = ({n_s}, {n_a}), "
                f"got shape {pol.shape}."
            )
        if horizon is not None and horizon != pol.shape[0]:
            raise InvalidParameterError(
                f"occupancy: horizon={horizon} does not match the policy's {pol.shape[0]} steps."
            )
        horizon = int(pol.shape[0])
        tables = [_stochastic(mdp, pol[t]) for t in range(horizon)]
    else:
        tables = [_stochastic(mdp, pol)]
    live = (~mdp.terminal).astype(np.float64)
    p = mdp.transitions
    if horizon is not None:
        if isinstance(horizon, bool) or int(horizon) < 1:
            raise InvalidParameterError(
                f"occupancy: horizon must be >= 1 or None, got {horizon!r}."
            )
        h = int(horizon)
        per_step = np.zeros((h, n_s))
        sa = np.zeros((n_s, n_a))
        arrival = mu * (1.0 - live)
        d = mu * live
        disc = 1.0
        for t in range(h):
            pi_t = tables[t] if time_indexed else tables[0]
            per_step[t] = d
            x = d[:, None] * pi_t
            sa += disc * x
            if t + 1 < h:
                nxt = np.asarray(p.T @ x.ravel())
                disc *= gamma
                arrival += disc * nxt * (1.0 - live)
                d = nxt * live
        return Occupancy(sa.sum(axis=1), sa, per_step, arrival)
    if gamma >= 1.0:
        raise InvalidParameterError(
            f"occupancy: horizon=None needs gamma < 1, got gamma={gamma}. Pass a finite horizon."
        )
    pi = tables[0]
    weights = sp.csr_matrix(
        (pi.ravel(), np.arange(n_s * n_a), np.arange(0, n_s * n_a + 1, n_a)), shape=(n_s, n_s * n_a)
    )
    p_pi = (weights @ p).tocsr()
    # only live states propagate mass: d = μ_live + γ P_πᵀ diag(live) d
    p_live = sp.diags(live) @ p_pi
    b = mu * live
    if method not in ("auto", "direct", "iterative"):
        raise InvalidParameterError(
            f"occupancy: method must be 'auto', 'direct' or 'iterative', got {method!r}."
        )
    if method == "auto":
        method = "direct" if n_s <= DIRECT_SOLVE_MAX_STATES else "iterative"
    m = p_live.T.tocsr()
    if method == "direct":
        a = sp.identity(n_s, format="csc") - gamma * m.multiply(live[:, None]).tocsc()
        d = np.atleast_1d(spla.spsolve(a, b))
    else:
        d = b.copy()
        term_k = b.copy()
        k = 0
        while True:
            k += 1
            term_k = gamma * (m @ term_k) * live
            d += term_k
            if float(np.abs(term_k).sum()) < 1e-12 * max(1.0, float(d.sum())):
                break
            if k > 100 * apriori_iterations(1.0, 1e-12, gamma):
                raise ConvergenceError("occupancy: the Neumann series did not converge.")
    # arrival at terminal states: one more step from live mass
    arrival = mu * (1.0 - live) + gamma * np.asarray(m @ d) * (1.0 - live)
    sa = d[:, None] * pi
    return Occupancy(sa.sum(axis=1), sa, None, arrival)


def _stochastic(mdp: TabularMDP, policy: ArrayLike) -> FloatArray:
    pi = as_policy(mdp, policy, "occupancy")
    if pi.ndim == 1:
        table = np.zeros((mdp.n_states, mdp.n_actions))
        table[np.arange(mdp.n_states), pi] = 1.0
        return table
    return np.asarray(pi, dtype=np.float64)
