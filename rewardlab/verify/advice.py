"""Exact verification of look-ahead advice ``F = γΦ(s', a') − Φ(s, a)`` on tabular MDPs.

The shaped reward depends on the next action ``a'``, which the policy picks, so "the shaped MDP"
is not an MDP over states with a reward table, and value iteration on one would answer a
different question. Two exact checks answer the right one (Wiewiora, Cottrell & Elkan, 2003):

1. **Control (what a Q-learner with advice converges to).** The shaped optimality operator,
   built from the shaped reward stream with ``a'`` the corrected greedy action,

   ``(T_Φ Q)(s, a) = Σ_s' P(s'|s,a) [R(s,a,s') + γΦ(s', b) − Φ(s, a) + γ Q(s', b)]``,
   ``b = argmax_b' [Q(s', b') + Φ(s', b')]`` (both terms 0 when ``s'`` is terminal),

   is iterated to its fixed point ``Q_shaped``. Since ``T_Φ Q + Φ = T(Q + Φ)`` (T the original
   Bellman optimality operator), it is a γ-contraction with fixed point ``Q* − Φ``; the report
   gives ``max |Q_shaped − (Q* − Φ)|`` (``Q*`` by :func:`rewardlab.mdp.value_iteration`) and
   compares the corrected greedy sets ``argmax (Q_shaped + Φ)`` with the original optimal sets.
2. **Policy (SARSA-style: what the shaped return of the corrected policy is).** For the
   corrected greedy policy π, the shaped reward with ``a' = π(s')`` is evaluated exactly on the
   state–action chain ``(s, a) → (s', π(s'))`` by a linear solve
   (:func:`shaped_policy_q`), independently of step 1, and compared with ``Q^π − Φ``; π's regret
   under the original reward is reported.

It also shows what goes wrong without the correction: the greedy policy of ``Q_shaped`` itself
(``argmax_a [Q*(s, a) − Φ(s, a)]``), the states where it differs and its regret.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from rewardlab.errors import ConvergenceError, InvalidParameterError, TermShapeError
from rewardlab.jsonable import to_jsonable
from rewardlab.mdp.solvers import (
    as_policy,
    greedy_policy,
    optimal_action_sets,
    policy_evaluation,
    progress_action_sets,
    q_values,
    value_iteration,
)
from rewardlab.mdp.tabular import TabularMDP
from rewardlab.verify.invariance import StateChange

__all__ = ["AdviceReport", "advice_invariance", "shaped_policy_q", "shaped_q_iteration"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class AdviceReport:
    """Result of :func:`advice_invariance`.

    Attributes:
        invariant: the corrected greedy policy of the shaped problem keeps every non-terminal
            state's optimal action set (within ``tol``) and the identity holds within ``tol``.
        identity_error: ``max |Q_shaped − (Q* − Φ)|`` over non-terminal states, ``Q_shaped`` the
            fixed point of the shaped optimality operator (step 1 of the module docstring).
        policy_identity_error: ``max |Q^π_shaped − (Q^π − Φ)|`` for the corrected greedy π, the
            left side from the shaped reward stream with ``a' = π(s')`` (step 2); with γ = 1
            over the pairs from which π terminates.
        corrected_changes: states whose corrected greedy set differs from the original optimal
            set (empty when ``invariant``).
        corrected_regret: ``V*(μ) − V^π(μ)`` under the original reward for the worst corrected
            greedy policy (over ties).
        uncorrected_changes: states where ``argmax Q_shaped`` differs from the optimal set.
        uncorrected_regret: regret of the worst uncorrected greedy policy (``inf`` if improper
            with γ = 1).
        optimal_value: ``V*(μ)``.
        terminal_potentials: ``{(s, a): Φ(s, a)}`` with ``|Φ| > tol`` at terminal states; the
            advice uses ``Φ = 0`` on termination whatever the table says, so these are notes.
        q_shaped: the fixed point ``Q_shaped``, ``(S, A)``.
        iterations: backups of the shaped operator.
        gamma, tol: the discount and tolerance.
    """

    invariant: bool
    identity_error: float
    policy_identity_error: float
    corrected_changes: list[StateChange]
    corrected_regret: float
    uncorrected_changes: list[StateChange]
    uncorrected_regret: float
    optimal_value: float
    terminal_potentials: dict[tuple[int, int], float]
    q_shaped: FloatArray = field(repr=False)
    iterations: int
    gamma: float
    tol: float

    @property
    def uncorrected_changed_states(self) -> list[int]:
        """The states where acting greedily on ``Q_shaped`` (no correction) changes the policy."""
        return [c.state for c in self.uncorrected_changes]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serializable dict (non-finite floats become ``None``)."""
        return to_jsonable(
            {
                "invariant": self.invariant,
                "identity_error": self.identity_error,
                "policy_identity_error": self.policy_identity_error,
                "corrected_changes": [c.__dict__ for c in self.corrected_changes],
                "corrected_regret": self.corrected_regret,
                "uncorrected_changes": [c.__dict__ for c in self.uncorrected_changes],
                "uncorrected_regret": self.uncorrected_regret,
                "optimal_value": self.optimal_value,
                "terminal_potentials": {
                    f"{s},{a}": v for (s, a), v in self.terminal_potentials.items()
                },
                "iterations": self.iterations,
                "gamma": self.gamma,
                "tol": self.tol,
            }
        )

    def summary(self) -> str:
        """A readable multi-line summary."""
        verdict = "INVARIANT (corrected)" if self.invariant else "NOT INVARIANT"
        lines = [
            f"look-ahead advice: {verdict} (γ = {self.gamma}, tol {self.tol:g})",
            f"  identity max|Q_shaped − (Q* − Φ)|: {self.identity_error:.3g}",
            f"  policy identity max|Q^π_shaped − (Q^π − Φ)|: {self.policy_identity_error:.3g}",
            f"  corrected policy argmax(Q_shaped + Φ): {len(self.corrected_changes)} changed "
            f"state(s), regret {self.corrected_regret:.6g}",
            f"  uncorrected policy argmax(Q_shaped): {len(self.uncorrected_changes)} changed "
            f"state(s), regret {self.uncorrected_regret:.6g} (no guarantee without the correction)",
        ]
        if self.terminal_potentials:
            lines.append(
                f"  note: Φ ≠ 0 at {len(self.terminal_potentials)} terminal (s, a); the advice "
                "uses Φ = 0 on termination"
            )
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()


