"""Exact solvers for tabular MDPs: value iteration, policy evaluation, Q-values, optimal sets.

Every Bellman backup is one sparse mat-vec ``P @ v`` over the ``(S*A, S)`` CSR matrix plus
reductions over actions; nothing dense of size S×S is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from rewardlab.errors import ConvergenceError, InvalidParameterError
from rewardlab.mdp.bellman import BellmanBackup
from rewardlab.mdp.tabular import TabularMDP

__all__ = [
    "ValueIterationResult",
    "greedy_policy",
    "optimal_action_sets",
    "policy_evaluation",
    "policy_model",
    "progress_action_sets",
    "q_values",
    "value_iteration",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: Largest number of (non-terminal) states for which ``method="auto"`` uses a direct solve.
DIRECT_SOLVE_MAX_STATES = 2000
_GAMMA1_MAX_ITER = 100_000
#: Changes of at most this many float64 epsilons of max|V| are rounding noise: iteration stops.
_FLOAT_FLOOR = 8 * float(np.finfo(np.float64).eps)


@dataclass(frozen=True)
class ValueIterationResult:
    """Result of :func:`value_iteration`.

    Attributes:
        values: ``V(s) = max_a Q(s, a)`` (or min, or over the allowed actions), shape ``(S,)``.
        q: ``Q(s, a) = r(s, a) + γ Σ_s' P(s'|s,a) V_k(s')``, shape ``(S, A)``.
        policy: a greedy policy ``argmax_a Q(s, a)`` (lowest index on ties; for γ = 1 within
            :func:`progress_action_sets`, so that it terminates), shape ``(S,)``.
        iterations: number of Bellman backups performed.
        residual: ``‖V_k − V_{k−1}‖∞`` at the stop.
        error_bound: a guaranteed bound on ``‖values − V*‖∞``: ``γ²/(1−γ)·residual`` for γ < 1;
            ``inf`` for γ = 1 (no a-priori bound without a contraction).
        converged: whether the stopping rule was met.
    """

    values: FloatArray
    q: FloatArray
    policy: IntArray
    iterations: int
    residual: float
    error_bound: float
    converged: bool


def q_values(mdp: TabularMDP, values: ArrayLike) -> FloatArray:
    """``Q(s, a) = r(s, a) + γ Σ_s' P(s'|s,a)·V(s')`` for a value table ``V`` of shape ``(S,)``.

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import TabularMDP
        >>> P = np.zeros((2, 1, 2)); P[:, 0, 1] = 1.0
        >>> q_values(TabularMDP(P, [[1.0], [0.0]], 0.5, terminal=[1]), [0.0, 0.0]).tolist()
        [[1.0], [0.0]]
    """
    return mdp.expected_reward + mdp.gamma * mdp.expected_next(values)


def greedy_policy(
    q: ArrayLike, allowed: ArrayLike | None = None, minimize: bool = False
) -> IntArray:
    """``π(s) = argmax_a Q(s, a)``, the lowest action index on ties.

    ``allowed`` (boolean ``(S, A)``) restricts the argmax to allowed actions; ``minimize`` takes
    the argmin instead (the worst action).

    Example:
        >>> greedy_policy([[0.0, 2.0, 1.0]], allowed=[[True, False, True]]).tolist()
        [2]
    """
    qa = np.asarray(q, dtype=np.float64)
    if allowed is None and not minimize:
        return np.asarray(np.argmax(qa, axis=1), dtype=np.int64)
    qq = qa.copy()
    if allowed is not None:
        qq[~np.asarray(allowed, dtype=bool)] = np.inf if minimize else -np.inf
    idx = np.argmin(qq, axis=1) if minimize else np.argmax(qq, axis=1)
    return np.asarray(idx, dtype=np.int64)


def optimal_action_sets(q: ArrayLike, tol: float = 1e-8) -> BoolArray:
    """Boolean ``(S, A)`` mask of ``{a : Q(s, a) ≥ max_a' Q(s, a') − tol}``.

    ``tol`` is absolute; it must exceed the numerical error of ``q`` (value iteration's
    ``error_bound``) and be below the smallest real gap between actions.

    Example:
        >>> optimal_action_sets([[1.0, 1.0 - 1e-12, 0.0]]).tolist()
        [[True, True, False]]
    """
    qa = np.asarray(q, dtype=np.float64)
    if qa.ndim != 2:
        raise InvalidParameterError(f"optimal_action_sets: q must be (S, A), got shape {qa.shape}.")
    return np.asarray(qa >= qa.max(axis=1, keepdims=True) - tol)


def progress_action_sets(mdp: TabularMDP, allowed: ArrayLike) -> BoolArray:
    """Restrict action sets to actions that make progress toward a terminal state.

    ``level(s)`` is the fewest steps from ``s`` to a terminal state using only ``allowed``
    actions (a breadth-first search on the reversed support graph). An allowed action is kept if
    one of its successors has a lower level; states that cannot reach a terminal state keep their
    allowed set. Every policy choosing kept actions reaches a terminal state with probability 1
    from every state with a finite level (it is *proper*).

    Note:
        With γ = 1 an action can tie the optimum and still be useless: a zero-reward self-loop has
        ``Q*(s, stay) = V*(s)``, yet the policy that stays forever never collects the reward.
        Greedy policies at γ = 1 are taken within these sets (Bertsekas & Tsitsiklis 1991 on
        improper policies in stochastic shortest path problems).

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import gridworld
        >>> mdp = gridworld(["S.G"], gamma=1.0)
        >>> all_tie = np.ones((3, 4), dtype=bool)      # every action reaches G eventually
        >>> progress_action_sets(mdp, all_tie)[:2].astype(int).tolist()  # only "right" progresses
        [[0, 0, 1, 0], [0, 0, 1, 0]]
    """
    mask = np.asarray(allowed, dtype=bool)
    n_s, n_a = mdp.n_states, mdp.n_actions
    if mask.shape != (n_s, n_a):
        raise InvalidParameterError(
            f"progress_action_sets: allowed must be (S, A) = ({n_s}, {n_a}), got {mask.shape}."
        )
    p = mdp.transitions
    lengths = np.diff(p.indptr)
    keep = np.repeat(mask.reshape(-1), lengths)
    src = mdp.entry_states()[keep]
    graph = sp.csr_matrix((np.ones(src.size), (src, p.indices[keep])), shape=(n_s, n_s))
    level = np.full(n_s, np.inf)
    level[mdp.terminal] = 0.0
    frontier = mdp.terminal.copy()
    k = 0
    while frontier.any():
        k += 1
        prev = (np.asarray(graph @ frontier.astype(np.float64)) > 0) & ~np.isfinite(level)
        level[prev] = k
        frontier = prev
    succ_level = level[p.indices]
    row_min = np.minimum.reduceat(succ_level, p.indptr[:-1]).reshape(n_s, n_a)
    progress = mask & (row_min < level[:, None])
    out = np.where(np.isfinite(level)[:, None] & ~mdp.terminal[:, None], progress, mask)
    return np.asarray(out)


def _can_reach(graph: sp.csr_matrix, targets: BoolArray) -> BoolArray:
    """States from which some path in ``graph`` (S, S) reaches a ``targets`` state."""
    reached = targets.copy()
    frontier = targets.copy()
    gt = graph.tocsr()
    while frontier.any():
        prev = np.asarray(gt @ frontier.astype(np.float64)) > 0
        frontier = prev & ~reached
        reached |= prev
    return reached


def _state_graph(mdp: TabularMDP) -> sp.csr_matrix:
    """(S, S) 0/1 support graph over all actions: s → s' when some P(s'|s, a) > 0."""
    p = mdp.transitions
    rows = mdp.entry_states()
    return sp.csr_matrix((np.ones(p.nnz), (rows, p.indices)), shape=(mdp.n_states, mdp.n_states))


def _check_gamma1(mdp: TabularMDP, where: str) -> None:
    if not mdp.terminal.any():
        raise InvalidParameterError(
            f"{where}: gamma=1 needs terminal states (an episodic task), but the MDP has none; "
            "the undiscounted return of an endless task is not defined. Use gamma < 1."
        )
    ok = _can_reach(_state_graph(mdp), mdp.terminal)
    if not ok.all():
        bad = np.flatnonzero(~ok)
        raise InvalidParameterError(
            f"{where}: gamma=1 needs every state to be able to reach a terminal state, but "
            f"{bad.size} state(s) cannot (e.g. {bad[:5].tolist()}). Use gamma < 1 or make them "
            "terminal."
        )


def value_iteration(
    mdp: TabularMDP,
    *,
    epsilon: float = 1e-8,
    max_iter: int | None = None,
    values: ArrayLike | None = None,
    allowed: ArrayLike | None = None,
    minimize: bool = False,
    n_threads: int | None = None,
    raise_on_cap: bool = True,
) -> ValueIterationResult:
    """Value iteration ``V_{k+1}(s) = max_a [r(s,a) + γ Σ_s' P(s'|s,a) V_k(s')]``.

    Stopping rule (Puterman 1994, Thm 6.3.1; Williams & Baird 1993): stop at the first ``k`` with
    ``δ_k = ‖V_k − V_{k−1}‖∞ < ε(1−γ)/(2γ)``. Because the Bellman operator is a γ-contraction,
    ``‖V_k − V*‖∞ ≤ γ/(1−γ)·δ_k < ε/2``, and the greedy policy of ``V_k`` is ε-optimal:
    ``‖V^π − V*‖∞ < ε``. The returned ``values = max_a q`` is one more backup, so
    ``‖values − V*‖∞ ≤ γ²/(1−γ)·δ_k`` (``error_bound``), and ``‖q − Q*‖∞`` obeys the same bound.

    If ε is below what float64 resolves at the scale of the values (the changes reach rounding
    noise, ``δ_k ≤ 8·2⁻⁵²·max|V_k|``, first), the iteration stops there as converged and
    ``error_bound`` states the accuracy actually reached.

    Each iteration is one sparse mat-vec ``P @ V`` (``P`` of shape ``(S*A, S)``) plus an add and a
    max over actions, fused per block of states; ``r(s, a)`` is precomputed. For the duration of
    the call a private copy of ``P`` (rows reordered action-major per chunk, γ folded in) is held:
    memory O(transitions), about 12 bytes per transition.

    Args:
        mdp: the MDP.
        epsilon: target accuracy ε > 0 of the values (see the guarantee above).
        max_iter: cap on backups; ``None`` uses the a-priori bound
            ``1 + log(ε(1−γ)/(2γ δ_1)) / log γ`` (plus a margin) for γ < 1 and 100,000 for γ = 1.
            Reaching the cap raises :class:`~rewardlab.errors.ConvergenceError`.
        values: initial ``V_0`` (default 0).
        allowed: optional boolean ``(S, A)`` mask; the max (or min) is over allowed actions only.
        minimize: take the min over actions instead of the max (e.g. the worst policy within an
            allowed set).
        n_threads: threads for the backup (default: one per million transitions, at most the
            CPU count and 8); the result does not depend on it.
        raise_on_cap: reaching ``max_iter`` raises (default); ``False`` returns the last iterate
            with ``converged=False`` instead (for callers that diagnose divergence, and for
            timing a fixed number of backups).

    Note:
        γ = 1 (undiscounted, episodic) needs every state to be able to reach a terminal state; the
        iteration then converges when every policy terminates or improper policies are penalized
        (stochastic shortest path; Bertsekas & Tsitsiklis 1991). The stop ``δ_k < ε`` is then a
        heuristic with no a-priori bound; a positive-reward cycle makes the values grow without
        bound and the ``max_iter`` guard raises a ConvergenceError that says so.

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import TabularMDP
        >>> P = np.zeros((2, 2, 2)); P[0, 0, 0] = P[0, 1, 1] = P[1, :, 1] = 1.0
        >>> mdp = TabularMDP(P, [[0.0, 1.0], [0.0, 0.0]], gamma=0.9, terminal=[1])
        >>> res = value_iteration(mdp)
        >>> res.policy.tolist(), round(float(res.values[0]), 6)
        ([1, 0], 1.0)
    """
    return _value_iteration(
        mdp,
        epsilon,
        max_iter,
        values,
        allowed,
        minimize,
        raise_on_cap=raise_on_cap,
        n_threads=n_threads,
    )


def _value_iteration(
    mdp: TabularMDP,
    epsilon: float,
    max_iter: int | None,
    values: ArrayLike | None,
    allowed: ArrayLike | None,
    minimize: bool,
    *,
    raise_on_cap: bool,
    n_threads: int | None = None,
) -> ValueIterationResult:
    if isinstance(epsilon, bool) or not isinstance(epsilon, (int, float)) or not epsilon > 0:
        raise InvalidParameterError(
            f"value_iteration: epsilon must be a number > 0, got {epsilon!r}. Use e.g. 1e-8."
        )
    if not math.isfinite(epsilon):
        raise InvalidParameterError(f"value_iteration: epsilon must be finite, got {epsilon!r}.")
    if max_iter is not None and (isinstance(max_iter, bool) or int(max_iter) < 1):
        raise InvalidParameterError(
            f"value_iteration: max_iter must be an integer >= 1 or None, got {max_iter!r}."
        )
    n_s, n_a, gamma = mdp.n_states, mdp.n_actions, mdp.gamma
    r = mdp.expected_reward.reshape(-1)
    if allowed is not None:
        mask = np.asarray(allowed, dtype=bool)
        if mask.shape != (n_s, n_a):
            raise InvalidParameterError(
                f"value_iteration: allowed must be a boolean (S, A) = ({n_s}, {n_a}) mask, got "
                f"shape {mask.shape}."
            )
        empty = np.flatnonzero(~mask.any(axis=1))
        if empty.size:
            raise InvalidParameterError(
                f"value_iteration: state {int(empty[0])} has no allowed action "
                f"({empty.size} such states). Allow at least one action per state."
            )
        r_eff = np.where(mask.reshape(-1), r, np.inf if minimize else -np.inf)
    else:
        r_eff = r
    v = np.zeros(n_s) if values is None else np.array(values, dtype=np.float64)
    if v.shape != (n_s,):
        raise InvalidParameterError(
            f"value_iteration: values must have shape (S,) = ({n_s},), got {v.shape}."
        )
    reduce = np.min if minimize else np.max
    p = mdp.transitions
    if gamma == 0.0:
        q = r.reshape(n_s, n_a).copy()
        out = reduce(np.where(np.isfinite(r_eff), r, r_eff).reshape(n_s, n_a), axis=1)
        resid = float(np.max(np.abs(out - v))) if n_s else 0.0
        pol = greedy_policy(q, allowed, minimize)
        return ValueIterationResult(out, q, pol, 1, resid, 0.0, True)
    if gamma == 1.0:
        _check_gamma1(mdp, "value_iteration")
        thresh = float(epsilon)
        cap = _GAMMA1_MAX_ITER if max_iter is None else int(max_iter)
    else:
        thresh = epsilon * (1.0 - gamma) / (2.0 * gamma)
        cap = 0 if max_iter is None else int(max_iter)
    # fused backup V_new = max_a (r + γ P V), split over threads for large MDPs
    backup = BellmanBackup(p, r_eff, gamma, n_a, minimize=minimize, n_threads=n_threads)
    v_new = np.empty(n_s)
    delta = math.inf
    scale = 0.0
    k = 0
    try:
        while True:
            k += 1
            delta = backup(v, v_new)
            v, v_new = v_new, v
            if k == 1 and cap == 0:
                cap = apriori_iterations(delta, thresh, gamma)
            if k % 32 == 1:  # max|V| moves by at most 32·δ in between: a fine estimate
                scale = float(np.max(np.abs(v), initial=0.0))
            if delta < thresh or delta <= _FLOAT_FLOOR * scale:
                converged = True
                break
            if k >= cap:
                converged = False
                break
    finally:
        backup.close()
    if not converged and raise_on_cap:
        raise ConvergenceError(_cap_message(mdp, k, delta, thresh, epsilon, v))
    q = r.reshape(n_s, n_a) + gamma * np.asarray(p @ v).reshape(n_s, n_a)
    q_eff = np.where(np.isfinite(r_eff.reshape(n_s, n_a)), q, r_eff.reshape(n_s, n_a))
    out = reduce(q_eff, axis=1)
    bound = gamma * gamma / (1.0 - gamma) * delta if gamma < 1.0 else math.inf
    policy = greedy_policy(q, allowed, minimize)
    if gamma == 1.0 and not minimize and converged:
        sets = optimal_action_sets(q_eff, tol=max(10.0 * epsilon, 1e-12))
        prog = progress_action_sets(mdp, sets)
        policy = greedy_policy(q, prog, False)
    return ValueIterationResult(out, q, policy, k, delta, bound, converged)


def apriori_iterations(delta1: float, thresh: float, gamma: float) -> int:
    """Backups after which ``δ_k ≤ γ^{k−1} δ_1 < thresh`` is guaranteed, plus a margin."""
    if delta1 <= thresh:
        return 2
    return math.ceil(1.0 + math.log(thresh / delta1) / math.log(gamma)) + 10


def _cap_message(
    mdp: TabularMDP, k: int, delta: float, thresh: float, epsilon: float, v: FloatArray
) -> str:
    scale = float(np.max(np.abs(v))) if v.size else 0.0
    if mdp.gamma == 1.0:
        return (
            f"value_iteration: gamma=1 and the values did not converge after {k} backups "
            f"(last change {delta:.3g}, max |V| = {scale:.3g}). Some policy never reaches a "
            "terminal state while collecting non-zero reward (e.g. a positive-reward cycle, "
            "which makes the optimal value infinite). Use gamma < 1, remove the cycle, or raise "
            "max_iter if the values are still settling."
        )
    hint = ""
    if thresh < 8 * np.finfo(np.float64).eps * max(scale, 1.0) / (1.0 - mdp.gamma):
        hint = (
            f" epsilon={epsilon:g} is below what float64 resolves at value scale {scale:.3g}; "
            "use a larger epsilon."
        )
    return (
        f"value_iteration: stopped after max_iter={k} backups with ‖V_k − V_k−1‖∞ = {delta:.3g} "
        f"≥ the threshold ε(1−γ)/(2γ) = {thresh:.3g} (epsilon={epsilon:g}, gamma={mdp.gamma})."
        f"{hint or ' Raise max_iter or use a larger epsilon.'}"
    )


def as_policy(mdp: TabularMDP, policy: ArrayLike, where: str) -> FloatArray | IntArray:
    """``policy`` checked against ``mdp``: ``(S,)`` integer actions or an ``(S, A)`` table."""
    pi = np.asarray(policy)
    n_s, n_a = mdp.n_states, mdp.n_actions
    if pi.shape == (n_s,):
        if not np.issubdtype(pi.dtype, np.integer):
            raise InvalidParameterError(
                f"{where}: a deterministic policy must be an integer array (S,) of actions, got "
                f"dtype {pi.dtype}. Pass actions as ints or a stochastic (S, A) table."
            )
        bad = np.flatnonzero((pi < 0) | (pi >= n_a))
        if bad.size:
            raise InvalidParameterError(
                f"{where}: policy[{int(bad[0])}] = {int(pi[bad[0]])} is not an action in "
                f"[0, {n_a})."
            )
        return pi.astype(np.int64)
    if pi.shape == (n_s, n_a):
        pf = pi.astype(np.float64)
        bad_sa = np.argwhere(~np.isfinite(pf) | (pf < 0))
        if bad_sa.size:
            s, a = (int(x) for x in bad_sa[0])
            raise InvalidParameterError(
                f"{where}: policy[{s}, {a}] = {float(pf[s, a])!r}; probabilities must be finite "
                "and >= 0."
            )
        sums = pf.sum(axis=1)
        off = np.flatnonzero(np.abs(sums - 1.0) > 1e-6)
        if off.size:
            raise InvalidParameterError(
                f"{where}: the action probabilities of state {int(off[0])} sum to "
                f"{float(sums[off[0]])!r}, not 1."
            )
        return pf / sums[:, None]
    raise InvalidParameterError(
        f"{where}: policy must be an int array (S,) = ({n_s},) or a stochastic (S, A) = "
        f"({n_s}, {n_a}) table, got shape {pi.shape}."
    )


def policy_model(mdp: TabularMDP, policy: ArrayLike) -> tuple[sp.csr_matrix, FloatArray]:
    """The Markov chain of a policy: ``P_π(s'|s) = Σ_a π(a|s) P(s'|s,a)`` and ``r_π(s)``.

    ``policy`` is an int array ``(S,)`` (deterministic) or an ``(S, A)`` table of probabilities.
    Returns a CSR ``(S, S)`` matrix and an ``(S,)`` array.
    """
    pi = as_policy(mdp, policy, "policy_model")
    n_s, n_a = mdp.n_states, mdp.n_actions
    p, r = mdp.transitions, mdp.expected_reward
    states = np.arange(n_s)
    if pi.ndim == 1:
        return p[states * n_a + pi], r[states, pi].astype(np.float64)
    weights = sp.csr_matrix(
        (pi.ravel(), np.arange(n_s * n_a), np.arange(0, n_s * n_a + 1, n_a)), shape=(n_s, n_s * n_a)
    )
    weights.eliminate_zeros()
    return (weights @ p).tocsr(), np.asarray((pi * r).sum(axis=1), dtype=np.float64)


def policy_evaluation(
    mdp: TabularMDP,
    policy: ArrayLike,
    *,
    method: str = "auto",
    epsilon: float = 1e-10,
    max_iter: int | None = None,
) -> FloatArray:
    """``V^π`` solving ``V = r_π + γ P_π V`` with ``V = 0`` at terminal states.

    Methods: ``"direct"`` solves ``(I − γ P_π) V = r_π`` on the non-terminal states with a sparse
    LU factorization (exact up to rounding); ``"iterative"`` repeats ``V ← r_π + γ P_π V`` and
    stops when ``δ = ‖V_{k+1} − V_k‖∞ < ε(1−γ)/γ``, which guarantees ``‖V − V^π‖∞ ≤ ε``
    (contraction); ``"auto"`` is direct up to ``DIRECT_SOLVE_MAX_STATES`` states.

    Note:
        With γ = 1, states that cannot reach a terminal state under π form a closed set; their
        value is 0 if π collects no reward there and undefined otherwise (an
        :class:`~rewardlab.errors.InvalidParameterError` names them).

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import TabularMDP
        >>> P = np.zeros((2, 1, 2)); P[0, 0] = [0.5, 0.5]; P[1, 0, 1] = 1.0
        >>> mdp = TabularMDP(P, [[1.0], [0.0]], gamma=0.9, terminal=[1])
        >>> round(float(policy_evaluation(mdp, np.array([0, 0]))[0]), 10)  # 1 / (1 - 0.45)
        1.8181818182
    """
    if method not in ("auto", "direct", "iterative"):
        raise InvalidParameterError(
            f"policy_evaluation: method must be 'auto', 'direct' or 'iterative', got {method!r}."
        )
    p_pi, r_pi = policy_model(mdp, policy)
    n_s, gamma = mdp.n_states, mdp.gamma
    live = ~mdp.terminal
    if gamma == 1.0:
        reach = _can_reach(p_pi, mdp.terminal)
        stuck = ~reach
        if stuck.any():
            if np.any(np.abs(r_pi[stuck]) > 0):
                bad = np.flatnonzero(stuck & (r_pi != 0))
                raise InvalidParameterError(
                    "policy_evaluation: gamma=1 and the policy never reaches a terminal state "
                    f"from {int(stuck.sum())} state(s) (e.g. {np.flatnonzero(stuck)[:5].tolist()}) "
                    f"while collecting reward there (e.g. r_pi[{int(bad[0])}] = "
                    f"{r_pi[bad[0]]:.3g}); their value is infinite or undefined. Use gamma < 1 "
                    "or a policy that terminates."
                )
            live = live & ~stuck
    v = np.zeros(n_s)
    idx = np.flatnonzero(live)
    if idx.size == 0:
        return v
    if method == "auto":
        method = "direct" if idx.size <= DIRECT_SOLVE_MAX_STATES else "iterative"
    sub = p_pi[idx][:, idx]
    if method == "direct":
        a = sp.identity(idx.size, format="csc") - gamma * sub.tocsc()
        sol = spla.spsolve(a, r_pi[idx])
        v[idx] = np.atleast_1d(sol)
        return v
    return _iterate_linear(sub, r_pi[idx], gamma, epsilon, max_iter, v, idx)


def _iterate_linear(
    sub: sp.csr_matrix,
    b: FloatArray,
    gamma: float,
    epsilon: float,
    max_iter: int | None,
    v: FloatArray,
    idx: IntArray,
) -> FloatArray:
    if not epsilon > 0:
        raise InvalidParameterError(f"policy_evaluation: epsilon must be > 0, got {epsilon!r}.")
    thresh = epsilon * (1.0 - gamma) / gamma if 0 < gamma < 1 else epsilon
    cap = max_iter
    x = np.zeros(idx.size)
    k = 0
    delta = math.inf
    while True:
        k += 1
        x_new = b + gamma * (sub @ x)
        delta = float(np.max(np.abs(x_new - x)))
        x = x_new
        if gamma == 0.0 or delta < thresh:
            break
        if cap is None:
            cap = apriori_iterations(delta, thresh, gamma) if gamma < 1 else _GAMMA1_MAX_ITER
        if k >= cap:
            raise ConvergenceError(
                f"policy_evaluation: no convergence after {k} sweeps (last change {delta:.3g}, "
                f"threshold {thresh:.3g}). Raise max_iter, use a larger epsilon, or "
                "method='direct'."
            )
    v[idx] = x
    return v
