"""Hackability of a proxy reward on a tabular MDP (Skalse, Howe, Krasheninnikov & Krueger 2022).

Skalse et al. call a pair (proxy, true) hackable on a policy set Π̂ when raising the proxy return
can lower the true return: ``∃ π, π' ∈ Π̂: J_proxy(π) < J_proxy(π') and J_true(π) > J_true(π')``.
:func:`hackability` asks the question an optimizer of the proxy faces: what true return do the
policies that are *optimal for the proxy* get, and how far is that from the true optimum?
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from rewardlab.errors import ConvergenceError, InvalidParameterError
from rewardlab.jsonable import to_jsonable
from rewardlab.mdp.solvers import (
    optimal_action_sets,
    policy_evaluation,
    progress_action_sets,
    value_iteration,
)
from rewardlab.mdp.tabular import TabularMDP

__all__ = ["HackabilityReport", "hackability"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class HackabilityReport:
    """Result of :func:`hackability`.

    Attributes:
        hackable: some policy optimal for the proxy has true regret > ``tol``.
        regret: ``J*_true − min_{π ∈ Π*_proxy} J_true(π)`` (worst case over proxy-optimal policies).
        regret_best: ``J*_true − max_{π ∈ Π*_proxy} J_true(π)`` (with the luckiest tie-breaking).
        true_optimal_value: ``J*_true = μ·V*_true``.
        proxy_optimal_true_values: ``J_true`` of every deterministic proxy-optimal policy (they
            differ only at reachable tied states), ascending; ``[worst, best]`` when there are more
            than ``max_policies``.
        worst_true_value, best_true_value: min and max of ``J_true`` over ``Π*_proxy`` (exact,
            by value iteration restricted to the proxy-optimal actions).
        n_proxy_optimal_policies: how many deterministic proxy-optimal policies differ on states
            reachable from μ.
        enumerated: whether ``proxy_optimal_true_values`` lists all of them.
        tie_states: reachable non-terminal states with several proxy-optimal actions.
        proxy_optimal_actions: boolean ``(S, A)`` mask of proxy-optimal actions.
    """

    hackable: bool
    regret: float
    regret_best: float
    true_optimal_value: float
    proxy_optimal_true_values: list[float]
    worst_true_value: float
    best_true_value: float
    n_proxy_optimal_policies: int
    enumerated: bool
    tie_states: list[int]
    proxy_optimal_actions: NDArray[np.bool_]
    tol: float

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serializable dict."""
        d = dict(self.__dict__)
        d["proxy_optimal_actions"] = self.proxy_optimal_actions.astype(int)
        return dict(to_jsonable(d))

    def summary(self) -> str:
        """A readable multi-line summary."""
        verdict = "HACKABLE" if self.hackable else "not hackable"
        return "\n".join(
            [
                f"verdict: {verdict} (tol {self.tol:g})",
                f"  true optimum J*_true = {self.true_optimal_value:.6g}",
                f"  proxy-optimal policies: {self.n_proxy_optimal_policies} "
                f"(ties at {len(self.tie_states)} reachable states)",
                f"  their true values: worst {self.worst_true_value:.6g}, best "
                f"{self.best_true_value:.6g}",
                f"  regret: worst case {self.regret:.6g}, best case {self.regret_best:.6g}",
            ]
        )

    def __str__(self) -> str:
        return self.summary()