def _phi_table(phi: Any, mdp: TabularMDP) -> FloatArray:
    n_s, n_a = mdp.n_states, mdp.n_actions
    if callable(phi):
        s = np.repeat(np.arange(n_s), n_a)
        a = np.tile(np.arange(n_a), n_s)
        vals = np.asarray(phi(s, a), dtype=np.float64)
        name = getattr(phi, "__name__", type(phi).__name__)
        if vals.shape != (n_s * n_a,):
            raise TermShapeError(
                f"advice_invariance: potential {name}(states, actions) must be vectorized and "
                f"return one value per pair, shape ({n_s * n_a},), got {vals.shape}."
            )
        arr = vals.reshape(n_s, n_a)
    else:
        arr = np.asarray(phi, dtype=np.float64)
        if arr.shape != (n_s, n_a):
            raise TermShapeError(
                f"advice_invariance: a state-action potential must be an (S, A) = ({n_s}, {n_a}) "
                f"table, got shape {arr.shape}. For a state potential Φ(s) use "
                "rl.verify.invariance(mdp, potential=...)."
            )
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        s0, a0 = (int(x) for x in bad[0])
        raise InvalidParameterError(
            f"advice_invariance: Φ(s={s0}, a={a0}) = {arr[s0, a0]!r} is not finite."
        )
    return arr


