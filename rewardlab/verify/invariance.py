"""Exact proof or refutation that a shaping keeps the optimal policies of a tabular MDP.

Theory (Ng, Harada & Russell 1999): with ``F(s,a,s') = γΦ(s') − Φ(s)`` and ``Φ = 0`` at every
terminal state, any episode's shaped return telescopes to ``G − Φ(s_0)``, hence
``Q*_shaped(s,a) = Q*(s,a) − Φ(s)`` (note the minus sign) and the optimal action sets are equal.
:func:`invariance` checks this numerically on the MDP, and for a shaping that is not of that form
it shows what changes: states, regret, reward cycles, terminal potentials.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components

from rewardlab.errors import ConvergenceError, InvalidParameterError, TermShapeError
from rewardlab.jsonable import to_jsonable
from rewardlab.mdp.solvers import (
    ValueIterationResult,
    greedy_policy,
    optimal_action_sets,
    policy_model,
    progress_action_sets,
    value_iteration,
)
from rewardlab.mdp.tabular import TabularMDP
from rewardlab.verify.fit import PotentialFit, fit_potential

__all__ = ["Cycle", "InvarianceReport", "StateChange", "invariance"]

FloatArray = NDArray[np.float64]
_GAMMA1_VERIFY_MAX_ITER = 20_000


@dataclass(frozen=True)
class StateChange:
    """A state whose optimal action set differs after shaping."""

    state: int
    old_actions: tuple[int, ...]
    new_actions: tuple[int, ...]
    old_action: int
    new_action: int


@dataclass(frozen=True)
class Cycle:
    """A loop of the shaped-optimal policy that pays the shaping and needs a changed action.

    ``states`` is a strongly connected set of the policy's Markov chain (no terminal state), with
    the action taken in each; ``escape_per_step`` is 0 when the set is closed (the agent never
    leaves: the loop is forever) and otherwise the probability per step of leaving it in the
    long run, ``1 − ρ(P_C)`` (ρ the spectral radius of the chain restricted to the set). With μ
    the stationary (closed) or quasi-stationary (left Perron vector of ``P_C``) distribution and
    ``f`` the expected shaping per step, ``gain_per_step = μ·f`` and ``gain_per_cycle =
    gain_per_step / μ(entry_state)``: the expected shaping collected between two visits of
    ``entry_state`` (Kac's lemma; exact for a closed set). For a deterministic loop this is the
    plain sum of ``F`` around it. ``reward_per_step`` is the original reward per step there.
    """

    states: tuple[int, ...]
    actions: tuple[int, ...]
    entry_state: int
    gain_per_cycle: float
    gain_per_step: float
    reward_per_step: float
    escape_per_step: float


@dataclass(frozen=True)
class InvarianceReport:
    """Result of :func:`invariance`.

    Attributes:
        invariant: every non-terminal state keeps its optimal action set (within ``tol``).
        potential_based: the shaping is ``γΦ(s') − Φ(s)`` (given as a potential, or fitted
            exactly from ``F``).
        identity_error: ``max |Q*_shaped − (Q* − Φ)|`` over non-terminal states (Φ fitted by
            least squares when an ``F`` was given); ``inf`` if the shaped values diverge.
        action_sets_unchanged: same as ``invariant``.
        changed_states: the states whose optimal action set changed.
        changes: for each changed state, the old and new action sets and greedy actions.
        regret: ``V*(μ) − min_{π optimal for the shaped reward} V^π(μ)`` under the original
            reward from the initial distribution μ (the worst case over ties; ``inf`` if unbounded).
        optimal_value: ``V*(μ)`` under the original reward.
        shaped_policy_value: the true value of the worst shaped-optimal policy.
        cycles: positive-shaping loops of the shaped-optimal policy that contain a changed action
            (closed loops first, then by gain).
        terminal_potentials: terminal states with ``|Φ| > tol`` (which breaks invariance for γ < 1).
        shaped_unbounded: with γ = 1 the shaped values did not converge (a positive cycle).
        potential: the Φ used (given, or fitted from ``F``).
        fit: the :class:`~rewardlab.verify.PotentialFit` when ``F`` was given.
        gamma, tol: the discount and tolerance used.
    """

    invariant: bool
    potential_based: bool
    identity_error: float
    action_sets_unchanged: bool
    changed_states: list[int]
    changes: list[StateChange]
    regret: float
    optimal_value: float
    shaped_policy_value: float
    cycles: list[Cycle]
    terminal_potentials: dict[int, float]
    shaped_unbounded: bool
    potential: FloatArray = field(repr=False)
    fit: PotentialFit | None = field(repr=False)
    gamma: float
    tol: float
    n_states: int
    n_actions: int

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serializable dict (:func:`rewardlab.jsonable.to_jsonable`: non-finite floats
        become ``None``; an unbounded shaped value is flagged by ``shaped_unbounded``)."""
        return to_jsonable(
            {
                "invariant": self.invariant,
                "potential_based": self.potential_based,
                "identity_error": self.identity_error,
                "action_sets_unchanged": self.action_sets_unchanged,
                "changed_states": self.changed_states,
                "changes": [c.__dict__ for c in self.changes],
                "regret": self.regret,
                "optimal_value": self.optimal_value,
                "shaped_policy_value": self.shaped_policy_value,
                "cycles": [c.__dict__ for c in self.cycles],
                "terminal_potentials": self.terminal_potentials,
                "shaped_unbounded": self.shaped_unbounded,
                "potential": self.potential,
                "fit": None if self.fit is None else self.fit.to_dict(),
                "gamma": self.gamma,
                "tol": self.tol,
                "n_states": self.n_states,
                "n_actions": self.n_actions,
            }
        )

    def summary(self) -> str:
        """A readable multi-line summary (what ``rewardlab verify`` prints)."""
        lines = []
        verdict = "INVARIANT" if self.invariant else "NOT INVARIANT"
        lines.append(
            f"verdict: {verdict} (γ = {self.gamma}, {self.n_states} states, "
            f"{self.n_actions} actions, tol {self.tol:g})"
        )
        if self.invariant and self.potential_based and not self.terminal_potentials:
            lines.append(
                "  proof: F = γΦ(s') − Φ(s) with Φ = 0 at every terminal state, so "
                "Q*_shaped = Q* − Φ (Ng et al. 1999)"
            )
        pb = "yes" if self.potential_based else "no"
        lines.append(f"  potential-based: {pb}")
        lines.append(f"  identity max|Q_shaped − (Q − Φ)|: {self.identity_error:.3g}")
        if self.fit is not None:
            lines.append(f"  fit: {self.fit.verdict}")
        if self.changes:
            lines.append(f"  optimal actions changed in {len(self.changes)} state(s):")
            for c in self.changes[:10]:
                lines.append(
                    f"    state {c.state}: {list(c.old_actions)} -> {list(c.new_actions)} "
                    f"(greedy {c.old_action} -> {c.new_action})"
                )
            if len(self.changes) > 10:
                lines.append(f"    ... and {len(self.changes) - 10} more")
        else:
            lines.append("  optimal action sets: unchanged in every non-terminal state")
        lines.append(
            f"  regret of the shaped-optimal policy: {self.regret:.6g} "
            f"(optimal value {self.optimal_value:.6g}, "
            f"shaped policy {self.shaped_policy_value:.6g})"
        )
        if self.shaped_unbounded:
            lines.append("  shaped values diverge (γ = 1): a positive-reward cycle")
        if self.cycles:
            lines.append(f"  positive-shaping cycles: {len(self.cycles)}")
            for cy in self.cycles[:5]:
                leave = (
                    "never left"
                    if cy.escape_per_step == 0.0
                    else f"left with probability {cy.escape_per_step:.3g} per step"
                )
                lines.append(
                    f"    states {list(cy.states)[:12]} actions {list(cy.actions)[:12]}: "
                    f"+{cy.gain_per_cycle:.4g} shaping per cycle, reward "
                    f"{cy.reward_per_step:.4g} per step, {leave}"
                )
        else:
            lines.append("  positive-shaping cycles: none")
        if self.terminal_potentials:
            items = list(self.terminal_potentials.items())[:10]
            shown = ", ".join(f"{s}: {v:.4g}" for s, v in items)
            lines.append(f"  non-zero terminal potentials: {shown} (set Φ = 0 at terminal states)")
        else:
            lines.append("  terminal potentials: all zero")
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.summary()


def _eval_potential(potential: Any, mdp: TabularMDP) -> FloatArray:
    n_s = mdp.n_states
    if callable(potential):
        phi = np.asarray(potential(np.arange(n_s)), dtype=np.float64)
        where = f"potential {getattr(potential, '__name__', type(potential).__name__)}(states)"
    else:
        phi = np.asarray(potential, dtype=np.float64)
        where = "potential"
    if phi.shape != (n_s,):
        raise TermShapeError(
            f"invariance: {where} must give one value per state, shape (S,) = ({n_s},), got "
            f"{phi.shape}. A callable potential is called with all state indices np.arange(S)."
        )
    bad = np.flatnonzero(~np.isfinite(phi))
    if bad.size:
        raise InvalidParameterError(
            f"invariance: {where}[{int(bad[0])}] = {float(phi[bad[0]])!r} is not finite."
        )
    return phi


def _eval_shaping(shaping: Any, mdp: TabularMDP) -> FloatArray:
    s, a, s2 = mdp.entry_states(), mdp.entry_actions(), mdp.entry_next_states()
    n_s, n_a = mdp.n_states, mdp.n_actions
    if callable(shaping):
        vals = np.asarray(shaping(s, a, s2), dtype=np.float64)
        name = getattr(shaping, "__name__", type(shaping).__name__)
        if vals.shape != s.shape:
            raise TermShapeError(
                f"invariance: shaping {name}(s, a, s') must be vectorized and return one value per "
                f"transition, shape ({s.size},), got {vals.shape}."
            )
    elif sp.issparse(shaping):
        tmp = mdp.with_reward(shaping)
        vals = np.asarray(tmp.transition_reward, dtype=np.float64).copy()
        # with_reward zeroes terminal rows; shaping out of terminal states is ignored anyway
    else:
        arr = np.asarray(shaping, dtype=np.float64)
        if arr.ndim == 3 and arr.shape != (n_s, n_a, n_s):
            try:  # e.g. (S, 1, S): the same shaping for every action
                arr = np.broadcast_to(arr, (n_s, n_a, n_s))
            except ValueError:
                pass
        if arr.shape != (n_s, n_a, n_s):
            raise TermShapeError(
                f"invariance: a shaping table must be F(s, a, s') of shape (S, A, S) = "
                f"({n_s}, {n_a}, {n_s}), got {arr.shape}. Or pass a potential of shape (S,)."
            )
        vals = arr[s, a, s2]
    bad = np.flatnonzero(~np.isfinite(vals))
    if bad.size:
        j = int(bad[0])
        raise InvalidParameterError(
            f"invariance: shaping F(s={int(s[j])}, a={int(a[j])}, s'={int(s2[j])}) = "
            f"{float(vals[j])!r} is not finite."
        )
    return vals


def _stationary(p_cc: sp.csr_matrix) -> FloatArray:
    """Stationary distribution of an irreducible chain: μ(P − I) = 0, Σμ = 1."""
    n = p_cc.shape[0]
    if n == 1:
        return np.ones(1)
    a = (p_cc.T - sp.identity(n, format="csr")).tolil()
    a[n - 1, :] = np.ones(n)
    b = np.zeros(n)
    b[n - 1] = 1.0
    mu = np.atleast_1d(spla.spsolve(a.tocsc(), b))
    mu = np.clip(mu, 0.0, None)
    return mu / mu.sum()


def _quasi_stationary(p_cc: sp.csr_matrix) -> tuple[FloatArray, float]:
    """Left Perron vector (sum 1) and spectral radius of an irreducible substochastic matrix.

    Power iteration on the lazy chain ``(I + P)/2`` (same vector, eigenvalue ``(1 + ρ)/2``), which
    converges for periodic sets too.
    """
    n = p_cc.shape[0]
    x = np.full(n, 1.0 / n)
    pt = p_cc.T.tocsr()
    lam = 1.0
    for _ in range(200_000):
        y = 0.5 * (x + pt @ x)
        lam = float(y.sum())
        y /= lam
        if float(np.abs(y - x).sum()) < 1e-13:
            x = y
            break
        x = y
    return x, 2.0 * lam - 1.0


def _cycles(
    mdp: TabularMDP,
    policy: NDArray[np.int64],
    changed_action: NDArray[np.bool_],
    f_sa: FloatArray,
    tol: float,
    max_cycles: int,
) -> list[Cycle]:
    p_pi, _ = policy_model(mdp, policy)
    n_comp, labels = connected_components(p_pi, directed=True, connection="strong")
    coo = p_pi.tocoo()
    leaves = labels[coo.row] != labels[coo.col]
    open_comp = np.zeros(n_comp, bool)
    open_comp[labels[coo.row[leaves]]] = True
    has_term = np.zeros(n_comp, bool)
    has_term[labels[mdp.terminal]] = True
    has_change = np.zeros(n_comp, bool)
    has_change[labels[changed_action]] = True
    sizes = np.bincount(labels, minlength=n_comp)
    self_loop = np.zeros(n_comp, bool)
    self_loop[labels[coo.row[(coo.row == coo.col) & (coo.data > 0)]]] = True
    loops = (sizes > 1) | self_loop
    found = []
    states_all = np.arange(mdp.n_states)
    f_pi = f_sa[states_all, policy]
    r_pi = mdp.expected_reward[states_all, policy]
    for comp in np.flatnonzero(loops & ~has_term & has_change):
        members = np.flatnonzero(labels == comp)
        sub = p_pi[members][:, members].tocsr()
        if open_comp[comp]:
            mu, rho = _quasi_stationary(sub)
            escape = max(0.0, 1.0 - rho)
        else:
            mu, escape = _stationary(sub), 0.0
        gain = float(mu @ f_pi[members])
        if gain <= tol:
            continue
        entry = int(np.argmax(mu))
        found.append(
            Cycle(
                states=tuple(int(x) for x in members),
                actions=tuple(int(policy[x]) for x in members),
                entry_state=int(members[entry]),
                gain_per_cycle=gain / float(mu[entry]),
                gain_per_step=gain,
                reward_per_step=float(mu @ r_pi[members]),
                escape_per_step=escape,
            )
        )
    found.sort(key=lambda c: (c.escape_per_step, -c.gain_per_step))
    return found[:max_cycles]


def _solve(mdp: TabularMDP, epsilon: float, allow_divergence: bool) -> ValueIterationResult:
    if mdp.gamma == 1.0 and allow_divergence:
        return value_iteration(
            mdp, epsilon=epsilon, max_iter=_GAMMA1_VERIFY_MAX_ITER, raise_on_cap=False
        )
    return value_iteration(mdp, epsilon=epsilon)


def invariance(
    mdp: TabularMDP,
    potential: ArrayLike | Callable[[Any], Any] | None = None,
    shaping: ArrayLike | sp.spmatrix | Callable[[Any, Any, Any], Any] | None = None,
    *,
    tol: float = 1e-6,
    epsilon: float | None = None,
    max_cycles: int = 10,
) -> InvarianceReport:
    """Prove or refute that a shaping leaves the optimal policies of ``mdp`` unchanged.

    Give exactly one of:
      * ``potential``: Φ as an ``(S,)`` table or a callable ``Φ(states) -> (S,)`` (called with
        ``np.arange(S)``); the shaping is ``F(s,a,s') = γΦ(s') − Φ(s)`` with Φ as given at
        terminal next states (a non-zero terminal potential is reported, and its effect shows).
      * ``shaping``: an arbitrary ``F(s,a,s')`` as an ``(S, A, S)`` table, a sparse
        ``(S*A, S)`` matrix, or a vectorized callable ``F(s, a, s')`` over arrays of stored
        transitions. Φ for the identity is fitted by least squares (:func:`fit_potential`).

    Both ``Q*`` and ``Q*_shaped`` are computed by value iteration to ``epsilon`` (default
    ``tol/1000``), so the optimal action sets ``{a : Q(s,a) ≥ max Q(s,·) − tol}`` are exact
    whenever the true action gaps exceed ``tol``. Shaping out of terminal states is ignored (the
    episode has ended). The regret is the worst case over all policies optimal for the shaped
    reward (value iteration minimizing the original value over the shaped-optimal actions).
    Terminal potentials are reported for a given Φ, or for a fitted one when F is potential-based.

    Note:
        With γ = 1 the optimal sets are restricted by
        :func:`~rewardlab.mdp.progress_action_sets` (a zero-reward loop ties the optimum but never
        terminates), so every policy counted is proper; shaped values that diverge (a positive
        cycle) give ``shaped_unbounded=True``, an infinite identity error and the loop in
        ``cycles`` (the sets then come from the last value-iteration iterate).

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import gridworld
        >>> mdp = gridworld(["S..G"], gamma=0.9)
        >>> phi = np.array([-3.0, -2.0, -1.0, 0.0])   # minus the distance to G; 0 at G
        >>> rep = invariance(mdp, potential=phi)
        >>> rep.invariant, rep.identity_error < 1e-9, rep.regret, rep.cycles
        (True, True, 0.0, [])
    """
    if (potential is None) == (shaping is None):
        raise InvalidParameterError(
            "invariance: pass exactly one of potential=Φ (shape (S,) or callable) or "
            "shaping=F (shape (S, A, S) or callable F(s, a, s'))."
        )
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not tol > 0:
        raise InvalidParameterError(f"invariance: tol must be a number > 0, got {tol!r}.")
    eps = float(tol) * 1e-3 if epsilon is None else float(epsilon)
    gamma = mdp.gamma
    term = mdp.terminal
    live = ~term
    s, s2 = mdp.entry_states(), mdp.entry_next_states()
    fit: PotentialFit | None = None
    if potential is not None:
        phi = _eval_potential(potential, mdp)
        f_entries = gamma * phi[s2] - phi[s]
        potential_based = True
    else:
        f_entries = _eval_shaping(shaping, mdp)
        rows_live = live[s]
        fit = fit_potential(
            s[rows_live],
            s2[rows_live],
            f_entries[rows_live],
            gamma=gamma,
            actions=mdp.entry_actions()[rows_live],
            n_states=mdp.n_states,
            atol=tol * 1e-2,
            rtol=1e-9,
        )
        assert fit.potential is not None
        phi = np.nan_to_num(fit.potential, nan=0.0)
        if gamma == 1.0 and term.any():
            phi = phi - float(np.mean(phi[term]))  # only differences are identified at γ = 1
        potential_based = fit.potential_based
    shaped = mdp.with_reward(mdp.transition_reward + f_entries)
    base = value_iteration(mdp, epsilon=eps)
    sh = _solve(shaped, eps, allow_divergence=True)
    unbounded = not sh.converged
    q_o, q_s = base.q, sh.q
    if unbounded:
        identity = math.inf
    else:
        diff = np.abs(q_s - (q_o - phi[:, None]))[live]
        identity = float(diff.max()) if diff.size else 0.0
    a_o = optimal_action_sets(q_o, tol)
    a_s = optimal_action_sets(q_s, tol)
    if gamma == 1.0:  # ties with zero-reward loops: keep the actions that lead to termination
        a_o = progress_action_sets(mdp, a_o)
        a_s = progress_action_sets(mdp, a_s)
    changed_mask = live & np.any(a_o != a_s, axis=1)
    pi_o = greedy_policy(q_o, a_o)
    states = np.arange(mdp.n_states)
    pi_s = np.where(a_s[states, pi_o], pi_o, greedy_policy(q_s, a_s))
    changes = [
        StateChange(
            state=int(x),
            old_actions=tuple(int(v) for v in np.flatnonzero(a_o[x])),
            new_actions=tuple(int(v) for v in np.flatnonzero(a_s[x])),
            old_action=int(pi_o[x]),
            new_action=int(pi_s[x]),
        )
        for x in np.flatnonzero(changed_mask)
    ]
    mu = mdp.initial
    opt_value = float(mu @ base.values)
    try:
        worst = value_iteration(mdp, epsilon=eps, allowed=a_s, minimize=True)
        shaped_value = float(mu @ worst.values)
    except ConvergenceError:
        shaped_value = -math.inf
    regret = max(0.0, opt_value - shaped_value)
    if regret <= tol * 1e-3:
        regret = 0.0
    f_sa = shaped.expected_reward - mdp.expected_reward
    changed_action = live & ~a_o[states, pi_s]
    cycles = (
        _cycles(mdp, pi_s, changed_action, f_sa, tol, max_cycles) if changed_action.any() else []
    )
    terminal_potentials = (
        {int(x): float(phi[x]) for x in np.flatnonzero(term & (np.abs(phi) > tol))}
        if potential_based
        else {}
    )
    invariant = not changes and not unbounded
    return InvarianceReport(
        invariant=invariant,
        potential_based=potential_based,
        identity_error=identity,
        action_sets_unchanged=not changes,
        changed_states=[c.state for c in changes],
        changes=changes,
        regret=regret,
        optimal_value=opt_value,
        shaped_policy_value=shaped_value,
        cycles=cycles,
        terminal_potentials=terminal_potentials,
        shaped_unbounded=unbounded,
        potential=phi,
        fit=fit,
        gamma=gamma,
        tol=float(tol),
        n_states=mdp.n_states,
        n_actions=mdp.n_actions,
    )
