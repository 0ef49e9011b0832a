"""Fast forward passes of MaxEnt / MCE IRL on one fixed MDP (private).

The IRL loop runs the same backward pass (soft value iteration) and forward pass (visitation) a few
hundred times on one MDP while only the reward changes. :class:`Dynamics` precomputes what those
passes reuse — ``P`` and ``Pᵀ`` (dense when ``S·A·S`` is small, CSR otherwise), the terminal mask,
the discount powers — and runs them with few, fused NumPy calls. The public functions in
:mod:`rewardlab.irl.forward` return the same quantities; the tests check that they agree.

Conventions (the same everywhere in :mod:`rewardlab.irl`):

* rewards are ``(S, A)`` tables, already 0 at terminal states;
* a terminal state ends the episode: its soft value is 0 and its policy row is uniform (unused);
* ``P`` keeps terminal states absorbing, so the per-step visitation ``D[t]`` sums to 1 for every
  ``t`` (mass that reached a terminal state stays there and, with a zero reward and masked
  features, contributes nothing).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from rewardlab.errors import ConvergenceError
from rewardlab.mdp.solvers import DIRECT_SOLVE_MAX_STATES
from rewardlab.mdp.tabular import TabularMDP

FloatArray = NDArray[np.float64]

#: Largest ``S·A·S`` for which ``P`` is held densely (a dense mat-vec is faster below this size).
DENSE_MAX_ENTRIES = 1 << 15
#: Largest ``S·A`` for which the log-sum-exp uses ``np.logaddexp.reduce``.
SMALL_SOFTMAX_ENTRIES = 256


def _softmax_small(q: FloatArray, v_out: FloatArray, pi_out: FloatArray) -> None:
    """As :func:`_softmax_cols` with NumPy's stable pairwise ``logaddexp`` (fewer calls; faster
    for small tables, slower for large ones)."""
    np.logaddexp.reduce(q, axis=0, out=v_out)
    np.subtract(q, v_out, out=pi_out)
    np.exp(pi_out, out=pi_out)


def _softmax_cols(q: FloatArray, v_out: FloatArray, pi_out: FloatArray) -> None:
    """For ``q`` of shape ``(A, S)``: ``v = logsumexp_a q`` and ``π = exp(q − v)``, shifted by the
    per-state max (stable). Reducing over the leading axis of contiguous rows is several times
    faster in NumPy than over a short trailing axis, hence the action-major layout."""
    m = np.maximum.reduce(q, axis=0)
    np.subtract(q, m, out=pi_out)
    np.exp(pi_out, out=pi_out)
    s = np.add.reduce(pi_out, axis=0)
    np.divide(pi_out, s, out=pi_out)
    np.log(s, out=v_out)
    np.add(v_out, m, out=v_out)


class Dynamics:
    """The transition model of one :class:`~rewardlab.mdp.TabularMDP`, ready for repeated passes.

    Internally action-major: row ``a·S + s`` of the stored matrix is ``P(·|s, a)`` and Q-tables are
    ``(A, S)``; the methods take and return the usual ``(S, A)`` layout (as transposed views).
    """

    def __init__(self, mdp: TabularMDP, *, dense: bool | None = None) -> None:
        n_s, n_a = mdp.n_states, mdp.n_actions
        self.n_states = n_s
        self.n_actions = n_a
        self.gamma = float(mdp.gamma)
        p = mdp.transitions
        perm = (np.arange(n_s)[None, :] * n_a + np.arange(n_a)[:, None]).ravel()
        p_as = p[perm].tocsr()  # row a*S + s
        use_dense = n_s * n_a * n_s <= DENSE_MAX_ENTRIES if dense is None else dense
        self.dense = use_dense
        self._p: FloatArray | sp.csr_matrix
        self._pt: FloatArray | sp.csr_matrix
        if use_dense:
            self._p = np.asarray(p_as.toarray())
            self._pt = np.ascontiguousarray(self._p.T)
        else:
            self._p = p_as
            self._pt = p_as.T.tocsr()
        self._p_as = p_as
        self.transitions = p
        self._softmax = _softmax_small if n_s * n_a <= SMALL_SOFTMAX_ENTRIES else _softmax_cols
        self._gp = self.gamma * self._p
        self.terminal = np.asarray(mdp.terminal, dtype=bool)
        self.live = ~self.terminal
        self.has_terminal = bool(self.terminal.any())
        self.initial = np.asarray(mdp.initial, dtype=np.float64)
        lengths = np.diff(p.indptr)
        self.deterministic = bool(np.all(lengths == 1) and np.allclose(p.data, 1.0))
        self._w_pattern = (
            np.arange(0, n_s * n_a + 1, n_a, dtype=np.int64),
            (np.arange(n_s)[:, None] + n_s * np.arange(n_a)[None, :]).ravel(),
        )

    # ------------------------------------------------------------------------------------------
    def _next(self, v: FloatArray) -> FloatArray:
        """``Σ_s' P(s'|s,a)·v(s')`` as ``(A, S)``."""
        return np.asarray(self._p @ v).reshape(self.n_actions, self.n_states)

    def push(self, x_as: FloatArray) -> FloatArray:
        """``Σ_{s,a} x(a, s)·P(·|s,a)`` for an ``(A, S)`` array (one forward step)."""
        return np.asarray(self._pt @ x_as.reshape(-1))

    def expected_next(self, v: FloatArray) -> FloatArray:
        """``Σ_s' P(s'|s,a)·v(s')`` as ``(S, A)``."""
        return self._next(v).T

    @staticmethod
    def _as_layout(r: FloatArray) -> FloatArray:
        """An ``(S, A)`` (or ``(S, 1)``) reward table as an ``(A, S)`` (or ``(1, S)``) view."""
        return r.T

    # ------------------------------------------------------------------------------------------
    def soft_backward(
        self, r: FloatArray, horizon: int, *, trajectory: bool = False
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Finite-horizon soft value iteration: ``V (H, S)``, ``Q (H, S, A)``, ``π (H, S, A)``.

        Causal (Ziebart 2010): ``Q[t] = r + γ·P V[t+1]``. Trajectory (Ziebart 2008, deterministic
        ``P``, discounted features): ``Q[t] = γ^t·r + P V[t+1]``, so ``V[0] = log Z`` of
        ``P(τ) ∝ exp(Σ_t γ^t r(s_t, a_t))``. ``r`` is ``(S, A)`` or ``(S, 1)``.
        """
        n_s, n_a, g = self.n_states, self.n_actions, self.gamma
        h = int(horizon)
        rt = self._as_layout(r)
        q = np.empty((h, n_a, n_s))
        v = np.empty((h, n_s))
        pi = np.empty((h, n_a, n_s))
        term = self.terminal if self.has_terminal else None
        softmax, nxt = self._softmax, self._next
        gp = self._gp  # γ·P, so that Q[t] = r + (γP) V[t+1] is one mat-vec and one add
        qflat = q.reshape(h, n_a * n_s)
        for t in range(h - 1, -1, -1):
            if trajectory:
                np.multiply(rt, g**t, out=q[t])
                if t < h - 1:
                    q[t] += nxt(v[t + 1])
            elif t == h - 1:
                q[t] = rt
            elif self.dense:
                np.dot(gp, v[t + 1], out=qflat[t])
                q[t] += rt
            else:
                np.add(np.asarray(gp @ v[t + 1]).reshape(n_a, n_s), rt, out=q[t])
            softmax(q[t], v[t], pi[t])
            if term is not None:
                v[t, term] = 0.0
                pi[t][:, term] = 1.0 / n_a
        return v, q.transpose(0, 2, 1), pi.transpose(0, 2, 1)

    def hard_backward(self, r: FloatArray, horizon: int) -> FloatArray:
        """Finite-horizon optimal (hard-max) policy, one-hot ``(H, S, A)`` (ties: lowest action)."""
        n_s, n_a, g = self.n_states, self.n_actions, self.gamma
        h = int(horizon)
        rt = np.broadcast_to(self._as_layout(r), (n_a, n_s))
        pi = np.zeros((h, n_a, n_s))
        v = np.zeros(n_s)
        cols = np.arange(n_s)
        for t in range(h - 1, -1, -1):
            q = rt + g * self._next(v) if t < h - 1 else rt
            best = np.argmax(q, axis=0)
            v = q[best, cols]
            if self.has_terminal:
                v[self.terminal] = 0.0
            pi[t, best, cols] = 1.0
        return pi.transpose(0, 2, 1)

    def visitation(
        self, pi: FloatArray, horizon: int, mu: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Per-step visitation ``D (H+1, S)`` and ``D_disc = Σ_{t<H} γ^t D[t]`` ``(S,)``.

        ``D[0] = μ``, ``D[t+1] = Σ_{s,a} D[t](s)·π[t](a|s)·P(·|s,a)``; ``pi`` is ``(H, S, A)`` or
        a stationary ``(S, A)``.
        """
        h = int(horizon)
        d = np.empty((h + 1, self.n_states))
        d[0] = mu
        pit3 = pi.T[None] if pi.ndim == 2 else pi.transpose(0, 2, 1)
        step = 0 if pi.ndim == 2 else 1
        if self.dense:
            pt = self._pt
            x = np.empty((self.n_actions, self.n_states))
            xflat = x.reshape(-1)
            for t in range(h):
                np.multiply(d[t], pit3[t * step], out=x)
                np.dot(pt, xflat, out=d[t + 1])
        else:
            push = self.push
            for t in range(h):
                d[t + 1] = push(d[t] * pit3[t * step])
        return d, self.discounts(h) @ d[:h]

    def state_action(self, d: FloatArray, pi: FloatArray, horizon: int) -> FloatArray:
        """``Σ_{t<H} γ^t D[t](s)·π[t](a|s)`` as ``(S, A)``."""
        h = int(horizon)
        if pi.ndim == 2:
            return np.asarray((self.discounts(h) @ d[:h])[:, None] * pi)
        return np.asarray(np.einsum("t,ts,tsa->sa", self.discounts(h), d[:h], pi))

    def discounts(self, horizon: int) -> FloatArray:
        """``γ^t`` for ``t < H`` (``0^0 = 1``)."""
        cache = getattr(self, "_disc", None)
        if cache is None or cache.shape[0] != horizon:
            cache = self.gamma ** np.arange(horizon, dtype=np.float64)
            self._disc = cache
        return cache

    # ------------------------------------------------------------------------------------------
    def soft_infinite(
        self,
        r: FloatArray,
        *,
        values: FloatArray | None = None,
        epsilon: float = 1e-10,
        max_iter: int = 1_000_000,
    ) -> tuple[FloatArray, FloatArray, FloatArray, int]:
        """Discounted soft value iteration from ``values`` (warm start) to ``‖V − V*‖∞ ≤ ε``.

        Stops at ``δ = ‖V_{k+1} − V_k‖∞ < ε(1−γ)/γ`` (the soft Bellman operator is a
        γ-contraction); returns ``V``, ``Q (S, A)``, ``π (S, A)`` of one more backup and the
        number of backups.
        """
        n_s, n_a, g = self.n_states, self.n_actions, self.gamma
        rt = self._as_layout(r)
        v = np.zeros(n_s) if values is None else np.array(values, dtype=np.float64)
        q = np.empty((n_a, n_s))
        pi = np.empty((n_a, n_s))
        v_new = np.empty(n_s)
        thresh = epsilon * (1.0 - g) / g if g > 0 else math.inf
        k = 0
        while True:
            k += 1
            np.multiply(self._next(v), g, out=q)
            q += rt
            self._softmax(q, v_new, pi)
            if self.has_terminal:
                v_new[self.terminal] = 0.0
            delta = float(np.abs(v_new - v).max())
            v, v_new = v_new, v
            if delta < thresh:
                break
            if k >= max_iter:
                raise ConvergenceError(
                    f"maxent: soft value iteration did not converge in {k} backups (last change "
                    f"{delta:.3g} >= {thresh:.3g}); lower gamma, raise max_iter or use a finite "
                    "horizon."
                )
        np.multiply(self._next(v), g, out=q)
        q += rt
        v_out = np.empty(n_s)
        self._softmax(q, v_out, pi)
        if self.has_terminal:
            v_out[self.terminal] = 0.0
            pi[:, self.terminal] = 1.0 / n_a
        return v_out, q.T, pi.T, k

    def visitation_infinite(
        self, pi: FloatArray, mu: FloatArray, *, warm: FloatArray | None = None
    ) -> FloatArray:
        """Discounted visitation ``d = Σ_{t≥0} γ^t D[t]``: the solution of ``(I − γ P_πᵀ) d = μ``.

        ``pi`` is ``(S, A)``. A direct solve up to ``DIRECT_SOLVE_MAX_STATES`` states, else the
        fixed-point iteration ``d ← μ + γ P_πᵀ d`` from ``warm`` until ``‖Δd‖₁ ≤ 1e-13·Σμ/γ``,
        which bounds the error by ``1e-13·Σd`` (``Σd = Σμ/(1−γ)``).
        """
        n_s, n_a, g = self.n_states, self.n_actions, self.gamma
        if self.dense:
            p3 = np.asarray(self._p).reshape(n_a, n_s, n_s)
            p_pi = np.einsum("sa,ast->st", pi, p3)
            return np.asarray(np.linalg.solve(np.eye(n_s) - g * p_pi.T, mu))
        indptr, indices = self._w_pattern
        w = sp.csr_matrix(
            (np.ascontiguousarray(pi).reshape(-1), indices, indptr), shape=(n_s, n_s * n_a)
        )
        p_pi_t = (w @ self._p_as).T.tocsr()
        if n_s <= DIRECT_SOLVE_MAX_STATES:
            a = (sp.identity(n_s, format="csc") - g * p_pi_t).tocsc()
            return np.atleast_1d(np.asarray(spla.spsolve(a, mu)))
        d = mu / (1.0 - g) if warm is None else np.array(warm, dtype=np.float64)
        tol = 1e-13 * float(mu.sum()) / g
        for _ in range(1_000_000):
            d_new = mu + g * (p_pi_t @ d)
            delta = float(np.abs(d_new - d).sum())
            d = d_new
            if delta <= tol:
                return np.asarray(d)
        raise ConvergenceError(
            "maxent: the discounted visitation did not converge."
        )  # pragma: no cover