def shaped_q_iteration(
    mdp: TabularMDP, phi: ArrayLike, *, epsilon: float = 1e-9, max_iter: int | None = None
) -> tuple[FloatArray, int]:
    """The fixed point of the shaped optimality operator ``T_Φ`` (module docstring, step 1).

    Each backup computes, per stored transition, the shaped reward
    ``R(s,a,s') + γΦ(s', b) − Φ(s, a)`` with ``b`` the corrected greedy action at ``s'`` (and
    ``Φ(s', b) = Q(s', b) = 0`` for a terminal ``s'``), then the expectation over ``P``. The
    stop ``‖Q_{k+1} − Q_k‖∞ < ε(1−γ)/(2γ)`` gives ``‖Q_{k+1} − Q_shaped‖∞ < ε/2`` (γ-contraction);
    with γ = 1 the stop ``< ε`` is a heuristic, as in :func:`rewardlab.mdp.value_iteration`.
    The iteration starts at ``Q_0 = −Φ`` (``Q_0 + Φ = 0``, value iteration's ``V_0 = 0``).
    Returns ``(Q_shaped (S, A), iterations)``; Q is 0 at terminal states.
    """
    phi_t = np.asarray(phi, dtype=np.float64)
    gamma, term = mdp.gamma, mdp.terminal
    n_s, n_a = mdp.n_states, mdp.n_actions
    p = mdp.transitions
    s2 = mdp.entry_next_states()
    rows = np.repeat(np.arange(n_s * n_a), np.diff(p.indptr))
    live_next = ~term[s2]
    r_entries = mdp.transition_reward
    phi_sa_rows = phi_t.reshape(-1)[rows]
    thresh = epsilon * (1 - gamma) / (2 * gamma) if 0 < gamma < 1 else epsilon
    cap = max_iter if max_iter is not None else (100_000 if gamma == 1.0 else 1_000_000)
    live_rows = np.repeat(~term, n_a)
    # Q_0 = −Φ, i.e. Q_0 + Φ = 0 as value iteration's V_0 = 0: with γ < 1 the start does not
    # matter; with γ = 1 zero-reward loops make the fixed point depend on it, and from above
    # (Q_0 + Φ > V*) a loop could keep a value it never earns.
    q = np.where(live_rows.reshape(n_s, n_a), -phi_t, 0.0)
    starts = p.indptr[:-1]
    for k in range(1, cap + 1):
        b = np.argmax(q + phi_t, axis=1)  # corrected greedy next action per state
        phi_b = phi_t[np.arange(n_s), b]
        q_b = q[np.arange(n_s), b]
        f = np.where(live_next, gamma * phi_b[s2], 0.0) - phi_sa_rows  # the advice per entry
        boot = np.where(live_next, gamma * q_b[s2], 0.0)
        # every row of P has at least one entry (rows sum to 1), so reduceat sums each row
        new = np.add.reduceat(p.data * (r_entries + f + boot), starts)
        new = np.where(live_rows, new, 0.0).reshape(n_s, n_a)
        delta = float(np.max(np.abs(new - q))) if new.size else 0.0
        q = new
        if gamma == 0.0 or delta < thresh:
            return q, k
    raise ConvergenceError(
        f"shaped_q_iteration: no convergence in {cap} backups (γ = {gamma}); with γ = 1 every "
        "policy must reach a terminal state. Use γ < 1 or raise max_iter."
    )


