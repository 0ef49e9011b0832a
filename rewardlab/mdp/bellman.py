"""The fused Bellman backup behind value iteration, optionally split over threads.

One backup ``V_new(s) = max_a [r(s,a) + γ Σ_s' P(s'|s,a) V(s')]`` runs chunk by chunk of states:
the chunk's ``r`` is copied into a buffer, the CSR mat-vec of the chunk's rows (with ``γ`` folded
into a private copy of the probabilities) accumulates ``γ P V`` into it (scipy's C kernel, which
releases the GIL), then the max over actions and the chunk's ``‖V_new − V‖∞`` are taken while the
chunk is still in cache. The private copy orders each chunk's rows action-major, so the max over
actions reads contiguous memory. Blocks of chunks run on a thread pool for large MDPs.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

try:  # scipy's CSR kernel y += A x; private, so the public ``A @ x`` is the fallback
    from scipy.sparse._sparsetools import csr_matvec as _csr_matvec
except ImportError:  # pragma: no cover - depends on the scipy build
    _csr_matvec = None

FloatArray = NDArray[np.float64]

#: Transitions per thread below which a single thread is used.
MIN_TRANSITIONS_PER_THREAD = 1_000_000
#: Rows (state-action pairs) per chunk: the chunk's Q values stay in the L2 cache.
CHUNK_ROWS = 65_536


def default_threads(n_transitions: int) -> int:
    """Threads worth using for a backup over ``n_transitions`` stored transitions."""
    cpus = os.cpu_count() or 1
    return max(1, min(cpus, 8, n_transitions // MIN_TRANSITIONS_PER_THREAD))


class _Chunk:
    """Rows of states ``[lo, hi)`` (action-major) of the scaled, permuted CSR matrix."""

    __slots__ = ("data", "hi", "indices", "lo", "matrix", "ptr", "r", "y")

    def __init__(self, p: sp.csr_matrix, r: FloatArray, y: FloatArray, lo: int, hi: int, a: int):
        r_lo, r_hi = lo * a, hi * a
        ptr = p.indptr[r_lo : r_hi + 1]
        start, end = int(ptr[0]), int(ptr[-1])
        self.lo, self.hi = lo, hi
        self.ptr = (ptr - ptr[0]).astype(p.indices.dtype)
        self.indices = p.indices[start:end]
        self.data = p.data[start:end]
        self.r = r[r_lo:r_hi]
        self.y = y[r_lo:r_hi]
        self.matrix = (
            None
            if _csr_matvec is not None
            else sp.csr_matrix((self.data, self.indices, self.ptr), shape=(r_hi - r_lo, p.shape[1]))
        )


class BellmanBackup:
    """Callable ``backup(v, v_new) -> ‖v_new − v‖∞`` for fixed ``P``, ``r`` and ``γ``.

    ``v_new[s] = max_a (r(s,a) + γ Σ_s' P(s'|s,a) v(s'))`` (min with ``minimize=True``); ``r`` may
    hold ``−inf``/``+inf`` for disallowed actions. Memory: one copy of the CSR data and indices.
    """

    def __init__(
        self,
        p: sp.csr_matrix,
        r: FloatArray,
        gamma: float,
        n_actions: int,
        *,
        minimize: bool = False,
        n_threads: int | None = None,
    ) -> None:
        n_states = p.shape[1]
        self.n_states, self.n_actions = n_states, n_actions
        size = max(1, CHUNK_ROWS // n_actions)
        starts = list(range(0, n_states, size))
        perm = np.concatenate(
            [
                (
                    np.arange(lo, min(n_states, lo + size))[None, :] * n_actions
                    + np.arange(n_actions)[:, None]
                ).ravel()
                for lo in starts
            ]
            or [np.zeros(0, np.int64)]
        )
        self.p = p[perm]  # a private copy, rows action-major within each chunk
        self.p.data *= gamma
        self.r = np.ascontiguousarray(np.asarray(r, dtype=np.float64)[perm])
        self.y = np.empty(n_states * n_actions)
        self.tmp = np.empty(n_states)
        self.combine: Callable[..., FloatArray] = np.minimum if minimize else np.maximum
        threads = default_threads(p.nnz) if n_threads is None else max(1, int(n_threads))
        threads = max(1, min(threads, len(starts)))
        chunks = [
            _Chunk(self.p, self.r, self.y, lo, min(n_states, lo + size), n_actions) for lo in starts
        ]
        edges = np.linspace(0, len(chunks), threads + 1).astype(int).tolist()
        self.blocks = [chunks[i:j] for i, j in itertools.pairwise(edges)]
        self.pool = ThreadPoolExecutor(threads) if threads > 1 else None

    def close(self) -> None:
        """Stop the worker threads."""
        if self.pool is not None:
            self.pool.shutdown()
            self.pool = None

    def _run(self, chunks: list[_Chunk], v: FloatArray, v_new: FloatArray) -> float:
        delta = 0.0
        n_s, n_a, combine, tmp = self.n_states, self.n_actions, self.combine, self.tmp
        for c in chunks:
            y = c.y
            np.copyto(y, c.r)
            if c.matrix is None:
                _csr_matvec(y.size, n_s, c.ptr, c.indices, c.data, v, y)
            else:  # pragma: no cover - fallback without scipy's private kernel
                y += c.matrix @ v
            q = y.reshape(n_a, c.hi - c.lo)
            out = v_new[c.lo : c.hi]
            np.copyto(out, q[0])
            for act in range(1, n_a):
                combine(out, q[act], out=out)
            t = tmp[c.lo : c.hi]
            np.subtract(out, v[c.lo : c.hi], out=t)
            np.abs(t, out=t)
            delta = max(delta, float(t.max()))
        return delta

    def __call__(self, v: FloatArray, v_new: FloatArray) -> float:
        if self.pool is None:
            return self._run(self.blocks[0], v, v_new) if self.blocks else 0.0
        futures = [self.pool.submit(self._run, block, v, v_new) for block in self.blocks]
        return max(f.result() for f in futures)
