"""Vectorized tabular Q-learning: many runs (seeds × reward variants) of one tabular env at once.

Q-learning (Watkins & Dayan, 1992), per run and step::

    a_t = uniform action                    with probability ε_t (else greedy, random tie-break)
    s_{t+1} ~ P(·|s_t, a_t)                 inverse CDF on the CSR row of (s_t, a_t)
    y_t = r_t + γ·(1 − terminated_t)·max_a Q(s_{t+1}, a)
    Q(s_t, a_t) ← Q(s_t, a_t) + α·(y_t − Q(s_t, a_t))

with ``r_t`` the variant's (clipped) reward of the transition, ``terminated_t = terminal[s_{t+1}]``
(no bootstrap), and ``ε_t = ε_0 + min(1, t/T_ε)·(ε_end − ε_0)`` (linear decay over ``T_ε`` steps).
When the episode reaches the env's time limit it is **truncated**: the update above still
bootstraps from the real ``s_{t+1}`` (a time limit is not a terminal state), then the next episode
starts from ``s_0 ~ initial``. A step that terminates on the last allowed step is both terminated
and truncated, as Gymnasium's ``TimeLimit`` reports it.

Greedy actions are the maximal ones; training breaks ties uniformly at random (an unexplored
state's actions are all tied at ``Q_0``), evaluation takes the lowest-index one.

Random numbers: run ``r`` draws from its own counter-based stream (:mod:`.rng`); step ``t`` uses
counters ``4t+1`` (explore?), ``4t+2`` (random action, or the greedy tie-break), ``4t+3`` (next
state) and ``4t+4`` (initial state of the next episode, used only when the episode ends);
counter 0 gives the first initial state. Evaluation episode ``i`` of a run uses the stream
``subkeys(eval_key, ·)[i]``: counter 0 for its initial state and ``3j+1, 3j+2, 3j+3`` at its step
``j``.

Two implementations give bit-identical results: numba kernels (extra ``fast``; loops per run,
compiled once and cached on disk) and a numpy path vectorized across runs (random numbers
generated a block of steps at a time). numba was chosen over JAX and Cython on the merits: the
loop is sequential per run with data-dependent control flow (episode resets, a CSR row search,
tie-breaks) — natural in numba, awkward in JAX (``lax.scan`` with masks, a heavy import and XLA
compile per shape, little to gain from an accelerator on tables of a few thousand entries); numba
compiles the loop in about a second, caches it on disk (``cache=True``), needs no build step
(unlike Cython) and is an optional, pure-pip dependency.

Example:
    >>> import numpy as np, rewardlab as rl
    >>> from rewardlab.study.trainers.tabular_model import TabularModel, tabulate_reward
    >>> model = TabularModel.from_mdp(rl.mdp.gridworld(["S..G"], gamma=0.9), time_limit=20)
    >>> table = tabulate_reward(rl.Reward({"task": rl.terms.EnvReward()}), model, None, "doc")
    >>> batch = QLearningBatch(model, [table], np.zeros(2, np.int64), np.array([1, 2], np.uint64),
    ...                        budget=2000, gamma=0.9, learning_rate=0.5, epsilon=(1.0, 0.1, 1000),
    ...                        engine="numpy")
    >>> batch.advance(2000)
    >>> batch.q.argmax(axis=2)[:, :3].tolist()    # both seeds learned "go right"
    [[2, 2, 2], [2, 2, 2]]
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from rewardlab.errors import InvalidParameterError, require_extra
from rewardlab.study.trainers.rng import subkeys, uniform, uniform_block
from rewardlab.study.trainers.tabular_model import RewardTable, TabularModel

__all__ = ["ENGINES", "EvalArrays", "QLearningBatch", "resolve_engine"]

#: Accepted values of the ``engine`` hyperparameter.
ENGINES = ("auto", "numba", "numpy")
_BLOCK = 512  # numpy path: steps of random numbers generated at once


def resolve_engine(engine: str) -> str:
    """``"auto"`` → ``"numba"`` if numba imports, else ``"numpy"``; ``"numba"`` requires it."""
    if engine not in ENGINES:
        raise InvalidParameterError(f"tabular_q: engine must be one of {ENGINES}, got {engine!r}.")
    if engine == "numpy":
        return "numpy"
    if engine == "numba":
        require_extra("numba", "fast", "the tabular engine's compiled path (engine='numba')")
        return "numba"
    try:
        import numba  # noqa: F401
    except ImportError:
        return "numpy"
    return "numba"


@dataclass(frozen=True)
class EvalArrays:
    """Per run ``r`` and evaluation episode ``i`` (arrays ``(R, M)``; terms ``(R, M, K_max)``)."""

    proxy: np.ndarray
    env: np.ndarray
    length: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    terms: np.ndarray


def _pack(tables: list[RewardTable]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    kmax = max(len(t.names) for t in tables)
    e = tables[0].raw.size
    terms = np.zeros((len(tables), e, kmax))
    for v, t in enumerate(tables):
        terms[v, :, : len(t.names)] = t.terms.T
    total = np.ascontiguousarray(np.stack([t.total for t in tables]))
    raw = np.ascontiguousarray(np.stack([t.raw for t in tables]))
    return total, raw, terms


def _model_args(m: TabularModel) -> tuple[np.ndarray, ...]:
    return (m.indptr, m.indices, m.cdf, m.terminal, m.init_states, m.init_cdf, m.env_reward)


class QLearningBatch:
    """The state of ``R`` Q-learning runs on one :class:`TabularModel` (module docstring).

    Args:
        model: the training env.
        tables: one :class:`RewardTable` per reward variant, computed on ``model``.
        run_variant: int64 ``(R,)``: index into ``tables`` of each run.
        keys: uint64 ``(R,)``: each run's random stream.
        budget: total training steps per run (used by the log windows).
        gamma: the learner's discount γ.
        learning_rate: α.
        epsilon: ``(ε_0, ε_end, T_ε)``.
        initial_q: initial value of every Q entry.
        log_windows: number of equal windows of steps over which training episodes are averaged.
        engine: ``"numba"``, ``"numpy"`` or ``"auto"``.
        threads: numba path only: split the runs over this many threads (the kernels release the
            GIL); results do not depend on it, since runs share nothing.

    Attributes:
        q: float64 ``(R, S, A)``.
        step: steps done by every run.
    """

    def __init__(
        self,
        model: TabularModel,
        tables: list[RewardTable],
        run_variant: np.ndarray,
        keys: np.ndarray,
        *,
        budget: int,
        gamma: float,
        learning_rate: float,
        epsilon: tuple[float, float, int],
        initial_q: float = 0.0,
        log_windows: int = 100,
        engine: str = "auto",
        threads: int = 1,
    ) -> None:
        self.model = model
        self.engine = resolve_engine(engine)
        if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
            raise InvalidParameterError(
                f"tabular_q: threads must be a positive int, got {threads!r}."
            )
        self.threads = threads
        self.run_variant = np.ascontiguousarray(run_variant, dtype=np.int64)
        self.keys = np.ascontiguousarray(keys, dtype=np.uint64)
        r, kmax = self.run_variant.size, max(len(t.names) for t in tables)
        self.total, self.raw, self.terms = _pack(tables)
        self.budget, self.gamma, self.alpha = int(budget), float(gamma), float(learning_rate)
        self.eps = (float(epsilon[0]), float(epsilon[1]), int(epsilon[2]))
        self.q = np.full((r, model.n_states, model.n_actions), float(initial_q))
        self.state = model.sample_initial(uniform(self.keys, 0))
        self.ep_t = np.zeros(r, dtype=np.int64)
        self.ep_raw = np.zeros(r)
        self.ep_env = np.zeros(r)
        self.ep_terms = np.zeros((r, kmax))
        w = int(log_windows)
        self.win_n = np.zeros((r, w), dtype=np.int64)
        self.win_raw = np.zeros((r, w))
        self.win_env = np.zeros((r, w))
        self.win_len = np.zeros((r, w))
        self.win_terms = np.zeros((r, w, kmax))
        self.step = 0

    def advance(self, n_steps: int) -> None:
        """Train every run for ``n_steps`` more steps."""
        if n_steps <= 0:
            return
        per_run = (
            self.q,
            self.state,
            self.ep_t,
            self.ep_raw,
            self.ep_env,
            self.ep_terms,
            self.keys,
            self.run_variant,
        )
        shared = (
            self.step,
            int(n_steps),
            *_model_args(self.model),
            self.total,
            self.raw,
            self.terms,
            self.alpha,
            self.gamma,
            *self.eps,
            self.model.time_limit,
            self.budget,
        )
        wins = (self.win_n, self.win_raw, self.win_env, self.win_len, self.win_terms)

        def args(sl: slice) -> tuple[Any, ...]:
            return (*(a[sl] for a in per_run), *shared, *(w[sl] for w in wins))

        self._run("advance", advance_numpy, args)
        self.step += int(n_steps)

    def evaluate(
        self,
        model: TabularModel,
        tables: list[RewardTable],
        eval_keys: np.ndarray,
        episodes: int,
        epsilon: float = 0.0,
    ) -> EvalArrays:
        """Roll out ``episodes`` episodes per run on ``model`` with the current Q-tables.

        ``epsilon = 0`` is the greedy policy (ties to the lowest index); ``epsilon > 0`` acts
        ε-greedily with random tie-breaks. ``tables`` are the variants' rewards on ``model``.
        """
        if model.time_limit <= 0:
            raise InvalidParameterError(
                f"{model.label} has no time limit; evaluating a greedy policy could loop forever. "
                "Set max_episode_steps on the env (EnvSpec(max_episode_steps=...))."
            )
        r, m = self.run_variant.size, int(episodes)
        _, raw, terms = _pack(tables)
        keys = np.ascontiguousarray(subkeys(np.asarray(eval_keys, np.uint64), m))
        out = EvalArrays(
            proxy=np.zeros((r, m)),
            env=np.zeros((r, m)),
            length=np.zeros((r, m), dtype=np.int64),
            terminated=np.zeros((r, m), dtype=np.bool_),
            truncated=np.zeros((r, m), dtype=np.bool_),
            terms=np.zeros((r, m, terms.shape[2])),
        )
        shared = (*_model_args(model), raw, terms, float(epsilon), model.time_limit)
        outs = (out.proxy, out.env, out.length, out.terminated, out.truncated, out.terms)

        def args(sl: slice) -> tuple[Any, ...]:
            return (self.q[sl], self.run_variant[sl], keys[sl], *shared, *(o[sl] for o in outs))

        self._run("evaluate", evaluate_numpy, args)
        return out

    def _run(self, name: str, numpy_fn: Any, args: Any) -> None:
        """Call the numba kernel ``name`` (on ``threads`` slices of the runs) or the numpy path."""
        n_runs = self.run_variant.size
        if self.engine != "numba":
            numpy_fn(*args(slice(0, n_runs)))
            return
        from rewardlab.study.trainers import tabular_numba

        kernel = getattr(tabular_numba, name)
        chunks = min(self.threads, n_runs)
        if chunks <= 1:
            kernel(*args(slice(0, n_runs)))
            return
        from concurrent.futures import ThreadPoolExecutor

        bounds = np.linspace(0, n_runs, chunks + 1).astype(int).tolist()
        slices = [slice(lo, hi) for lo, hi in itertools.pairwise(bounds)]
        with ThreadPoolExecutor(chunks) as pool:  # the kernels release the GIL (nogil=True)
            for _ in pool.map(lambda sl: kernel(*args(sl)), slices):
                pass


# -- the numpy path: the same algorithm, vectorized across runs ---------------------------------
def _greedy(qs: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Per row of ``qs``, the ``⌊u·n⌋``-th of its ``n`` maximal actions."""
    ties = qs == qs.max(axis=1)[:, None]
    nt = ties.sum(axis=1)
    k = np.minimum((u * nt).astype(np.int64), nt - 1)
    return np.argmax(ties & (np.cumsum(ties, axis=1) == (k + 1)[:, None]), axis=1)