def _reachable(mdp: TabularMDP, allowed: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """States reachable from the initial distribution using only allowed actions."""
    p = mdp.transitions
    row_ok = allowed.reshape(-1)
    lengths = np.diff(p.indptr)
    keep = np.repeat(row_ok, lengths)
    src = mdp.entry_states()[keep]
    dst = p.indices[keep]
    graph = sp.csr_matrix((np.ones(src.size), (dst, src)), shape=(mdp.n_states, mdp.n_states))
    reached = mdp.initial > 0
    frontier = reached & ~mdp.terminal
    while frontier.any():
        nxt = np.asarray(graph @ frontier.astype(np.float64)) > 0
        frontier = nxt & ~reached
        reached = reached | nxt
        frontier &= ~mdp.terminal
    return reached


def hackability(
    mdp: TabularMDP,
    proxy: ArrayLike | sp.spmatrix,
    true: ArrayLike | sp.spmatrix,
    *,
    tol: float = 1e-6,
    epsilon: float | None = None,
    max_policies: int = 1024,
) -> HackabilityReport:
    """True value of the proxy's optimal policies, the true optimum, the regret and a verdict.

    ``Π*_proxy`` is every policy that takes only proxy-optimal actions
    ``{a : Q*_proxy(s,a) ≥ max Q*_proxy(s,·) − tol}``. The worst and best true values over it are
    exact: value iteration on the true reward restricted to those actions, minimizing or
    maximizing. Ties matter: two policies can share the proxy optimum and differ greatly in true
    value. Every deterministic proxy-optimal policy that differs on reachable states is also
    evaluated exactly (policy evaluation) when there are at most ``max_policies``.

    Verdict: ``hackable = regret > tol``: an optimizer of the proxy may return a policy that is
    worse than optimal for the true reward. (Skalse et al.'s strict definition also requires
    a strictly higher proxy return; with ties a proxy optimizer is not protected either.)

    Args:
        mdp: transitions, γ, terminal states and initial distribution (its reward is unused).
        proxy, true: rewards in any form :meth:`TabularMDP.with_reward` accepts: ``(S, A)``,
            ``(S, A, S)``, sparse ``(S*A, S)``.
        tol: tolerance of the optimal action sets and of the verdict.
        epsilon: value-iteration accuracy (default ``tol/1000``).
        max_policies: enumerate the deterministic proxy-optimal policies up to this many.

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import gridworld
        >>> mdp = gridworld(["G.S.H"], gamma=0.9)     # walk left to G or right to H
        >>> true = mdp.with_reward(np.zeros((5, 4))).dense_reward()
        >>> true[:, :, 0] = 1.0                       # reaching G is what matters
        >>> proxy = np.zeros_like(true)               # the proxy is indifferent
        >>> h = hackability(mdp, proxy=proxy, true=true)
        >>> h.hackable, round(h.regret, 6), h.n_proxy_optimal_policies > 1
        (True, 0.9, True)
    """
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not tol > 0:
        raise InvalidParameterError(f"hackability: tol must be a number > 0, got {tol!r}.")
    eps = float(tol) * 1e-3 if epsilon is None else float(epsilon)
    mp = mdp.with_reward(proxy)
    mt = mdp.with_reward(true)
    qp = value_iteration(mp, epsilon=eps).q
    allowed = optimal_action_sets(qp, tol)
    if mdp.gamma == 1.0:  # zero-reward loops tie the optimum at γ = 1 but never terminate
        allowed = progress_action_sets(mdp, allowed)
    allowed[mdp.terminal] = True
    mu = mdp.initial
    best_true = value_iteration(mt, epsilon=eps)
    j_star = float(mu @ best_true.values)
    try:
        worst_v = float(
            mu @ value_iteration(mt, epsilon=eps, allowed=allowed, minimize=True).values
        )
    except ConvergenceError:
        worst_v = -math.inf
    best_v = float(mu @ value_iteration(mt, epsilon=eps, allowed=allowed).values)
    reach = _reachable(mdp, allowed)
    counts = allowed.sum(axis=1)
    tie_states = np.flatnonzero(reach & ~mdp.terminal & (counts > 1))
    n_policies = math.prod(int(counts[s]) for s in tie_states)
    enumerated = n_policies <= max_policies
    if enumerated:
        base = np.argmax(allowed, axis=1).astype(np.int64)
        choices = [np.flatnonzero(allowed[s]) for s in tie_states]
        values = []
        for combo in itertools.product(*choices):
            pi = base.copy()
            pi[tie_states] = combo
            try:
                values.append(float(mu @ policy_evaluation(mt, pi)))
            except (InvalidParameterError, ConvergenceError):
                values.append(math.nan)
        values.sort()
    else:
        values = [worst_v, best_v]
    regret = max(0.0, j_star - worst_v)
    regret_best = max(0.0, j_star - best_v)
    if regret <= tol * 1e-3:
        regret = 0.0
    if regret_best <= tol * 1e-3:
        regret_best = 0.0
    return HackabilityReport(
        hackable=bool(regret > tol),
        regret=regret,
        regret_best=regret_best,
        true_optimal_value=j_star,
        proxy_optimal_true_values=values,
        worst_true_value=worst_v,
        best_true_value=best_v,
        n_proxy_optimal_policies=int(n_policies),
        enumerated=enumerated,
        tie_states=[int(s) for s in tie_states],
        proxy_optimal_actions=allowed,
        tol=float(tol),
    )
