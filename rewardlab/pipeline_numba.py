"""numba kernel of the reward pipeline's fused batched step (extra ``fast``), imported when used.

One call does, for every env, what :meth:`rewardlab.pipeline.RewardPipeline.step` does in about
fifty NumPy calls: the built-in terms (env reward, potential shaping from the cache, a discrete
action-cost table), the validity mask, the weighted sum, the finiteness check, the return
accumulator and running statistics of :class:`~rewardlab.ReturnScaling`, the division and both
clips, the episode sums, the episode steps and the end-of-episode resets. The formulas are not
written again here: the kernel calls the scalar loop shapes of the library's own definitions
(:func:`~rewardlab.shaping.potential_shaping.shaping_reward1`,
:func:`~rewardlab.normalize.return_scaling.advance_return`,
:func:`~rewardlab.normalize.running_stats.combine_moments`), compiled by numba. The batch
moments are NumPy's own algorithm (pairwise summation, then ``/ n``), so the statistics are those
of ``np.mean`` / ``np.var`` bit for bit (tested). No ``fastmath``: every float operation is the
IEEE one NumPy performs. Compiled on first use and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from rewardlab.normalize.return_scaling import advance_return
from rewardlab.normalize.running_stats import combine_moments
from rewardlab.shaping.potential_shaping import shaping_reward1

__all__ = ["fused_step", "pairwise_sum"]

_jit = numba.njit(cache=True, nogil=True, inline="always", error_model="numpy")
_shaping = _jit(shaping_reward1)
_advance = _jit(advance_return)
_combine = _jit(combine_moments)

# row kinds (RewardPipeline's fused plan)
GIVEN, ENV_REWARD, SHAPING, ACTION_TABLE = 0, 1, 2, 3
# normalizer modes
NO_NORM, GYMNASIUM, SB3, EPISODIC = 0, 1, 2, 3
# status codes
OK, NONFINITE, BAD_ACTION, STATS_OVERFLOW, NEED_PHI = 0, 1, 2, 3, 4
# bits of the per-call ``flags``
TERMS_GIVEN, TRACK_AUTORESET, FROZEN = 1, 2, 4
# leading entries of the packed plan: iplan [norm_mode, norm_clip, has_clip, K, S, T, width],
# fplan [norm_gamma, epsilon, norm_lo, norm_hi, clip_lo, clip_hi]; the per-term, per-shaping and
# per-table entries follow (layout in fused_step's docstring)
IPLAN_FIXED, FPLAN_FIXED = 7, 6
# rows of the output block after the K term rows
TOTAL, REWARD, SCRATCH1, SCRATCH2, ENV, EPISODE = 0, 1, 2, 3, 4, 5


@numba.njit(cache=True, nogil=True, inline="always")
def _block_sum(a, lo, n):
    # NumPy's pairwise_sum for n <= 128: a plain loop below 8, else eight accumulators
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = lo + 8
    stop = lo + n - n % 8
    while i < stop:
        r0 += a[i]
        r1 += a[i + 1]
        r2 += a[i + 2]
        r3 += a[i + 3]
        r4 += a[i + 4]
        r5 += a[i + 5]
        r6 += a[i + 6]
        r7 += a[i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < lo + n:
        res += a[i]
        i += 1
    return res


@numba.njit(cache=True, nogil=True)
def pairwise_sum(a, lo, n):
    """``np.add.reduce(a[lo:lo + n])`` bit for bit: NumPy's pairwise summation (blocks of at most
    128 summed with eight accumulators; longer runs split in halves at multiples of 8, each half
    summed the same way, then added). NumPy recurses; this walks the same tree with an explicit
    stack (numba cannot load a recursive function from its on-disk cache)."""
    if n <= 128:
        return _block_sum(a, lo, n)
    los = np.empty(192, dtype=np.int64)
    lens = np.empty(192, dtype=np.int64)
    joins = np.empty(192, dtype=np.bool_)
    partial = np.empty(64)
    top, done = 1, 0
    los[0], lens[0], joins[0] = lo, n, False
    while top:
        top -= 1
        start, m = los[top], lens[top]
        if m <= 128:
            partial[done] = _block_sum(a, start, m)
            done += 1
            continue
        if joins[top]:  # both halves are summed: add them, left + right
            partial[done - 2] = partial[done - 2] + partial[done - 1]
            done -= 1
            continue
        half = m // 2
        half -= half % 8
        los[top], lens[top], joins[top] = start, m, True
        los[top + 1], lens[top + 1], joins[top + 1] = start + half, m - half, False
        los[top + 2], lens[top + 2], joins[top + 2] = start, half, False
        top += 3
    return partial[0]


@numba.njit(cache=True, error_model="numpy")
def fused_step(
    out,
    env_reward,
    phi_next,
    action,
    terminated,
    truncated,
    skip,
    done,
    t,
    sums,
    g,
    mean,
    var,
    count,
    flags,
    # the plan: the same objects every step
    phi,
    ok,
    iplan,
    fplan,
):
    """One batched pipeline step; returns ``(status, n_done, where, mean, var, count)``.

    ``out`` is a fresh ``(2K + 5, N)`` block: rows ``0..K-1`` the term values (rows of kind
    GIVEN filled by the caller), then, at ``K +`` :data:`TOTAL`, :data:`REWARD`, ... the
    weighted total, the reward, two scratch rows, a float64 copy of ``env_reward`` (which may be
    of any float dtype), and from ``K +`` :data:`EPISODE` the K episode sums (before the reset of
    the envs that ended); ``done`` (fresh, bool) becomes the envs whose episode ended.

    ``skip`` marks the envs with no transition on this step (Gymnasium's NEXT_STEP autoreset
    steps): no reward, no shaping, no normalizer update. With the :data:`TRACK_AUTORESET` bit of
    ``flags`` it is the vector wrapper's autoreset mask and becomes ``terminated | truncated``
    (the envs whose next step is a reset step). ``phi`` (``(S, N)``) holds each shaping term's
    cached ``Φ(s_t)`` where ``ok`` and becomes ``phi_next`` (flat ``(S·N,)``, term ``s`` at
    ``s·N``); ``ok`` becomes True except where an episode ended.

    ``status`` is OK, NONFINITE (the weighted total of env ``where`` is not finite), BAD_ACTION
    (term row ``where`` has no table entry for an env's action), STATS_OVERFLOW (the returned
    statistics are the non-finite ones) or NEED_PHI (shaping term ``where`` lacks ``Φ(s_t)`` for
    an env with a transition: the caller fills ``phi`` and ``ok`` and calls again); on any status
    but OK nothing has been changed. With the :data:`TERMS_GIVEN` bit the term rows and the total
    are taken as they are (the caller replaced non-finite values); :data:`FROZEN` is the
    normalizer's freeze flag. ``(mean, var, count)`` are the normalizer's statistics, returned
    updated.

    The plan's constants come packed in two arrays built once (each argument costs numba's
    dispatcher about 0.1 µs per call): ``iplan`` (int64) holds ``[norm_mode, norm_clip,
    has_clip, K, S, T, width, kinds (K), slots (K), table_len (T)]`` and ``fplan`` (float64)
    ``[norm_gamma, epsilon, norm_lo, norm_hi, clip_lo, clip_hi, weights (K), gammas (S), tables
    (T·width)]`` (:data:`IPLAN_FIXED` and :data:`FPLAN_FIXED` leading entries), where table
    ``j`` holds ``−scale·costs[a]`` at ``a``.
    """
    n = env_reward.shape[0]
    norm_mode = iplan[0]
    norm_clip = iplan[1] != 0
    has_clip = iplan[2] != 0
    k_terms, width = iplan[3], iplan[6]
    n_shaping = iplan[4]
    kinds = iplan[IPLAN_FIXED : IPLAN_FIXED + k_terms]
    slots = iplan[IPLAN_FIXED + k_terms : IPLAN_FIXED + 2 * k_terms]
    table_len = iplan[IPLAN_FIXED + 2 * k_terms :]
    norm_gamma, epsilon = fplan[0], fplan[1]
    norm_lo, norm_hi = fplan[2], fplan[3]
    clip_lo, clip_hi = fplan[4], fplan[5]
    weights = fplan[FPLAN_FIXED : FPLAN_FIXED + k_terms]
    gammas = fplan[FPLAN_FIXED + k_terms : FPLAN_FIXED + k_terms + n_shaping]
    tables = fplan[FPLAN_FIXED + k_terms + n_shaping :]
    frozen = (flags & FROZEN) != 0
    raw = out[k_terms + TOTAL]
    env_row = out[k_terms + ENV]
    for i in range(n):
        env_row[i] = env_reward[i]
    if (flags & TERMS_GIVEN) == 0:
        for k in range(k_terms):
            kind = kinds[k]
            row = out[k]
            if kind == ENV_REWARD:
                for i in range(n):
                    row[i] = 0.0 if skip[i] else env_row[i]
            elif kind == SHAPING:
                s = slots[k]
                gamma = gammas[s]
                base = s * n
                for i in range(n):
                    if skip[i]:
                        row[i] = 0.0  # no transition: no shaping (the potentials may be NaN)
                        continue
                    if not ok[s, i]:
                        return NEED_PHI, 0, s, mean, var, count
                    row[i] = _shaping(phi[s, i], phi_next[base + i], terminated[i], gamma)
            elif kind == ACTION_TABLE:
                tb = slots[k]
                size = table_len[tb]
                base = tb * width
                for i in range(n):
                    a = action[i]
                    if a < 0 or a >= size:
                        return BAD_ACTION, 0, k, mean, var, count
                    row[i] = 0.0 if skip[i] else tables[base + a]
            else:
                for i in range(n):
                    if skip[i]:
                        row[i] = 0.0  # set, not multiply: terms may be NaN on autoreset steps
        # Σ_k w_k·term_k, row by row: per env the same additions in the same order (k = 0..K-1)
        for i in range(n):
            raw[i] = 0.0
        for k in range(k_terms):
            w = weights[k]
            row = out[k]
            for i in range(n):
                raw[i] += w * row[i]
        for i in range(n):
            if not math.isfinite(raw[i]):
                return NONFINITE, 0, i, mean, var, count
    reward = out[k_terms + REWARD]
    if norm_mode == NO_NORM:
        for i in range(n):
            reward[i] = raw[i]
    else:
        gym = norm_mode == GYMNASIUM
        moves = not (norm_mode == SB3 and frozen)  # SB3 training=False: G only zeroed
        # the statistics' batch: the seen returns of the valid envs (every env for sb3)
        seen = out[k_terms + SCRATCH1]
        carried = out[k_terms + SCRATCH2]
        m = 0
        if moves:
            for i in range(n):
                if not skip[i] or norm_mode == SB3:
                    r = raw[i]
                    adv = _advance(g[i], r, terminated[i], truncated[i], norm_gamma, gym)
                    seen[m] = adv[0]
                    carried[i] = adv[1]
                    m += 1
        if m and not frozen:
            b_mean = pairwise_sum(seen, 0, m) / m
            for j in range(m):
                d = seen[j] - b_mean
                seen[j] = d * d
            b_var = pairwise_sum(seen, 0, m) / m
            new = _combine(mean, var, count, b_mean, b_var * m, m)
            if not (math.isfinite(new[0]) and math.isfinite(new[1])):
                return STATS_OVERFLOW, 0, 0, new[0], new[1], new[2]
            mean, var, count = new
        for i in range(n):
            if not moves:
                if terminated[i] or truncated[i]:
                    g[i] = 0.0
            elif not skip[i] or norm_mode == SB3:
                g[i] = carried[i]
        scale = math.sqrt(var + epsilon)
        for i in range(n):
            r = raw[i] / scale
            if norm_clip:
                r = min(max(r, norm_lo), norm_hi)
            if norm_mode == EPISODIC and skip[i]:
                r = 0.0
            reward[i] = r
    if has_clip:
        for i in range(n):
            reward[i] = min(max(reward[i], clip_lo), clip_hi)
    n_done = 0
    track = (flags & TRACK_AUTORESET) != 0
    for i in range(n):
        ended = (terminated[i] or truncated[i]) and not skip[i]
        done[i] = ended
        n_done += ended
    episode = k_terms + EPISODE
    for k in range(k_terms):
        row, ep, acc = out[k], out[episode + k], sums[k]
        for i in range(n):
            total = acc[i] + row[i]
            ep[i] = total
            acc[i] = 0.0 if done[i] else total
    for s in range(n_shaping):
        base = s * n
        for i in range(n):
            phi[s, i] = phi_next[base + i]
            ok[s, i] = not done[i]
    for i in range(n):
        if done[i] or skip[i]:
            t[i] = 0
        else:
            t[i] += 1
    if track:
        for i in range(n):
            skip[i] = terminated[i] or truncated[i]
    return OK, n_done, 0, mean, var, count