def shaped_policy_q(mdp: TabularMDP, phi: ArrayLike, policy: ArrayLike) -> FloatArray:
    """``Q^π_shaped(s, a)``: the expected shaped return of ``(s, a)`` then π, exactly (step 2).

    The shaped reward ``R(s,a,s') + γΦ(s', a') − Φ(s, a)`` with ``a' ~ π(·|s')`` (``Φ(s', ·) = 0``
    for a terminal ``s'``) lives on the Markov chain of state–action pairs
    ``(s, a) → (s', a')``, with probability ``P(s'|s,a)·π(a'|s')``; this builds that chain as a
    :class:`~rewardlab.mdp.TabularMDP` with ``S·A`` states and one action and solves it with
    :func:`rewardlab.mdp.policy_evaluation` (a sparse LU solve). It is what SARSA with advice
    learns for its behaviour policy π. ``policy`` is an int array ``(S,)`` of actions or a
    stochastic ``(S, A)`` table (e.g. ε-greedy). Returns ``(S, A)``; 0 at terminal states, and
    with γ = 1 NaN for the pairs from which π never reaches a terminal state (no finite return).
    """
    pi = as_policy(mdp, policy, "shaped_policy_q")
    phi_t = np.asarray(phi, dtype=np.float64)
    n_s, n_a, gamma = mdp.n_states, mdp.n_actions, mdp.gamma
    term = mdp.terminal
    if pi.ndim == 1:
        pi = np.eye(n_a)[pi]
    p = mdp.transitions
    rows0 = np.repeat(np.arange(n_s * n_a), np.diff(p.indptr))
    s2_0 = mdp.entry_next_states()
    # one chain entry per stored transition and next action: (s, a) → (s', a')
    rows, s2, a2 = np.repeat(rows0, n_a), np.repeat(s2_0, n_a), np.tile(np.arange(n_a), rows0.size)
    prob = np.repeat(p.data, n_a) * pi[s2, a2]
    r = np.repeat(mdp.transition_reward, n_a)
    keep = prob > 0
    rows, s2, a2, prob, r = rows[keep], s2[keep], a2[keep], prob[keep], r[keep]
    live_next = ~term[s2]
    f = np.where(live_next, gamma * phi_t[s2, a2], 0.0) - phi_t.reshape(-1)[rows]
    cols = s2 * n_a + a2
    shape = (n_s * n_a, n_s * n_a)
    chain_p = sp.csr_matrix((prob, (rows, cols)), shape=shape)
    chain_r = sp.csr_matrix((r + f, (rows, cols)), shape=shape)
    chain_term = np.repeat(term, n_a)
    stuck = np.zeros(n_s * n_a, dtype=bool)
    if gamma == 1.0:  # pairs that never reach a terminal state have no finite shaped return
        reach = chain_term.copy()
        while True:
            grown = reach | (chain_p @ reach.astype(np.float64) > 0)
            if np.array_equal(grown, reach):
                break
            reach = grown
        stuck = ~reach
    chain = TabularMDP(chain_p, chain_r, gamma, terminal=chain_term | stuck, absorb_terminal=True)
    v = policy_evaluation(chain, np.zeros(n_s * n_a, dtype=np.int64), method="direct")
    v[stuck] = np.nan
    return v.reshape(n_s, n_a)


def _changes(
    a_o: NDArray[np.bool_],
    a_x: NDArray[np.bool_],
    pi_o: NDArray[np.int64],
    q_x: FloatArray,
    live: NDArray[np.bool_],
) -> list[StateChange]:
    states = np.arange(a_o.shape[0])
    pi_x = np.where(a_x[states, pi_o], pi_o, greedy_policy(q_x, a_x))
    mask = live & np.any(a_o != a_x, axis=1)
    return [
        StateChange(
            state=int(s),
            old_actions=tuple(int(v) for v in np.flatnonzero(a_o[s])),
            new_actions=tuple(int(v) for v in np.flatnonzero(a_x[s])),
            old_action=int(pi_o[s]),
            new_action=int(pi_x[s]),
        )
        for s in np.flatnonzero(mask)
    ]


def _worst_regret(
    mdp: TabularMDP, allowed: NDArray[np.bool_], opt: float, eps: float, tol: float
) -> float:
    try:
        worst = value_iteration(mdp, epsilon=eps, allowed=allowed, minimize=True)
    except ConvergenceError:
        return math.inf
    regret = max(0.0, opt - float(mdp.initial @ worst.values))
    return 0.0 if regret <= tol * 1e-3 else regret


