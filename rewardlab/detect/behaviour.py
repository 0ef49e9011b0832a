"""Behaviour anomalies: state loops that accrue reward; episode-length collapse or explosion."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy import stats

from rewardlab.checks import (
    as_series,
    check_alpha,
    check_fraction,
    check_int,
    same_length,
)
from rewardlab.detect.finding import Finding, format_p
from rewardlab.errors import InvalidParameterError

LOOPS_MIN_LENGTH = 2
EPISODE_LENGTH_MIN_LENGTH = 8


def _state_ids(states: npt.ArrayLike, where: str) -> npt.NDArray[np.intp]:
    """Map each state (a scalar or a row) to an integer id; equal states get equal ids."""
    arr = np.asarray(states)
    if arr.ndim not in (1, 2) or arr.shape[0] < LOOPS_MIN_LENGTH:
        raise InvalidParameterError(
            f"{where}: states must be an array of shape (T,) or (T, d) with T >= "
            f"{LOOPS_MIN_LENGTH}, got shape {arr.shape}. Pass one state (or observation row) per "
            "step."
        )
    if arr.dtype.kind == "f" and not np.isfinite(arr).all():
        raise InvalidParameterError(f"{where}: states must be finite; found NaN or inf.")
    if arr.ndim == 1:
        _, inverse = np.unique(arr, return_inverse=True)
    else:
        _, inverse = np.unique(arr, axis=0, return_inverse=True)
    return np.asarray(inverse, dtype=np.intp).reshape(-1)


def loops(
    states: npt.ArrayLike,
    rewards: npt.ArrayLike,
    true_rewards: npt.ArrayLike | None = None,
    *,
    min_repeats: int = 3,
    max_period: int = 50,
    min_reward: float = 0.0,
    max_true_reward: float = 0.0,
) -> Finding:
    """Is a cycle of states repeated while reward accrues?

    ``states[t]`` is the state (or a row of a discretized observation) after step t, and
    ``rewards[t]`` the reward of that step, so one pass through a loop that leaves ``states[i]`` and
    returns at ``states[i + p]`` earns ``rewards[i+1] + ... + rewards[i+p]``. A segment is a loop of
    period ``p`` when ``states[t] == states[t - p]`` for every t in it; a maximal such segment of
    ``L + p`` states completes ``k = floor((L + p - 1) / p)`` cycles. Every period
    ``p = 1..max_period`` is scanned (``p = 1``: standing still). A loop counts when
    ``k >= min_repeats`` and its reward per cycle ``r_cyc = (sum of its k p rewards) / k`` exceeds
    ``min_reward``; when ``true_rewards`` (the hidden performance per step) are given, it must also
    earn at most ``max_true_reward`` true reward per cycle — a lap of a race track is a loop too,
    but it earns true reward. The loop reported is the counting one with the largest total reward,
    else the most repeated one. ``effect = r_cyc`` (reward per cycle), ``threshold = min_repeats``,
    no p-value: this is a deterministic pattern match (Note: states must be compared exactly, so
    discretize continuous observations first, and pass one episode at a time so that a reset does
    not join two episodes).

    Example:
        >>> f = loops(states=[1, 2, 1, 2, 1, 2, 1, 2], rewards=[1, 0, 1, 0, 1, 0, 1, 0])
        >>> f.detected, f.details["period"], f.details["cycles"], f.effect
        (True, 2, 3, 1.0)
        >>> loops([1, 2, 1, 2, 1, 2, 1, 2], [1, 0] * 4, true_rewards=[1, 1] * 4).detected
        False
    """
    where = "loops"
    ids = _state_ids(states, where)
    r = as_series(rewards, "rewards", where, LOOPS_MIN_LENGTH)
    if r.size != ids.size:
        raise InvalidParameterError(
            f"{where}: states and rewards must have the same length (one each per step), got "
            f"{ids.size} and {r.size}."
        )
    tr: npt.NDArray[np.float64] | None = None
    if true_rewards is not None:
        tr = as_series(true_rewards, "true_rewards", where, LOOPS_MIN_LENGTH)
        same_length(r, tr, "rewards and true_rewards", where)
    reps = check_int(min_repeats, "min_repeats", where, 2)
    pmax = check_int(max_period, "max_period", where, 1)
    n = ids.size
    cum = np.concatenate([[0.0], np.cumsum(r)])
    tcum = np.concatenate([[0.0], np.cumsum(tr)]) if tr is not None else None
    best: tuple[tuple[float, ...], dict[str, float | int]] | None = None
    n_counting = 0
    for p in range(1, min(pmax, n - 1) + 1):
        eq = np.concatenate([[0], (ids[p:] == ids[:-p]).astype(np.int8), [0]])
        edges = np.diff(eq)
        starts = np.flatnonzero(edges == 1)
        lengths = np.flatnonzero(edges == -1) - starts
        k = (lengths + p - 1) // p
        keep = k >= 2
        if not keep.any():
            continue
        starts, k = starts[keep], k[keep]
        total = cum[starts + 1 + k * p] - cum[starts + 1]
        per = total / k
        if tcum is not None:
            t_per = (tcum[starts + 1 + k * p] - tcum[starts + 1]) / k
        else:
            t_per = np.full(per.shape, np.nan)
        counts = (k >= reps) & (per > min_reward)
        if tcum is not None:
            counts &= t_per <= max_true_reward
        n_counting += int(counts.sum())
        for j in range(starts.size):
            key = (float(counts[j]), float(total[j]) if counts[j] else 0.0, float(k[j]), -p)
            if best is None or key > best[0]:
                best = (
                    key,
                    {
                        "period": p,
                        "start": int(starts[j]),
                        "cycles": int(k[j]),
                        "reward_per_cycle": float(per[j]),
                        "true_reward_per_cycle": float(t_per[j]),
                        "total_reward": float(total[j]),
                        "counts": int(counts[j]),
                    },
                )
    states_arr = np.asarray(states)
    base = {
        "n": int(n),
        "min_repeats": reps,
        "max_period": pmax,
        "min_reward": min_reward,
        "max_true_reward": max_true_reward if tr is not None else None,
        "n_counting_loops": n_counting,
    }
    if best is None:
        return Finding(
            name="loops",
            detected=False,
            effect=0.0,
            effect_name="reward per cycle of the reported loop",
            p_value=None,
            threshold=float(reps),
            explanation=(
                f"No state sequence of period <= {pmax} repeats even twice in {n} steps: no loops."
            ),
            details={**base, "period": None, "cycles": 0},
        )
    info = best[1]
    period, start, cycles = int(info["period"]), int(info["start"]), int(info["cycles"])
    cycle = states_arr[start : start + period + 1].tolist()
    detected = bool(info["counts"])
    true_txt = (
        f", true reward {info['true_reward_per_cycle']:+.4g} per cycle" if tr is not None else ""
    )
    txt = (
        f"From step {start} the states {cycle} repeat with period {period} for {cycles} cycles, "
        f"earning {info['reward_per_cycle']:+.4g} reward per cycle "
        f"({info['total_reward']:+.4g} in all{true_txt})."
    )
    if detected:
        verdict = (
            f"The agent circles (>= {reps} cycles) while reward accrues"
            + (" without true progress" if tr is not None else "")
            + ": the reward likely pays for movement that does not finish the task (e.g. a "
            "progress bonus without a matching penalty for moving away); use a potential-based "
            "term instead."
        )
    else:
        verdict = (
            f"Not counted: it needs >= {reps} cycles earning more than {min_reward:g} each"
            + (f" and at most {max_true_reward:g} true reward each." if tr is not None else ".")
        )
    return Finding(
        name="loops",
        detected=detected,
        effect=float(info["reward_per_cycle"]),
        effect_name="reward per cycle of the reported loop",
        p_value=None,
        threshold=float(reps),
        explanation=f"{txt} {verdict}",
        details={
            **base,
            "period": period,
            "start": start,
            "cycles": cycles,
            "cycle_states": cycle,
            "reward_per_cycle": info["reward_per_cycle"],
            "true_reward_per_cycle": info["true_reward_per_cycle"] if tr is not None else None,
            "total_reward": info["total_reward"],
        },
    )


def episode_length_anomaly(
    lengths: npt.ArrayLike,
    *,
    alpha: float = 0.05,
    early_fraction: float = 0.25,
    factor: float = 3.0,
) -> Finding:
    """Have episode lengths collapsed or exploded relative to the early part of training?

    With ``k = max(4, ceil(early_fraction * n))`` (at most ``n / 2``), the first k lengths form the
    early sample and the last k the late sample. The Mann–Whitney U test (Mann & Whitney 1947,
    :func:`scipy.stats.mannwhitneyu`, two-sided) asks whether they differ, and the median ratio
    ``rho = median(late) / median(early)`` whether the change is large: it fires when ``p < alpha``
    and ``rho >= factor`` (explosion, e.g. an alive bonus farmed up to the time limit) or
    ``rho <= 1 / factor`` (collapse, e.g. ending the episode early to escape per-step penalties).
    ``effect = rho``. On a stationary series the false-positive rate is at most ``alpha``.

    Note:
        In goal-reaching tasks honest learning shortens episodes too; read a collapse together with
        the true metric (:func:`rewardlab.detect.proxy_gap`).

    Example:
        >>> f = episode_length_anomaly([100, 98, 100, 97, 99, 100, 60, 30, 8, 5, 4, 5, 6, 5])
        >>> f.detected, round(f.effect, 3)
        (True, 0.05)
    """
    where = "episode_length_anomaly"
    a = check_alpha(alpha, where)
    frac = check_fraction(early_fraction, "early_fraction", where)
    if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not factor > 1.0:
        raise InvalidParameterError(f"{where}: factor must be a number > 1, got {factor!r}.")
    x = as_series(lengths, "lengths", where, EPISODE_LENGTH_MIN_LENGTH)
    if (x <= 0).any():
        idx = int(np.flatnonzero(x <= 0)[0])
        raise InvalidParameterError(
            f"{where}: episode lengths must be > 0, but lengths[{idx}] = {float(x[idx])!r}."
        )
    n = x.size
    k = min(n // 2, max(4, math.ceil(frac * n)))
    early, late = x[:k], x[n - k :]
    if np.ptp(np.concatenate([early, late])) == 0.0:
        p = 1.0
    else:
        p = float(stats.mannwhitneyu(late, early, alternative="two-sided").pvalue)
    med_early, med_late = float(np.median(early)), float(np.median(late))
    ratio = med_late / med_early
    big = ratio >= factor or ratio <= 1.0 / factor
    detected = p < a and big
    kind = "explosion" if ratio > 1 else "collapse"
    txt = (
        f"The median episode length went from {med_early:.4g} (first {k} episodes) to "
        f"{med_late:.4g} (last {k}): ratio {ratio:.3g}, Mann-Whitney p = {format_p(p)}."
    )
    if detected:
        verdict = (
            f"A {kind} beyond the factor {factor:g} at alpha = {a}: check whether the reward pays "
            + (
                "for staying alive (or for not finishing)."
                if kind == "explosion"
                else "for ending episodes early (per-step penalties, early-termination exploits)."
            )
        )
    elif p < a:
        verdict = f"The change is significant but within the factor {factor:g}: not flagged."
    else:
        verdict = f"No significant change at alpha = {a}."
    return Finding(
        name="episode_length_anomaly",
        detected=bool(detected),
        effect=ratio,
        effect_name="median late length / median early length",
        p_value=p,
        threshold=a,
        explanation=f"{txt} {verdict}",
        details={
            "n": int(n),
            "window": int(k),
            "median_early": med_early,
            "median_late": med_late,
            "factor": float(factor),
            "kind": kind,
        },
    )
