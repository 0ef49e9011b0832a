"""The tabular MDP: sparse transitions, rewards R(s,a,s') or r(s,a), terminal states, γ.

Transitions are one ``scipy.sparse`` CSR matrix of shape ``(S*A, S)``: row ``s*A + a`` holds
``P(·|s, a)``. Memory is O(number of transitions); a dense ``S×A×S`` array is never built unless the
user passes one or asks for :meth:`TabularMDP.dense_transitions`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from rewardlab.checks import check_gamma
from rewardlab.errors import InvalidParameterError, NonFiniteRewardError

__all__ = ["TabularMDP"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

_DENSE_LIMIT_BYTES = 2**31


def _readonly(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


def _sa(row: int, n_actions: int) -> str:
    return f"state {row // n_actions}, action {row % n_actions}"


def _as_transitions(transitions: object, atol: float) -> tuple[sp.csr_matrix, int, int]:
    """Validate and canonicalize transitions into a row-normalized CSR matrix (S*A, S)."""
    if sp.issparse(transitions):
        m = sp.csr_matrix(transitions, dtype=np.float64, copy=True)
        n_rows, n_states = m.shape
        if n_states == 0 or n_rows % n_states != 0 or n_rows == 0:
            raise InvalidParameterError(
                f"TabularMDP: sparse transitions must have shape (S*A, S), got {m.shape}: "
                f"{n_rows} rows is not a multiple of S={n_states}. Row s*A + a holds P(·|s, a)."
            )
        n_actions = n_rows // n_states
    else:
        arr = np.asarray(transitions, dtype=np.float64)
        if arr.ndim != 3 or arr.shape[0] != arr.shape[2] or arr.shape[0] == 0 or arr.shape[1] == 0:
            raise InvalidParameterError(
                f"TabularMDP: dense transitions must have shape (S, A, S) with "
                f"transitions[s, a, s'] = P(s'|s, a), got shape {arr.shape}. Pass a (S, A, S) "
                "array or a scipy.sparse matrix of shape (S*A, S)."
            )
        n_states, n_actions = arr.shape[0], arr.shape[1]
        m = sp.csr_matrix(arr.reshape(n_states * n_actions, n_states))
    m.sum_duplicates()
    m.sort_indices()
    data = m.data
    bad = np.flatnonzero(~np.isfinite(data))
    if bad.size:
        row = int(np.searchsorted(m.indptr, bad[0], side="right") - 1)
        raise InvalidParameterError(
            f"TabularMDP: transition probability P(s'={int(m.indices[bad[0]])}|"
            f"{_sa(row, n_actions)}) is {float(data[bad[0]])!r}. Probabilities must be finite "
            "numbers in [0, 1]."
        )
    neg = np.flatnonzero(data < 0)
    if neg.size:
        row = int(np.searchsorted(m.indptr, neg[0], side="right") - 1)
        raise InvalidParameterError(
            f"TabularMDP: negative transition probability {float(data[neg[0]])!r} for "
            f"P(s'={int(m.indices[neg[0]])}|{_sa(row, n_actions)}). Probabilities must be >= 0."
        )
    m.eliminate_zeros()
    sums = np.asarray(m.sum(axis=1), dtype=np.float64).ravel()
    lengths = np.diff(m.indptr)
    off = np.flatnonzero(np.abs(sums - 1.0) > atol)
    if off.size:
        row = int(off[0])
        raise InvalidParameterError(
            f"TabularMDP: the transition probabilities of {_sa(row, n_actions)} sum to "
            f"{float(sums[row])!r}, not 1 (tolerance {atol:g}; {off.size} row(s) fail). Every "
            "(s, a) needs a distribution over next states; use a self-loop with probability 1 for "
            "an absorbing state."
        )
    m.data /= np.repeat(sums, lengths)
    return m, n_states, n_actions


def _entry_keys(m: sp.csr_matrix, n_states: int) -> IntArray:
    rows = np.repeat(np.arange(m.shape[0], dtype=np.int64), np.diff(m.indptr))
    return rows * n_states + m.indices.astype(np.int64)


def _parse_reward(
    reward: object, p: sp.csr_matrix, n_states: int, n_actions: int, where: str
) -> tuple[FloatArray | None, FloatArray]:
    """Return (per-transition rewards aligned with p.data or None, expected reward (S, A))."""
    shape_msg = (
        f"{where}: rewards must be an (S, A) = ({n_states}, {n_actions}) array r(s, a), an "
        f"(S, A, S) = ({n_states}, {n_actions}, {n_states}) array R(s, a, s'), a scipy.sparse "
        f"matrix of shape (S*A, S) = ({n_states * n_actions}, {n_states}), or a 1-D array of "
        f"length n_transitions = {p.nnz} aligned with transitions.data"
    )
    entries: FloatArray | None
    if sp.issparse(reward):
        rm = sp.csr_matrix(reward, dtype=np.float64, copy=True)
        if rm.shape != p.shape:
            raise InvalidParameterError(f"{shape_msg}; got a sparse matrix of shape {rm.shape}.")
        rm.sum_duplicates()
        rm.sort_indices()
        rkeys = _entry_keys(rm, n_states)
        pkeys = _entry_keys(p, n_states)
        pos = np.searchsorted(rkeys, pkeys)
        pos_c = np.minimum(pos, max(rkeys.size - 1, 0))
        found = (rkeys.size > 0) & (rkeys[pos_c] == pkeys) if rkeys.size else np.zeros(0, bool)
        entries = np.where(found, rm.data[pos_c] if rkeys.size else 0.0, 0.0).astype(np.float64)
    else:
        arr = np.asarray(reward, dtype=np.float64)
        if arr.shape == (n_states, n_actions):
            entries = None
            expected = arr.copy()
            bad = np.argwhere(~np.isfinite(expected))
            if bad.size:
                s, a = (int(x) for x in bad[0])
                raise NonFiniteRewardError(
                    f"{where}: reward r(s={s}, a={a}) is {float(expected[s, a])!r}. Rewards must "
                    "be finite; replace NaN/inf by a bounded value."
                )
            return None, expected
        if arr.shape == (n_states, n_actions, n_states):
            flat = arr.reshape(n_states * n_actions, n_states)
            rows = np.repeat(np.arange(p.shape[0]), np.diff(p.indptr))
            entries = flat[rows, p.indices]
        elif arr.ndim == 1 and arr.shape[0] == p.nnz:
            entries = arr.copy()
        else:
            raise InvalidParameterError(f"{shape_msg}; got shape {arr.shape}.")
    bad_e = np.flatnonzero(~np.isfinite(entries))
    if bad_e.size:
        j = int(bad_e[0])
        row = int(np.searchsorted(p.indptr, j, side="right") - 1)
        raise NonFiniteRewardError(
            f"{where}: reward R({_sa(row, n_actions)}, s'={int(p.indices[j])}) is "
            f"{float(entries[j])!r}. Rewards must be finite; replace NaN/inf by a bounded value."
        )
    expected = np.add.reduceat(p.data * entries, p.indptr[:-1]).reshape(n_states, n_actions)
    return entries, expected


class TabularMDP:
    """A finite MDP ``(S, A, P, R, γ, terminal, initial)`` with sparse transitions.

    Args:
        transitions: ``P(s'|s, a)`` as a dense ``(S, A, S)`` array or a ``scipy.sparse`` matrix of
            shape ``(S*A, S)`` whose row ``s*A + a`` is ``P(·|s, a)``. Duplicate entries are summed.
        rewards: ``r(s, a)`` as an ``(S, A)`` array, or ``R(s, a, s')`` as an ``(S, A, S)`` array
            or a sparse ``(S*A, S)`` matrix (only entries where ``P > 0`` are kept).
        gamma: discount in [0, 1]. γ = 1 needs every state to be able to reach a terminal state.
        terminal: boolean mask ``(S,)`` or a list of state indices; ``None`` means no terminal
            states. Terminal states must be absorbing (every action a self-loop with probability 1)
            unless ``absorb_terminal=True``, which overwrites their rows with self-loops.
        initial: initial distribution ``(S,)``; ``None`` means uniform over non-terminal states.
        absorb_terminal: make the rows of terminal states self-loops instead of checking them.
        atol: tolerance on ``|Σ_s' P(s'|s,a) − 1|``; rows within it are renormalized to sum to 1.
        meta: free-form metadata (e.g. grid coordinates from :func:`gridworld`).

    Note:
        A terminal state ends the episode, so rewards given for transitions *out of* a terminal
        state are ignored (set to 0); the reward for *entering* it, ``R(s, a, s_terminal)``, counts.
        The expected reward ``r(s, a) = Σ_s' P(s'|s,a)·R(s,a,s')`` is precomputed, so a Bellman
        backup is one sparse mat-vec ``(S*A, S) @ (S,)`` plus reductions.

    Example:
        >>> import numpy as np
        >>> P = np.zeros((2, 1, 2)); P[0, 0, 1] = 1.0; P[1, 0, 1] = 1.0
        >>> mdp = TabularMDP(P, np.array([[1.0], [5.0]]), gamma=0.9, terminal=[1])
        >>> mdp.n_states, mdp.n_actions, mdp.n_transitions
        (2, 1, 2)
        >>> mdp.expected_reward.tolist()  # reward out of the terminal state 1 is ignored
        [[1.0], [0.0]]
    """

    _n_states: int
    _n_actions: int
    _gamma: float
    _p: sp.csr_matrix
    _entries: FloatArray | None
    _expected: FloatArray
    _terminal: BoolArray
    _initial: FloatArray
    _meta: dict[str, Any]
    _cache: dict[str, Any]

    def __init__(
        self,
        transitions: ArrayLike | sp.spmatrix | sp.sparray,
        rewards: ArrayLike | sp.spmatrix | sp.sparray,
        gamma: float,
        terminal: ArrayLike | None = None,
        initial: ArrayLike | None = None,
        *,
        absorb_terminal: bool = False,
        atol: float = 1e-8,
        meta: Mapping[str, Any] | None = None,
    ) -> None:
        g = check_gamma(gamma, "TabularMDP")
        p, n_states, n_actions = _as_transitions(transitions, atol)
        term = _as_terminal(terminal, n_states)
        if absorb_terminal:
            p = _make_absorbing(p, n_states, n_actions, term)
        else:
            _check_absorbing(p, n_states, n_actions, term, atol)
        entries, expected = _parse_reward(rewards, p, n_states, n_actions, "TabularMDP")
        self._setup(p, n_states, n_actions, g, term, entries, expected, initial, meta)

    # ----------------------------------------------------------------------------------------
    def _setup(
        self,
        p: sp.csr_matrix,
        n_states: int,
        n_actions: int,
        gamma: float,
        terminal: BoolArray,
        entries: FloatArray | None,
        expected: FloatArray,
        initial: ArrayLike | None,
        meta: Mapping[str, Any] | None,
    ) -> None:
        self._n_states = n_states
        self._n_actions = n_actions
        self._gamma = gamma
        self._p = p
        if terminal.any():
            expected = expected.copy()
            expected[terminal] = 0.0
            if entries is not None:
                row_mask = np.repeat(terminal, n_actions)
                entries = np.where(np.repeat(row_mask, np.diff(p.indptr)), 0.0, entries)
        self._entries = None if entries is None else _readonly(np.asarray(entries, np.float64))
        self._expected = _readonly(np.ascontiguousarray(expected, dtype=np.float64))
        self._terminal = _readonly(terminal)
        self._initial = _readonly(_as_initial(initial, terminal))
        self._meta = dict(meta or {})
        self._cache = {}
        for arr in (p.data, p.indices, p.indptr):
            arr.flags.writeable = False

    def _replace(self, **changes: Any) -> TabularMDP:
        new = object.__new__(TabularMDP)
        new.__dict__.update(self.__dict__)
        new._cache = {}
        for key, value in changes.items():
            setattr(new, key, value)
        return new

    # ----------------------------------------------------------------------------------------
    @property
    def n_states(self) -> int:
        """Number of states S."""
        return self._n_states

    @property
    def n_actions(self) -> int:
        """Number of actions A (every action is available in every state)."""
        return self._n_actions

    @property
    def n_transitions(self) -> int:
        """Number of stored transitions (non-zero entries of the CSR matrix)."""
        return int(self._p.nnz)

    @property
    def gamma(self) -> float:
        """Discount factor γ."""
        return self._gamma

    @property
    def transitions(self) -> sp.csr_matrix:
        """``P``: a read-only CSR matrix of shape ``(S*A, S)``; row ``s*A + a`` is ``P(·|s,a)``."""
        return self._p

    @property
    def expected_reward(self) -> FloatArray:
        """``r(s, a) = Σ_s' P(s'|s,a)·R(s,a,s')``, shape ``(S, A)``, read-only (0 at terminals)."""
        return self._expected

    @property
    def transition_reward(self) -> FloatArray:
        """``R(s, a, s')`` of every stored transition, aligned with ``transitions.data``."""
        if self._entries is not None:
            return self._entries
        if "entries" not in self._cache:
            rep = np.repeat(self._expected.ravel(), np.diff(self._p.indptr))
            self._cache["entries"] = _readonly(rep)
        return self._cache["entries"]

    @property
    def has_transition_reward(self) -> bool:
        """True when the reward depends on ``s'`` (given as ``R(s, a, s')``)."""
        return self._entries is not None

    @property
    def terminal(self) -> BoolArray:
        """Boolean mask ``(S,)`` of terminal (absorbing, zero-reward) states."""
        return self._terminal

    @property
    def initial(self) -> FloatArray:
        """Initial state distribution ``(S,)``."""
        return self._initial

    @property
    def meta(self) -> dict[str, Any]:
        """Metadata from the constructor (grid shape and coordinates, env id, ...)."""
        return self._meta

    # ----------------------------------------------------------------------------------------
    def entry_states(self) -> IntArray:
        """State ``s`` of every stored transition, aligned with ``transitions.data``."""
        return self._entry_rows() // self._n_actions

    def entry_actions(self) -> IntArray:
        """Action ``a`` of every stored transition, aligned with ``transitions.data``."""
        return self._entry_rows() % self._n_actions

    def entry_next_states(self) -> IntArray:
        """Next state ``s'`` of every stored transition, aligned with ``transitions.data``."""
        return self._p.indices.astype(np.int64)

    def _entry_rows(self) -> IntArray:
        if "rows" not in self._cache:
            rows = np.repeat(np.arange(self._p.shape[0], dtype=np.int64), np.diff(self._p.indptr))
            self._cache["rows"] = _readonly(rows)
        return self._cache["rows"]

    def expected_next(self, values: ArrayLike) -> FloatArray:
        """``E[v(s') | s, a] = Σ_s' P(s'|s,a)·v(s')`` as an ``(S, A)`` array (one sparse mat-vec).

        Example:
            >>> import numpy as np
            >>> P = np.zeros((2, 1, 2)); P[0, 0] = [0.5, 0.5]; P[1, 0, 1] = 1.0
            >>> TabularMDP(P, np.zeros((2, 1)), 0.9).expected_next([2.0, 4.0]).tolist()
            [[3.0], [4.0]]
        """
        v = np.asarray(values, dtype=np.float64)
        if v.shape != (self._n_states,):
            raise InvalidParameterError(
                f"expected_next: values must have shape (S,) = ({self._n_states},), got {v.shape}."
            )
        return np.asarray(self._p @ v).reshape(self._n_states, self._n_actions)

    def dense_transitions(self, max_bytes: int = _DENSE_LIMIT_BYTES) -> FloatArray:
        """A dense ``(S, A, S)`` copy of ``P``; raises when it would exceed ``max_bytes``."""
        self._check_dense(max_bytes, "dense_transitions")
        return np.asarray(self._p.toarray()).reshape(self._n_states, self._n_actions, -1)

    def dense_reward(self, max_bytes: int = _DENSE_LIMIT_BYTES) -> FloatArray:
        """A dense ``(S, A, S)`` array of ``R(s, a, s')``, 0 where ``P(s'|s,a) = 0``."""
        self._check_dense(max_bytes, "dense_reward")
        m = sp.csr_matrix((self.transition_reward, self._p.indices, self._p.indptr), self._p.shape)
        return np.asarray(m.toarray()).reshape(self._n_states, self._n_actions, -1)

    def _check_dense(self, max_bytes: int, what: str) -> None:
        need = 8 * self._n_states * self._n_actions * self._n_states
        if need > max_bytes:
            raise InvalidParameterError(
                f"{what}: a dense (S, A, S) = ({self._n_states}, {self._n_actions}, "
                f"{self._n_states}) array needs {need / 2**30:.2f} GiB > max_bytes={max_bytes}. "
                "Work with the sparse `transitions` matrix, or raise max_bytes."
            )

    # ----------------------------------------------------------------------------------------
    def with_reward(self, rewards: ArrayLike | sp.spmatrix | sp.sparray) -> TabularMDP:
        """A copy with another reward (same transitions, shared in memory).

        ``rewards`` is ``(S, A)``, ``(S, A, S)``, sparse ``(S*A, S)`` or a 1-D array of length
        ``n_transitions`` aligned with ``transitions.data``. Rewards out of terminal states are 0.
        """
        entries, expected = _parse_reward(
            rewards, self._p, self._n_states, self._n_actions, "with_reward"
        )
        new = self._replace()
        new._setup(
            self._p,
            self._n_states,
            self._n_actions,
            self._gamma,
            self._terminal,
            entries,
            expected,
            self._initial,
            self._meta,
        )
        return new

    def with_gamma(self, gamma: float) -> TabularMDP:
        """A copy with discount ``gamma`` (everything else shared)."""
        return self._replace(_gamma=check_gamma(gamma, "with_gamma"))

    def with_initial(self, initial: ArrayLike) -> TabularMDP:
        """A copy with another initial distribution ``(S,)``."""
        return self._replace(_initial=_readonly(_as_initial(initial, self._terminal)))

    # ----------------------------------------------------------------------------------------
    def _cdf(self) -> FloatArray:
        """Cumulative probabilities within each CSR row (last entry of a row exactly 1)."""
        if "cdf" in self._cache:
            return self._cache["cdf"]
        p = self._p
        lengths = np.diff(p.indptr)
        cdf = p.data.copy()
        pos = np.arange(p.nnz, dtype=np.int64) - np.repeat(p.indptr[:-1].astype(np.int64), lengths)
        order = np.argsort(pos, kind="stable")
        counts = np.bincount(pos, minlength=1)
        starts = np.concatenate(([0], np.cumsum(counts)))
        for k in range(1, counts.size):
            idx = order[starts[k] : starts[k + 1]]
            cdf[idx] += cdf[idx - 1]
        cdf[p.indptr[1:] - 1] = 1.0
        self._cache["cdf"] = _readonly(cdf)
        return cdf

    def _sample_entries(
        self, states: ArrayLike, actions: ArrayLike, rng: np.random.Generator
    ) -> IntArray:
        s = np.asarray(states, dtype=np.int64)
        a = np.asarray(actions, dtype=np.int64)
        if s.shape != a.shape:
            raise InvalidParameterError(
                f"sample_next: states and actions must have the same shape, got {s.shape} and "
                f"{a.shape}."
            )
        if s.size and (s.min() < 0 or s.max() >= self._n_states):
            bad = s[(s < 0) | (s >= self._n_states)].flat[0]
            raise InvalidParameterError(
                f"sample_next: state {int(bad)} is out of range [0, {self._n_states})."
            )
        if a.size and (a.min() < 0 or a.max() >= self._n_actions):
            bad = a[(a < 0) | (a >= self._n_actions)].flat[0]
            raise InvalidParameterError(
                f"sample_next: action {int(bad)} is out of range [0, {self._n_actions})."
            )
        cdf = self._cdf()
        rows = s * self._n_actions + a
        lo = self._p.indptr[rows].astype(np.int64)
        hi = self._p.indptr[rows + 1].astype(np.int64) - 1
        u = rng.random(s.shape)
        # lower bound: the first j in [lo, hi] with cdf[j] > u (cdf[hi] = 1 > u always)
        while True:
            active = lo < hi
            if not active.any():
                break
            mid = (lo + hi) // 2
            right = active & (cdf[mid] <= u)
            left = active & ~right
            lo = np.where(right, mid + 1, lo)
            hi = np.where(left, mid, hi)
        return lo

    def sample_next(
        self, states: ArrayLike, actions: ArrayLike, rng: np.random.Generator
    ) -> IntArray:
        """Sample ``s' ~ P(·|s, a)`` for a batch (any shape) by inverse CDF on the CSR rows.

        Each sample draws ``u ~ U[0, 1)`` and returns the first successor whose cumulative
        probability exceeds ``u`` (a vectorized binary search within the row), so the cost is
        O(batch · log(max successors)).

        Example:
            >>> import numpy as np
            >>> P = np.zeros((2, 1, 2)); P[0, 0] = [0.25, 0.75]; P[1, 0, 1] = 1.0
            >>> mdp = TabularMDP(P, np.zeros((2, 1)), 0.9)
            >>> nxt = mdp.sample_next(np.zeros(10_000, int), np.zeros(10_000, int),
            ...                       np.random.default_rng(0))
            >>> bool(abs(nxt.mean() - 0.75) < 0.02)
            True
        """
        entries = self._sample_entries(states, actions, rng)
        return self._p.indices[entries].astype(np.int64)

    def sample_step(
        self, states: ArrayLike, actions: ArrayLike, rng: np.random.Generator
    ) -> tuple[IntArray, FloatArray, BoolArray]:
        """Sample a batch of steps: ``(next_states, rewards R(s,a,s'), terminated)``.

        ``terminated`` is ``terminal[next_states]``; a truncation (time limit) is the caller's
        business.
        """
        entries = self._sample_entries(states, actions, rng)
        nxt = self._p.indices[entries].astype(np.int64)
        return nxt, self.transition_reward[entries], self._terminal[nxt]

    def __repr__(self) -> str:
        return (
            f"TabularMDP(n_states={self._n_states}, n_actions={self._n_actions}, "
            f"n_transitions={self.n_transitions}, gamma={self._gamma}, "
            f"n_terminal={int(self._terminal.sum())})"
        )


def _as_terminal(terminal: ArrayLike | None, n_states: int) -> BoolArray:
    if terminal is None:
        return np.zeros(n_states, dtype=bool)
    arr = np.asarray(terminal)
    if arr.dtype == np.bool_:
        if arr.shape != (n_states,):
            raise InvalidParameterError(
                f"TabularMDP: a boolean terminal mask must have shape (S,) = ({n_states},), got "
                f"{arr.shape}."
            )
        return arr.copy()
    idx = arr.astype(np.int64).ravel() if arr.size else np.zeros(0, np.int64)
    if arr.size and not np.array_equal(idx, arr.ravel()):
        raise InvalidParameterError(
            f"TabularMDP: terminal must be a boolean mask (S,) or integer state indices, got "
            f"{arr.dtype} values {arr.ravel()[:5].tolist()!r}."
        )
    bad = idx[(idx < 0) | (idx >= n_states)]
    if bad.size:
        raise InvalidParameterError(
            f"TabularMDP: terminal state index {int(bad[0])} is out of range [0, {n_states})."
        )
    mask = np.zeros(n_states, dtype=bool)
    mask[idx] = True
    return mask


def _check_absorbing(
    p: sp.csr_matrix, n_states: int, n_actions: int, terminal: BoolArray, atol: float
) -> None:
    for s in np.flatnonzero(terminal):
        for a in range(n_actions):
            row = int(s) * n_actions + a
            lo, hi = p.indptr[row], p.indptr[row + 1]
            cols, vals = p.indices[lo:hi], p.data[lo:hi]
            selfp = float(vals[cols == s].sum()) if hi > lo else 0.0
            if abs(selfp - 1.0) > atol:
                raise InvalidParameterError(
                    f"TabularMDP: terminal state {int(s)} is not absorbing: action {a} stays with "
                    f"probability {selfp:g} (next states {cols.tolist()[:5]}). Make every action "
                    "of a terminal state a self-loop with probability 1, or pass "
                    "absorb_terminal=True."
                )


def _make_absorbing(
    p: sp.csr_matrix, n_states: int, n_actions: int, terminal: BoolArray
) -> sp.csr_matrix:
    if not terminal.any():
        return p
    row_term = np.repeat(terminal, n_actions)
    keep = ~np.repeat(row_term, np.diff(p.indptr))
    rows = np.repeat(np.arange(p.shape[0], dtype=np.int64), np.diff(p.indptr))[keep]
    cols = p.indices[keep].astype(np.int64)
    data = p.data[keep]
    t_rows = np.flatnonzero(row_term)
    rows = np.concatenate([rows, t_rows])
    cols = np.concatenate([cols, t_rows // n_actions])
    data = np.concatenate([data, np.ones(t_rows.size)])
    m = sp.csr_matrix((data, (rows, cols)), shape=p.shape)
    m.sum_duplicates()
    m.sort_indices()
    return m


def _as_initial(initial: ArrayLike | None, terminal: BoolArray) -> FloatArray:
    n_states = terminal.size
    if initial is None:
        mask = ~terminal if (~terminal).any() else np.ones(n_states, dtype=bool)
        return mask / mask.sum()
    mu = np.array(initial, dtype=np.float64)
    if mu.shape != (n_states,):
        raise InvalidParameterError(
            f"TabularMDP: initial must have shape (S,) = ({n_states},), got {mu.shape}."
        )
    bad = np.flatnonzero(~np.isfinite(mu) | (mu < 0))
    if bad.size:
        raise InvalidParameterError(
            f"TabularMDP: initial[{int(bad[0])}] = {float(mu[bad[0]])!r}; the initial "
            "distribution must be finite and non-negative."
        )
    total = float(mu.sum())
    if abs(total - 1.0) > 1e-6:
        raise InvalidParameterError(
            f"TabularMDP: initial sums to {total!r}, not 1. Pass a probability distribution "
            "over states (e.g. initial / initial.sum())."
        )
    return mu / total