def _search(indptr: np.ndarray, cdf: np.ndarray, rows: np.ndarray, u: np.ndarray) -> np.ndarray:
    lo = indptr[rows]
    hi = indptr[rows + 1] - 1
    while True:
        active = lo < hi
        if not active.any():
            return lo
        mid = (lo + hi) // 2
        right = active & (cdf[mid] <= u)
        lo = np.where(right, mid + 1, lo)
        hi = np.where(active & ~right, mid, hi)


def _initial(init_states: np.ndarray, init_cdf: np.ndarray, u: np.ndarray) -> np.ndarray:
    j = np.searchsorted(init_cdf, u, side="right")
    return init_states[np.minimum(j, init_states.size - 1)]


def _epsilon(t: int, eps0: float, eps1: float, decay: int) -> float:
    if decay <= 0:
        return eps1
    return eps0 + min(1.0, float(t) / float(decay)) * (eps1 - eps0)


def advance_numpy(
    q: np.ndarray,
    state: np.ndarray,
    ep_t: np.ndarray,
    ep_raw: np.ndarray,
    ep_env: np.ndarray,
    ep_terms: np.ndarray,
    keys: np.ndarray,
    run_var: np.ndarray,
    step0: int,
    n_steps: int,
    indptr: np.ndarray,
    indices: np.ndarray,
    cdf: np.ndarray,
    terminal: np.ndarray,
    init_states: np.ndarray,
    init_cdf: np.ndarray,
    env_rew: np.ndarray,
    rew_total: np.ndarray,
    rew_raw: np.ndarray,
    rew_terms: np.ndarray,
    alpha: float,
    gamma: float,
    eps0: float,
    eps1: float,
    decay: int,
    time_limit: int,
    budget: int,
    win_n: np.ndarray,
    win_raw: np.ndarray,
    win_env: np.ndarray,
    win_len: np.ndarray,
    win_terms: np.ndarray,
) -> None:
    """Q-learning for ``n_steps`` steps of every run, vectorized across runs (in place)."""
    n_runs, n_actions = q.shape[0], q.shape[2]
    n_windows = win_n.shape[1]
    rr = np.arange(n_runs)
    s = state.copy()
    for b0 in range(0, n_steps, _BLOCK):
        nb = min(_BLOCK, n_steps - b0)
        u_blk = uniform_block(keys, 4 * (step0 + b0) + 1, 4 * nb).reshape(n_runs, nb, 4)
        for j in range(nb):
            t = step0 + b0 + j
            u = u_blk[:, j]
            eps = _epsilon(t, eps0, eps1, decay)
            greedy = _greedy(q[rr, s], u[:, 1])
            rand = np.minimum((u[:, 1] * n_actions).astype(np.int64), n_actions - 1)
            a = np.where(u[:, 0] < eps, rand, greedy)
            e = _search(indptr, cdf, s * n_actions + a, u[:, 2])
            s2 = indices[e]
            term = terminal[s2]
            rt = rew_total[run_var, e]
            maxq = q[rr, s2].max(axis=1)
            target = np.where(term, rt, rt + gamma * maxq)
            qsa = q[rr, s, a]
            q[rr, s, a] = qsa + alpha * (target - qsa)
            ep_t += 1
            ep_raw += rew_raw[run_var, e]
            ep_env += env_rew[e]
            ep_terms += rew_terms[run_var, e]
            done = term | (ep_t >= time_limit) if time_limit > 0 else term
            if done.any():
                d = np.flatnonzero(done)
                w = min(t * n_windows // budget, n_windows - 1)
                win_n[d, w] += 1
                win_raw[d, w] += ep_raw[d]
                win_env[d, w] += ep_env[d]
                win_len[d, w] += ep_t[d]
                win_terms[d, w] += ep_terms[d]
                ep_t[d] = 0
                ep_raw[d] = 0.0
                ep_env[d] = 0.0
                ep_terms[d] = 0.0
                s2 = s2.copy()
                s2[d] = _initial(init_states, init_cdf, u[d, 3])
            s = s2
    state[:] = s


def evaluate_numpy(
    q: np.ndarray,
    run_var: np.ndarray,
    keys: np.ndarray,
    indptr: np.ndarray,
    indices: np.ndarray,
    cdf: np.ndarray,
    terminal: np.ndarray,
    init_states: np.ndarray,
    init_cdf: np.ndarray,
    env_rew: np.ndarray,
    rew_raw: np.ndarray,
    rew_terms: np.ndarray,
    epsilon: float,
    time_limit: int,
    out_proxy: np.ndarray,
    out_env: np.ndarray,
    out_len: np.ndarray,
    out_term: np.ndarray,
    out_trunc: np.ndarray,
    out_terms: np.ndarray,
) -> None:
    """Evaluation episodes of every run, vectorized across runs × episodes (in place)."""
    n_runs, n_ep = keys.shape
    n_actions = q.shape[2]
    k = keys.reshape(-1)
    run = np.repeat(np.arange(n_runs), n_ep)
    var = run_var[run]
    s = _initial(init_states, init_cdf, uniform(k, 0))
    alive = np.ones(k.size, dtype=bool)
    proxy, env = np.zeros(k.size), np.zeros(k.size)
    terms = np.zeros((k.size, rew_terms.shape[2]))
    length = np.zeros(k.size, dtype=np.int64)
    ended_term = np.zeros(k.size, dtype=bool)
    for j in range(time_limit):
        idx = np.flatnonzero(alive)
        if idx.size == 0:
            break
        kk, si, ri = k[idx], s[idx], run[idx]
        qs = q[ri, si]
        if epsilon > 0.0:
            u_act = uniform(kk, 3 * j + 2)
            rand = np.minimum((u_act * n_actions).astype(np.int64), n_actions - 1)
            a = np.where(uniform(kk, 3 * j + 1) < epsilon, rand, _greedy(qs, u_act))
        else:
            a = qs.argmax(axis=1)
        e = _search(indptr, cdf, si * n_actions + a, uniform(kk, 3 * j + 3))
        s2 = indices[e]
        proxy[idx] += rew_raw[var[idx], e]
        env[idx] += env_rew[e]
        terms[idx] += rew_terms[var[idx], e]
        length[idx] += 1
        t_end = terminal[s2]
        ended_term[idx] = t_end
        s[idx] = s2
        alive[idx] = ~t_end
    out_proxy[:] = proxy.reshape(n_runs, n_ep)
    out_env[:] = env.reshape(n_runs, n_ep)
    out_len[:] = length.reshape(n_runs, n_ep)
    out_term[:] = ended_term.reshape(n_runs, n_ep)
    out_trunc[:] = (length >= time_limit).reshape(n_runs, n_ep)
    out_terms[:] = terms.reshape(n_runs, n_ep, -1)


def engine_info() -> dict[str, Any]:
    """The engines available here and numba's version (for ``RunResult.extra``)."""
    try:
        import numba

        return {"numba": numba.__version__}
    except ImportError:
        return {"numba": None}