def advice_invariance(
    mdp: TabularMDP, potential: Any, *, tol: float = 1e-6, epsilon: float | None = None
) -> AdviceReport:
    """Prove or refute that look-ahead advice with ``Φ(s, a)``, corrected, keeps the optimal policy.

    Args:
        mdp: the tabular MDP (its γ is the learner's and the advice's discount).
        potential: ``Φ(s, a)`` as an ``(S, A)`` table or a vectorized callable
            ``Φ(states, actions) -> (n,)``.
        tol: tolerance of the optimal action sets ``{a : Q ≥ max Q − tol}`` and of the verdict.
        epsilon: accuracy of both fixed points (default ``tol/1000``).

    What is checked and why is in the module docstring. ``invariant`` is the guarantee of
    Wiewiora et al. (2003): it holds for every Φ when the agent acts on ``Q_shaped + Φ``; the
    uncorrected fields show what happens when it does not.

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import gridworld
        >>> mdp = gridworld(["S..G"], gamma=0.9)
        >>> phi = np.zeros((4, 4)); phi[:3, 2] = 2.0   # strongly advise "right" (good advice)
        >>> rep = advice_invariance(mdp, phi)
        >>> rep.invariant, rep.identity_error < 1e-6, rep.corrected_regret
        (True, True, 0.0)
        >>> rep.uncorrected_changed_states, round(rep.uncorrected_regret, 4)  # argmax Q_shaped
        ([0, 1, 2], 0.81)
    """
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not tol > 0:
        raise InvalidParameterError(f"advice_invariance: tol must be a number > 0, got {tol!r}.")
    eps = float(tol) * 1e-3 if epsilon is None else float(epsilon)
    phi = _phi_table(potential, mdp)
    term = mdp.terminal
    live = ~term
    base = value_iteration(mdp, epsilon=eps)
    q_sh, iters = shaped_q_iteration(mdp, phi, epsilon=eps)
    phi_live = np.where(live[:, None], phi, 0.0)
    diff = np.abs(q_sh - (base.q - phi_live))[live]
    identity = float(diff.max()) if diff.size else 0.0
    a_o = optimal_action_sets(base.q, tol)
    a_c = optimal_action_sets(q_sh + phi_live, tol)
    a_u = optimal_action_sets(q_sh, tol)
    if mdp.gamma == 1.0:
        a_o, a_c, a_u = (progress_action_sets(mdp, x) for x in (a_o, a_c, a_u))
    pi_o = greedy_policy(base.q, a_o)
    corrected = _changes(a_o, a_c, pi_o, q_sh + phi_live, live)
    uncorrected = _changes(a_o, a_u, pi_o, q_sh, live)
    opt = float(mdp.initial @ base.values)
    corrected_regret = _worst_regret(mdp, a_c, opt, eps, tol)
    uncorrected_regret = _worst_regret(mdp, a_u, opt, eps, tol)
    pi_c = greedy_policy(q_sh + phi_live, a_c)
    q_pi_sh = shaped_policy_q(mdp, phi, pi_c)
    q_pi = q_values(mdp, policy_evaluation(mdp, pi_c))
    pdiff = np.abs(q_pi_sh - (q_pi - phi_live))[live]
    pdiff = pdiff[np.isfinite(pdiff)]  # γ = 1: pairs that never terminate are left out
    policy_identity = float(pdiff.max()) if pdiff.size else 0.0
    noted = np.argwhere(term[:, None] & (np.abs(phi) > tol))
    terminal_potentials = {(int(s), int(a)): float(phi[s, a]) for s, a in noted}
    invariant = not corrected and identity <= tol and policy_identity <= tol
    return AdviceReport(
        invariant=invariant,
        identity_error=identity,
        policy_identity_error=policy_identity,
        corrected_changes=corrected,
        corrected_regret=corrected_regret,
        uncorrected_changes=uncorrected,
        uncorrected_regret=uncorrected_regret,
        optimal_value=opt,
        terminal_potentials=terminal_potentials,
        q_shaped=q_sh,
        iterations=iters,
        gamma=mdp.gamma,
        tol=float(tol),
    )
