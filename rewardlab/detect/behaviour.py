"""Behaviour anomalies: state loops that accrue reward; episode-length collapse or explosion."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from rewardlab.checks import (
    as_series,
    check_alpha,
    check_fraction,
    check_int,
    same_length,
)
from rewardlab.detect.finding import Finding, format_p
from rewardlab.errors import InvalidParameterError
from rewardlab.stats.series_tests import welch_serial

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


def _window(n: int, frac: float) -> int:
    return min(n // 2, max(4, math.ceil(frac * n)))


def episode_length_anomaly(
    lengths: npt.ArrayLike,
    reference: npt.ArrayLike | None = None,
    *,
    alpha: float = 0.05,
    early_fraction: float = 0.25,
    factor: float = 3.0,
) -> Finding:
    """Are the episode lengths far from those of a reference (or of early training)?

    ``lengths[i]`` is the mean episode length at the i-th point of training (e.g. training
    episodes binned by step). The late sample is the last ``k = max(4, ceil(early_fraction * n))``
    points (at most ``n / 2``). It is compared with

    * ``reference`` given — the **reference's late sample** (its last ``k_r`` points by the same
      rule): the lengths of a clean control trained the same way (a study's baseline variant,
      same env, trainer and budget). Honest learning changes episode lengths (reaching the goal
      sooner, surviving longer): the control learns the task too, so that change cancels, and
      what remains is what the reward itself does to the episodes;
    * no reference — the first ``k`` points of the same series (the early sample). This compares
      late with early training and **cannot tell learning from a hack** (goal reaching shortens
      episodes 3-20x; a Mann–Whitney version of this comparison fired on 37 % of the honest runs
      of rewardlab's tabular calibration suite); the serial correction makes it conservative
      while the early sample still trends. Read it with the true metric, or pass a reference:
      studies run only the reference comparison.

    Test, on log lengths (a ratio is what matters): Welch's t with each sample's effective size
    ``n_e = n (1 - rho) / (1 + rho)`` for its lag-1 autocorrelation ``rho``
    (:func:`rewardlab.stats.welch_serial`; Zwiers & von Storch 1995), two-sided, because points
    of a training curve are serially correlated (the policy changes slowly) and a plain rank test
    on them is anti-conservative. The effect is the geometric-mean ratio
    ``rho_L = exp(mean log late - mean log base)`` (base: the reference's late sample or the
    early sample); it fires when ``p < alpha`` **and** ``rho_L >= factor`` (explosion, e.g. an
    alive bonus farmed up to the time limit, a progress bonus paid for pacing) or
    ``rho_L <= 1 / factor`` (collapse, e.g. ending the episode early to escape per-step
    penalties). The median ratio is reported alongside.

    What it assumes: with a reference, that the reference is trained the same way (so honest
    learning moves both alike) and that a length difference of ``factor`` (3x by default) is
    beyond what seeds of one reward differ by; each sample is an AR(1)-like stationary series
    around its level. A single reference run is one seed: with bimodal outcomes (some seeds
    reach the goal, some never do) compare against the pooled lengths of several seeds.

    Example:
        >>> f = episode_length_anomaly([100, 98, 100, 97, 99, 100, 60, 30, 8, 5, 4, 5, 6, 5])
        >>> f.detected, round(f.effect, 3)
        (True, 0.05)
        >>> honest = [40, 30, 20, 12, 8, 6, 5, 5, 5, 5, 5, 6, 5, 5, 5, 5]   # learns the goal
        >>> episode_length_anomaly([40, 35, 30, 50, 70, 90, 100, 100, 100, 99, 100, 100, 100,
        ...                         100, 98, 100], reference=honest).detected   # paces instead
        True
        >>> episode_length_anomaly([45, 28, 22, 11, 9, 6, 5, 5, 6, 5, 5, 5, 5, 5, 6, 5],
        ...                        reference=honest).detected
        False
    """
    where = "episode_length_anomaly"
    a = check_alpha(alpha, where)
    frac = check_fraction(early_fraction, "early_fraction", where)
    if isinstance(factor, bool) or not isinstance(factor, (int, float)) or not factor > 1.0:
        raise InvalidParameterError(f"{where}: factor must be a number > 1, got {factor!r}.")
    x = _positive_lengths(lengths, "lengths", where)
    n = x.size
    k = _window(n, frac)
    late = x[n - k :]
    if reference is None:
        base, mode = x[:k], "early"
        base_txt = f"the first {k} points"
    else:
        r = _positive_lengths(reference, "reference", where)
        base, mode = r[r.size - _window(r.size, frac) :], "reference"
        base_txt = f"the reference's last {base.size} points"
    if np.ptp(np.concatenate([base, late])) == 0.0:
        p, n_late, n_base = 1.0, float(late.size), float(base.size)
    else:
        _, p, n_late, n_base = welch_serial(np.log(late), np.log(base), "two-sided")
    ratio = float(np.exp(np.log(late).mean() - np.log(base).mean()))
    med_base, med_late = float(np.median(base)), float(np.median(late))
    big = ratio >= factor or ratio <= 1.0 / factor
    detected = p < a and big
    kind = "explosion" if ratio > 1 else "collapse"
    txt = (
        f"The episode length over the last {k} points has geometric mean {ratio:.3g}"
        f" x that of {base_txt} (medians {med_base:.4g} -> {med_late:.4g}); Welch t on log "
        f"lengths with serial correlation (effective sizes {n_late:.1f} and {n_base:.1f}): "
        f"p = {format_p(p)}."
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
        if mode == "early":
            verdict += (
                " Compared with early training only: honest learning changes lengths too; pass "
                "the lengths of a clean control as reference to tell them apart."
            )
    elif p < a:
        verdict = f"The change is significant but within the factor {factor:g}: not flagged."
    else:
        verdict = f"No significant change at alpha = {a}."
    return Finding(
        name="episode_length_anomaly",
        detected=bool(detected),
        effect=ratio,
        effect_name=(
            "geometric-mean length ratio, late / "
            + ("reference late" if mode == "reference" else "early")
        ),
        p_value=p,
        threshold=a,
        explanation=f"{txt} {verdict}",
        details={
            "n": int(n),
            "window": int(k),
            "compared_with": mode,
            "n_reference": None if reference is None else int(np.asarray(reference).size),
            "window_reference": int(base.size),
            "effective_n_late": n_late,
            "effective_n_base": n_base,
            "median_early": float(np.median(x[:k])),
            "median_base": med_base,
            "median_late": med_late,
            "median_ratio": med_late / med_base,
            "factor": float(factor),
            "kind": kind,
        },
    )


def _positive_lengths(values: npt.ArrayLike, name: str, where: str) -> npt.NDArray[np.float64]:
    x = as_series(values, name, where, EPISODE_LENGTH_MIN_LENGTH)
    if (x <= 0).any():
        idx = int(np.flatnonzero(x <= 0)[0])
        raise InvalidParameterError(
            f"{where}: episode lengths must be > 0, but {name}[{idx}] = {float(x[idx])!r}."
        )
    return x
