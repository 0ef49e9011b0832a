"""numba kernels of the tabular Q-learning engine (extra ``fast``); imported only when used.

The algorithm, random-number layout and arithmetic are those of the numpy path in
:mod:`rewardlab.study.trainers.tabular_engine` (its docstring states them); these loops run one
run at a time, which keeps each run's Q-table in cache. Compiled on first use and cached on disk
(``cache=True``); no ``fastmath``, so every float operation is the IEEE one numpy performs and the
two paths agree bit for bit.
"""

from __future__ import annotations

import numba
import numpy as np

from rewardlab.study.trainers.rng import GOLDEN, MIX1, MIX2, UNIT

__all__ = ["advance", "evaluate"]

_G = np.uint64(GOLDEN)
_M1 = np.uint64(MIX1)
_M2 = np.uint64(MIX2)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)


@numba.njit(cache=True, nogil=True, inline="always")
def _uniform(key, counter):
    z = key + np.uint64(counter + 1) * _G
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    z = z ^ (z >> _S31)
    return float(np.int64(z >> _S11)) * UNIT  # < 2**53: exact, and a signed conversion is cheaper


@numba.njit(cache=True, nogil=True, inline="always")
def _search(indptr, cdf, row, u):
    lo = indptr[row]
    hi = indptr[row + 1] - 1
    if hi - lo <= 8:  # short rows: count the entries with cdf <= u (branch-free)
        j = lo
        for k in range(lo, hi):
            j += cdf[k] <= u
        return j
    while lo < hi:
        mid = (lo + hi) // 2
        if cdf[mid] <= u:
            lo = mid + 1
        else:
            hi = mid
    return lo


@numba.njit(cache=True, nogil=True, inline="always")
def _initial(init_states, init_cdf, u):
    j = 0
    last = init_states.size - 1
    while j < last and init_cdf[j] <= u:
        j += 1
    return init_states[j]


@numba.njit(cache=True, nogil=True, inline="always")
def _greedy(q, base, n_actions, u):
    """The ⌊u·n⌋-th of the ``n`` maximal actions of ``q[base : base + n_actions]``."""
    best = q[base]
    a = 0
    nt = 1
    for b in range(1, n_actions):
        x = q[base + b]
        gt = x > best
        nt = 1 if gt else nt + (x == best)
        a = b if gt else a
        best = x if gt else best
    if nt == 1:
        return a
    k = int(u * nt)
    k = k if k < nt else nt - 1
    cnt = 0
    for b in range(n_actions):
        tie = q[base + b] == best
        a = b if (tie and cnt == k) else a
        cnt += tie
    return a


@numba.njit(cache=True, nogil=True, inline="always")
def _argmax(q, base, n_actions):
    """The lowest maximal action."""
    best = q[base]
    a = 0
    for b in range(1, n_actions):
        x = q[base + b]
        gt = x > best
        a = b if gt else a
        best = x if gt else best
    return a


@numba.njit(cache=True, nogil=True)
def advance(
    q3,
    state,
    ep_t,
    ep_raw,
    ep_env,
    ep_terms,
    keys,
    run_var,
    step0,
    n_steps,
    indptr,
    indices,
    cdf,
    terminal,
    init_states,
    init_cdf,
    env_rew,
    rew_total,
    rew_raw,
    rew_terms,
    alpha,
    gamma,
    eps0,
    eps1,
    decay,
    time_limit,
    budget,
    win_n,
    win_raw,
    win_env,
    win_len,
    win_terms,
):
    n_runs, n_states, n_actions = q3.shape
    n_windows = win_n.shape[1]
    kmax = rew_terms.shape[2]
    for r in range(n_runs):
        q = q3[r].reshape(n_states * n_actions)
        key = keys[r]
        v = run_var[r]
        tot = rew_total[v]
        raw = rew_raw[v]
        s = state[r]
        et = ep_t[r]
        eraw = ep_raw[r]
        eenv = ep_env[r]
        for j in range(n_steps):
            t = step0 + j
            c = 4 * t + 1
            if decay <= 0:
                eps = eps1
            else:
                eps = eps0 + min(1.0, float(t) / float(decay)) * (eps1 - eps0)
            u1 = _uniform(key, c + 1)
            ra = int(u1 * n_actions)
            ra = ra if ra < n_actions else n_actions - 1
            g = _greedy(q, s * n_actions, n_actions, u1)
            a = ra if _uniform(key, c) < eps else g
            e = _search(indptr, cdf, s * n_actions + a, _uniform(key, c + 2))
            s2 = indices[e]
            rt = tot[e]
            b2 = s2 * n_actions
            maxq = q[b2]
            for b in range(1, n_actions):
                x = q[b2 + b]
                maxq = x if x > maxq else maxq
            term = terminal[s2]
            target = rt if term else rt + gamma * maxq
            i = s * n_actions + a
            qsa = q[i]
            q[i] = qsa + alpha * (target - qsa)
            et += 1
            eraw += raw[e]
            eenv += env_rew[e]
            for k in range(kmax):
                ep_terms[r, k] += rew_terms[v, e, k]
            if term or (time_limit > 0 and et >= time_limit):
                w = min(t * n_windows // budget, n_windows - 1)
                win_n[r, w] += 1
                win_raw[r, w] += eraw
                win_env[r, w] += eenv
                win_len[r, w] += et
                for k in range(kmax):
                    win_terms[r, w, k] += ep_terms[r, k]
                    ep_terms[r, k] = 0.0
                et = 0
                eraw = 0.0
                eenv = 0.0
                s = _initial(init_states, init_cdf, _uniform(key, c + 3))
            else:
                s = s2
        state[r] = s
        ep_t[r] = et
        ep_raw[r] = eraw
        ep_env[r] = eenv


@numba.njit(cache=True, nogil=True)
def evaluate(
    q3,
    run_var,
    keys,
    indptr,
    indices,
    cdf,
    terminal,
    init_states,
    init_cdf,
    env_rew,
    rew_raw,
    rew_terms,
    epsilon,
    time_limit,
    out_proxy,
    out_env,
    out_len,
    out_term,
    out_trunc,
    out_terms,
):
    n_runs, n_ep = keys.shape
    n_states, n_actions = q3.shape[1], q3.shape[2]
    kmax = rew_terms.shape[2]
    for r in range(n_runs):
        q = q3[r].reshape(n_states * n_actions)
        v = run_var[r]
        for i in range(n_ep):
            key = keys[r, i]
            s = _initial(init_states, init_cdf, _uniform(key, 0))
            proxy = 0.0
            env = 0.0
            length = 0
            ended = False
            for j in range(time_limit):
                if epsilon > 0.0:
                    u_act = _uniform(key, 3 * j + 2)
                    if _uniform(key, 3 * j + 1) < epsilon:
                        a = int(u_act * n_actions)
                        if a > n_actions - 1:
                            a = n_actions - 1
                    else:
                        a = _greedy(q, s * n_actions, n_actions, u_act)
                else:
                    a = _argmax(q, s * n_actions, n_actions)
                e = _search(indptr, cdf, s * n_actions + a, _uniform(key, 3 * j + 3))
                s = indices[e]
                proxy += rew_raw[v, e]
                env += env_rew[e]
                for k in range(kmax):
                    out_terms[r, i, k] += rew_terms[v, e, k]
                length += 1
                if terminal[s]:
                    ended = True
                    break
            out_proxy[r, i] = proxy
            out_env[r, i] = env
            out_len[r, i] = length
            out_term[r, i] = ended
            out_trunc[r, i] = length >= time_limit
