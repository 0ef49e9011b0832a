"""The forward passes of MaxEnt / MCE IRL: soft value iteration and occupancy measures.

Finite horizon ``H`` (Ziebart et al. 2010, eqs. 9.1–9.3 of Ziebart's thesis)::

    Q[H−1] = r
    Q[t]   = r + γ · Σ_s' P(s'|s,a) · V[t+1](s')
    V[t]   = logsumexp_a Q[t](s, a)
    π[t]   = exp(Q[t] − V[t])

    D[0]   = μ₀                                  (the initial distribution)
    D[t+1] = Σ_{s,a} D[t](s) · π[t](a|s) · P(·|s,a)      for t = 0 … H−1
    D_disc = Σ_{t<H} γ^t · D[t]

Rewards are collected at the ``H`` decision steps ``t = 0 … H−1``, so the discounted occupancy
that feature expectations use stops at ``t = H−1``. ``D[H]`` is returned (it is where the last
action leads) but never weighted: adding it, as some libraries do, makes the IRL gradient
inconsistent with soft value iteration. ``horizon=None`` is the discounted infinite horizon
(γ < 1): ``V, Q, π`` have no time axis and ``D_disc = Σ_{t≥0} γ^t D[t]`` solves
``(I − γ P_πᵀ) D_disc = μ₀``.

:func:`soft_value_iteration` is :func:`rewardlab.mdp.soft_value_iteration` (one implementation;
its result unpacks as ``V, Q, π``).

Terminal states end the episode: their reward and soft value are 0 and their policy row is
uniform (unused). Transitions keep them absorbing, so every ``D[t]`` sums to 1 and
``Σ_s D_disc(s) = (1 − γ^H)/(1 − γ)`` (``H`` at γ = 1; ``1/(1 − γ)`` for the infinite horizon).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rewardlab.errors import InvalidParameterError
from rewardlab.irl.kernel import Dynamics
from rewardlab.mdp.soft import soft_value_iteration
from rewardlab.mdp.tabular import TabularMDP

__all__ = [
    "Visitation",
    "feature_expectations",
    "soft_value_iteration",
    "state_action_occupancy",
    "visitation",
]

FloatArray = NDArray[np.float64]


class Visitation(NamedTuple):
    """``D, D_disc`` of :func:`visitation` (unpacks as a 2-tuple).

    Attributes:
        per_step: ``D`` — ``(H+1, S)`` with ``D[0] = μ₀``; ``None`` for the infinite horizon.
        discounted: ``D_disc = Σ_{t<H} γ^t D[t]`` — ``(S,)``.
    """

    per_step: FloatArray | None
    discounted: FloatArray


def policy_table(mdp: TabularMDP, policy: ArrayLike, where: str) -> FloatArray:
    """An ``(S, A)`` or ``(H, S, A)`` stochastic table from ``(S,)`` ints or probability tables."""
    n_s, n_a = mdp.n_states, mdp.n_actions
    pol = np.asarray(policy)
    if pol.shape == (n_s,) and np.issubdtype(pol.dtype, np.integer):
        bad = np.flatnonzero((pol < 0) | (pol >= n_a))
        if bad.size:
            raise InvalidParameterError(
                f"{where}: policy[{int(bad[0])}] = {int(pol[bad[0]])} is not an action in "
                f"[0, {n_a})."
            )
        table = np.zeros((n_s, n_a))
        table[np.arange(n_s), pol] = 1.0
        return table
    if pol.ndim not in (2, 3) or pol.shape[-2:] != (n_s, n_a):
        raise InvalidParameterError(
            f"{where}: policy must be (S,) action indices, an (S, A) = ({n_s}, {n_a}) table or an "
            f"(H, S, A) time-indexed table, got shape {pol.shape}."
        )
    table = np.asarray(pol, dtype=np.float64)
    if not np.all(np.isfinite(table)) or np.any(table < 0):
        raise InvalidParameterError(f"{where}: policy probabilities must be finite and >= 0.")
    sums = table.sum(axis=-1)
    off = np.argwhere(np.abs(sums - 1.0) > 1e-6)
    if off.size:
        idx = tuple(int(i) for i in off[0])
        raise InvalidParameterError(
            f"{where}: policy row {idx} sums to {float(sums[idx])!r}, not 1; pass π(a|s) with "
            "Σ_a π(a|s) = 1."
        )
    return table


def _resolve(
    mdp: TabularMDP, policy: ArrayLike, horizon: int | None, initial: ArrayLike | None, where: str
) -> tuple[FloatArray, int | None, FloatArray]:
    pi = policy_table(mdp, policy, where)
    if pi.ndim == 3:
        if horizon is not None and int(horizon) != pi.shape[0]:
            raise InvalidParameterError(
                f"{where}: horizon={horizon} does not match the policy's {pi.shape[0]} steps."
            )
        horizon = int(pi.shape[0])
    if horizon is not None:
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise InvalidParameterError(
                f"{where}: horizon must be an integer >= 1 or None, got {horizon!r}."
            )
    elif mdp.gamma >= 1.0:
        raise InvalidParameterError(
            f"{where}: horizon=None (infinite, discounted) needs gamma < 1, got gamma="
            f"{mdp.gamma}. Pass a finite horizon or use mdp.with_gamma(0.99)."
        )
    mu = np.asarray(mdp.initial if initial is None else initial, dtype=np.float64)
    if mu.shape != (mdp.n_states,) or np.any(mu < 0) or abs(float(mu.sum()) - 1.0) > 1e-6:
        raise InvalidParameterError(
            f"{where}: initial must be a distribution of shape (S,) = ({mdp.n_states},), got "
            f"shape {mu.shape}."
        )
    return pi, horizon, mu


def visitation(
    mdp: TabularMDP,
    policy: ArrayLike,
    *,
    horizon: int | None = None,
    initial: ArrayLike | None = None,
) -> Visitation:
    """State visitation of a policy: ``D (H+1, S)`` per step and ``D_disc (S,)`` (module doc).

    Args:
        mdp: the MDP.
        policy: ``(S,)`` action indices, a stationary ``(S, A)`` table or an ``(H, S, A)``
            time-indexed table (e.g. the ``π`` of :func:`soft_value_iteration`).
        horizon: ``H``; inferred from an ``(H, S, A)`` policy; ``None`` with a stationary policy
            is the discounted infinite horizon (then ``D`` is ``None``).
        initial: start distribution ``μ₀`` (default ``mdp.initial``).

    Note:
        Unlike :func:`rewardlab.mdp.occupancy`, which drops the mass that reached a terminal state
        (its "occupancy" counts live visits only), ``D`` keeps it there (terminal states are
        absorbing), so each row of ``D`` sums to 1 — the recursion exactly as written in the
        module doc; hence the different name. Both agree on non-terminal states.

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import TabularMDP
        >>> P = np.zeros((2, 1, 2)); P[:, 0, 1] = 1.0   # state 0 -> state 1 -> state 1
        >>> mdp = TabularMDP(P, np.zeros((2, 1)), 0.5, initial=[1.0, 0.0])
        >>> D, D_disc = visitation(mdp, np.zeros(2, int), horizon=2)
        >>> D.tolist(), D_disc.tolist()                # D_disc = D[0] + 0.5·D[1]
        ([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]], [1.0, 0.5])
    """
    pi, h, mu = _resolve(mdp, policy, horizon, initial, "visitation")
    dyn = Dynamics(mdp)
    if h is None:
        return Visitation(None, dyn.visitation_infinite(pi, mu))
    d, d_disc = dyn.visitation(pi, h, mu)
    return Visitation(d, d_disc)


def state_action_occupancy(
    mdp: TabularMDP,
    policy: ArrayLike,
    *,
    horizon: int | None = None,
    initial: ArrayLike | None = None,
) -> FloatArray:
    """``Σ_{t<H} γ^t D[t](s)·π[t](a|s)`` as ``(S, A)``; arguments as :func:`visitation`.

    The expected discounted return of the policy is ``Σ_{s,a} occupancy(s,a)·r(s,a)``.

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import TabularMDP
        >>> P = np.zeros((1, 2, 1)); P[0, :, 0] = 1.0
        >>> state_action_occupancy(TabularMDP(P, [[0.0, 0.0]], 0.5), [[0.25, 0.75]],
        ...                        horizon=2).tolist()
        [[0.375, 1.125]]
    """
    pi, h, mu = _resolve(mdp, policy, horizon, initial, "state_action_occupancy")
    dyn = Dynamics(mdp)
    if h is None:
        return dyn.visitation_infinite(pi, mu)[:, None] * pi
    d, _ = dyn.visitation(pi, h, mu)
    return dyn.state_action(d, pi, h)


def feature_expectations(
    mdp: TabularMDP,
    policy: ArrayLike,
    features: ArrayLike,
    *,
    horizon: int | None = None,
    initial: ArrayLike | None = None,
) -> FloatArray:
    """Discounted feature expectations ``E_π[Σ_{t<H} γ^t φ(s_t, a_t)]`` over non-terminal steps.

    ``features`` is ``(S, F)`` (state features) or ``(S, A, F)``; terminal states contribute 0
    (an episode ends there). These are the quantities MaxEnt IRL matches.

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import TabularMDP
        >>> P = np.zeros((1, 2, 1)); P[0, :, 0] = 1.0
        >>> mdp = TabularMDP(P, [[0.0, 0.0]], 0.5)
        >>> feature_expectations(mdp, [[1.0, 0.0]], np.ones((1, 1)), horizon=3).tolist()
        [1.75]
    """
    x = np.asarray(features, dtype=np.float64)
    n_s, n_a = mdp.n_states, mdp.n_actions
    live = ~mdp.terminal
    if x.ndim == 2 and x.shape[0] == n_s:
        _, d_disc = visitation(mdp, policy, horizon=horizon, initial=initial)
        return np.asarray((d_disc * live) @ x)
    if x.ndim == 3 and x.shape[:2] == (n_s, n_a):
        d_sa = state_action_occupancy(mdp, policy, horizon=horizon, initial=initial)
        return np.asarray(np.einsum("sa,saf->f", d_sa * live[:, None], x))
    raise InvalidParameterError(
        f"feature_expectations: features must be (S, F) or (S, A, F) with (S, A) = ({n_s}, {n_a}), "
        f"got shape {x.shape}."
    )
