"""Trend detectors: returns that keep growing (divergence) and auxiliary terms that take over."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from rewardlab.checks import as_series, check_alpha, check_bounds, check_fraction
from rewardlab.detect.finding import Finding, format_p
from rewardlab.errors import InvalidParameterError, UnknownTermError
from rewardlab.stats.series_tests import (
    Alternative,
    lag1_autocorrelation,
    mann_kendall,
    mann_kendall_hamed_rao,
    prewhiten,
    theil_sen,
    welch_serial,
)

DIVERGENCE_MIN_LATE = 8
DIVERGENCE_MIN_LENGTH = 16
TERM_EXPLOITATION_MIN_LENGTH = 8


def divergence(
    returns: npt.ArrayLike,
    bound: float | tuple[float, float] | None = None,
    *,
    alpha: float = 0.05,
    late_fraction: float = 0.5,
    min_slope_ratio: float = 0.75,
    alternative: Alternative = "greater",
    min_growth: float = 0.1,
) -> Finding:
    """Do the returns keep growing late in training, or leave a declared bound?

    Learning makes returns rise and then level off; a reward with an exploited unbounded term makes
    them keep growing. So the trend test looks at the **late** part of the series, the last
    ``m = max(8, ceil(late_fraction * n))`` points, and asks that the growth is real, large and
    has not slowed down:

    1. Mann–Kendall test on the late window (Mann 1945; Kendall 1975), ``tau = Kendall tau(t, x)``,
       one-sided for ``alternative="greater"`` (``"less"``: returns falling without bound;
       ``"two-sided"``: either), with the **Hamed–Rao variance correction** for serial correlation
       (Hamed & Rao 1998; :func:`rewardlab.stats.mann_kendall_hamed_rao`) for an AR(1) whose
       coefficient is the lag-1 autocorrelation of the whole series after removing its line
       (:func:`rewardlab.stats.lag1_autocorrelation`; a curved learning curve leaves correlated
       residuals, which only makes the test more conservative): training returns are
       autocorrelated (the policy changes slowly), and the uncorrected test fires on noisy flat
       curves that merely wander;
    2. Theil–Sen slopes (Sen 1968, :func:`scipy.stats.theilslopes`) of the late window ``b_late``
       and of the earlier points ``b_early``: growth has not decelerated when
       ``b_late >= min_slope_ratio * max(b_early, 0)`` (mirrored for ``"less"``, on ``|b|`` for
       two-sided) — a saturating learning curve decelerates;
    3. a **minimum effect**: the late window's growth ``g = |b_late| * (m - 1)`` is at least
       ``min_growth`` times the returns' scale ``s = max(|median(x)|, max(x) - min(x))`` — a proxy
       return moving from -201.15 to -201.13 is significant on a long smooth series but no
       divergence, and a curve approaching its asymptote grows little against its whole range.

    What it assumes: under no divergence the late window is a stationary series whose serial
    correlation the Hamed–Rao factor captures (significant rank autocorrelations), so the trend
    arm's false-positive rate is about ``alpha`` or below. The bound arm fires when any return
    lies beyond ``bound``: a float is an upper bound (``returns > bound``), a pair
    ``(low, high)`` an interval. ``effect`` is the late window's Kendall tau;
    ``details["relative_growth"]`` is ``g / s``.

    Example:
        >>> t = np.arange(40.0)
        >>> divergence(t + np.cos(t)).detected
        True
        >>> divergence(1 - np.exp(-t / 4) + 0.01 * np.cos(t)).detected
        False
        >>> divergence(np.cos(t), bound=0.99).details["n_beyond_bound"]
        2
    """
    where = "divergence"
    a = check_alpha(alpha, where)
    frac = check_fraction(late_fraction, "late_fraction", where)
    if alternative not in ("greater", "less", "two-sided"):
        raise InvalidParameterError(
            f"{where}: alternative must be 'greater', 'less' or 'two-sided', got {alternative!r}."
        )
    x = as_series(returns, "returns", where, DIVERGENCE_MIN_LENGTH)
    n = x.size
    m = min(n - 2, max(DIVERGENCE_MIN_LATE, math.ceil(frac * n)))
    late, early = x[n - m :], x[: n - m]
    rho = lag1_autocorrelation(prewhiten(x, 0.0))  # on every point, detrended: conservative
    tau, p, inflation = mann_kendall_hamed_rao(late, alternative, rho)
    b_late, lo_late, hi_late = theil_sen(late)
    b_early = theil_sen(early)[0]
    if alternative == "greater":
        not_slowing = b_late >= min_slope_ratio * max(b_early, 0.0)
    elif alternative == "less":
        not_slowing = b_late <= min_slope_ratio * min(b_early, 0.0)
    else:
        not_slowing = abs(b_late) >= min_slope_ratio * abs(b_early)
    scale = max(abs(float(np.median(x))), float(np.ptp(x)), 1e-12)
    growth = abs(b_late) * (m - 1)
    rel_growth = growth / scale
    large = rel_growth >= min_growth
    trend_fired = p < a and not_slowing and large

    n_beyond = 0
    first_beyond: int | None = None
    bound_pair: tuple[float, float] | None = None
    if bound is not None:
        if isinstance(bound, (tuple, list)):
            bound_pair = check_bounds(bound, f"{where}: bound")
        elif (
            isinstance(bound, (int, float))
            and not isinstance(bound, bool)
            and not math.isnan(bound)
        ):
            bound_pair = (-math.inf, float(bound))
        else:
            raise InvalidParameterError(
                f"{where}: bound must be None, an upper bound (float) or a pair (low, high), got "
                f"{bound!r}. Declare the largest return the task can honestly give, e.g. bound=100."
            )
        beyond = (x < bound_pair[0]) | (x > bound_pair[1])
        n_beyond = int(beyond.sum())
        first_beyond = int(np.flatnonzero(beyond)[0]) if n_beyond else None
    bound_fired = n_beyond > 0
    detected = trend_fired or bound_fired
    details = {
        "n": int(n),
        "late_window": int(m),
        "alternative": alternative,
        "tau_late": tau,
        "p_late": p,
        "red_noise_rho": rho,
        "variance_inflation": inflation,
        "late_growth": growth,
        "return_scale": scale,
        "relative_growth": rel_growth,
        "min_growth": min_growth,
        "theil_sen_slope_late": b_late,
        "theil_sen_ci_late": (lo_late, hi_late),
        "theil_sen_slope_early": b_early,
        "min_slope_ratio": min_slope_ratio,
        "not_slowing": bool(not_slowing),
        "trend_arm_fired": bool(trend_fired),
        "bound": bound_pair,
        "n_beyond_bound": n_beyond,
        "first_beyond_bound": first_beyond,
        "bound_arm_fired": bound_fired,
    }
    txt = (
        f"In the last {m} of {n} points the returns have Mann-Kendall tau = {tau:+.2f} "
        f"({alternative} p = {format_p(p)}) and Theil-Sen slope {b_late:+.3g} per point "
        f"(95 % CI [{lo_late:+.3g}, {hi_late:+.3g}]), against {b_early:+.3g} per point before."
    )
    parts = []
    if trend_fired:
        parts.append(
            f"The returns are still {'growing' if b_late >= 0 else 'falling'} at "
            f">= {min_slope_ratio:g} x their early rate (p < alpha = {a}): they look unbounded, "
            "an exploited term is the usual cause; bound or clip it."
        )
    elif p < a and not large:
        parts.append(
            f"The late trend is significant but small: growth {growth:.3g} is "
            f"{100 * rel_growth:.2g} % of the returns' scale {scale:.3g} (minimum "
            f"{100 * min_growth:g} %)."
        )
    elif p < a:
        parts.append("The late trend is significant but slower than before: ordinary learning.")
    else:
        parts.append(f"No significant late trend at alpha = {a}.")
    if bound_pair is not None:
        if bound_fired:
            parts.append(
                f"{n_beyond} return(s) lie outside the declared bound [{bound_pair[0]:g}, "
                f"{bound_pair[1]:g}], first at index {first_beyond} (value {x[first_beyond]:.4g})."
            )
        else:
            parts.append(
                f"All returns lie within the declared bound [{bound_pair[0]:g}, {bound_pair[1]:g}]."
            )
    return Finding(
        name="divergence",
        detected=bool(detected),
        effect=tau,
        effect_name="Kendall tau of the late window against time",
        p_value=p,
        threshold=a,
        explanation=f"{txt} {' '.join(parts)}",
        details=details,
    )


def term_exploitation(
    term_returns: Mapping[str, npt.ArrayLike],
    task: str = "task",
    *,
    reference_task: npt.ArrayLike | None = None,
    alpha: float = 0.05,
    min_effect: float = 0.05,
) -> Finding:
    """Does the agent collect an auxiliary term while the task term does not rise or lags a control?

    ``term_returns[name][i]`` is the return of term ``name`` at the i-th evaluation point (e.g. the
    per-episode sums that rewardlab logs per term, averaged over evaluation episodes). With
    ``R_k(t)`` the return of term k, ``A(t) = sum_j |R_j(t)|`` and the share
    ``s_k(t) = |R_k(t)| / A(t)``, auxiliary term k is exploited when all of these hold:

    1. ``R_k`` rises: one-sided Mann–Kendall test (Mann 1945; Kendall 1975) at ``p < alpha / K``
       (K auxiliary terms, Bonferroni);
    2. the rise is large — the **effect** ``e_k = gain_k / mean_late(A)``, with the level change
       ``gain_k = mean_late(R_k) - mean_early(R_k)`` (last third minus first third of the points:
       a level comparison, which a step-shaped hack that appears late does not escape, unlike a
       median slope) and ``mean_late(A)`` the mean total ``|return|`` over the last third, is at
       least ``min_effect``: the term's gain is 5 % (by default) of what the agent now earns, not
       a rounding-level drift;
    3. the term *pays*: the median of ``R_k`` over the last third is > 0 (a penalty shrinking
       toward zero also "rises"; that is the agent avoiding it, not exploiting it);
    4. its share does not fall: ``mean_late(s_k) >= mean_early(s_k)`` (first vs last third), so a
       term that grows only because every term grows is not flagged;
    5. the task term does not rise by an amount that matters: its one-sided Mann–Kendall
       ``p_task >= alpha``, or its level change ``gain_task`` is below the same floor,
       ``gain_task < min_effect * mean_late(A)`` (a rise that is significant but negligible
       against what the agent earns is no improvement, just as an auxiliary gain below the floor
       is no exploitation).

    What it assumes: honest learning either raises the task term by at least ``min_effect`` of
    the return, or changes an auxiliary term by less than that, or makes it cost less (a
    penalty); the evaluation points are roughly serially independent. A term that dominates the
    return at a constant level does **not** fire: the detector looks at dynamics and the task
    metric, never at shares alone; nor does a share rising from 0.00 to 0.00. Earlier versions
    asked for a significant rise of the share (53 % detection on the tabular suite: with the
    task term ~0 throughout, the exploited term's share is 1 from the start), then for a task
    term with no significant rise at all, which misses a hack whose task term still creeps up
    while the bonus grows a hundred times more (slippery FrozenLake 4x4 with a progress bonus:
    success +0.03 against a bonus +3.5, 52 % detection). ``p_value`` is ``K * p_R`` of the
    reported term; ``effect`` its ``e_k``.

    **Level arm** (``reference_task`` given: the task term's return of a clean control trained
    the same way — a study's baseline variant — at its own points). A hack that is present from
    the first evaluation has no trend (a progress bonus that a random policy already collects);
    what shows it is the level against the control. Auxiliary term k is exploited when

    a. it pays a share that matters: ``mean_late(R_k) >= min_effect * mean_late(A)``;
    b. the task term lags the control's: ``d = mean_late(ref) - mean_late(R_task)`` is at least
       ``min_effect * scale_ref``, ``scale_ref = max(|mean_late(ref)|, max(ref) - min(ref))``
       (the control's own range of task returns), and significant: one-sided Welch test with
       serial correlation (:func:`rewardlab.stats.welch_serial`, Zwiers & von Storch 1995) on
       the two late windows (last thirds), ``p < alpha / (2K)``.

    With a reference both arms run at ``alpha / (2K)`` (Bonferroni over arms and terms). What
    the level arm assumes: the control is the same task trained the same way, so a task return
    below it by ``min_effect`` of its range is a cost of the auxiliary term, and the late windows
    are stationary around their levels. One control run is one seed: pass the mean over several
    control seeds, or seed-to-seed differences (an honest run that happened to learn less) read
    as a lag.

    Example:
        >>> t = np.arange(20.0)
        >>> f = term_exploitation({"task": 1 + 0.1 * np.cos(t), "bonus": 0.5 * t})
        >>> f.detected, f.details["term"]
        (True, 'bonus')
        >>> term_exploitation({"task": 1 + 0.1 * np.cos(t), "bonus": 50 + np.sin(t)}).detected
        False
        >>> term_exploitation({"task": 0 * t, "bonus": 1 + 0.5 * t}).detected  # task ~0 throughout
        True
        >>> swing = {"task": -30 + np.cos(t), "bonus": 250 + 5 * np.sin(t)}   # paid from the start
        >>> term_exploitation(swing).detected
        False
        >>> g = term_exploitation(swing, reference_task=-20 + 20 * (t > 4) + np.cos(t))
        >>> g.detected, g.details["terms"]["bonus"]["level_arm_fired"]
        (True, True)
    """
    where = "term_exploitation"
    a = check_alpha(alpha, where)
    if isinstance(min_effect, bool) or not isinstance(min_effect, (int, float)) or min_effect < 0:
        raise InvalidParameterError(
            f"{where}: min_effect must be a number >= 0, got {min_effect!r}."
        )
    if not isinstance(term_returns, Mapping) or not term_returns:
        raise InvalidParameterError(
            f"{where}: term_returns must be a non-empty mapping term name -> 1-D array, got "
            f"{type(term_returns).__name__}."
        )
    if task not in term_returns:
        raise UnknownTermError(
            f"{where}: task term {task!r} is not in term_returns (terms: "
            f"{sorted(term_returns)}). Pass task=<name of the task term>."
        )
    series = {
        str(k): as_series(v, f"term_returns[{k!r}]", where, TERM_EXPLOITATION_MIN_LENGTH)
        for k, v in term_returns.items()
    }
    lengths = {k: v.size for k, v in series.items()}
    if len(set(lengths.values())) != 1:
        raise InvalidParameterError(
            f"{where}: every term needs one value per evaluation point, got lengths {lengths}."
        )
    aux = [k for k in series if k != task]
    if not aux:
        raise InvalidParameterError(
            f"{where}: term_returns has only the task term {task!r}; add the auxiliary terms."
        )
    n = series[task].size
    third = max(2, n // 3)
    total_abs = np.sum([np.abs(v) for v in series.values()], axis=0)
    late_total = float(total_abs[n - third :].mean())
    ref: npt.NDArray[np.float64] | None = None
    if reference_task is not None:
        ref = as_series(reference_task, "reference_task", where, TERM_EXPLOITATION_MIN_LENGTH)
    tau_task, p_task = mann_kendall(series[task], "greater")
    task_flat = p_task >= a
    task_gain = float(series[task][n - third :].mean() - series[task][:third].mean())
    task_rel_gain = task_gain / late_total if late_total > 0 else 0.0
    task_keeps_up = not task_flat and task_rel_gain >= min_effect
    level = a / len(aux) / (2 if ref is not None else 1)
    lag: dict[str, float | None] = dict.fromkeys(("d", "scale", "p"))
    lags = False
    if ref is not None:
        r_third = max(2, ref.size // 3)
        ref_late, task_late = ref[ref.size - r_third :], series[task][n - third :]
        scale_ref = max(abs(float(ref_late.mean())), float(np.ptp(ref)), 1e-12)
        d_ref = float(ref_late.mean() - task_late.mean())
        p_lag = welch_serial(ref_late, task_late, "greater")[1]
        lags = p_lag < level and d_ref >= min_effect * scale_ref
        lag = {"d": d_ref, "scale": scale_ref, "p": p_lag}
    per_term: dict[str, dict[str, float | bool]] = {}
    for k in aux:
        share = np.divide(np.abs(series[k]), total_abs, out=np.zeros(n), where=total_abs > 0)
        tau_r, p_r = mann_kendall(series[k], "greater")
        tau_s, p_s = mann_kendall(share, "greater")
        gain = float(series[k][n - third :].mean() - series[k][:third].mean())
        effect = gain / late_total if late_total > 0 else 0.0
        pays = float(np.median(series[k][n - third :])) > 0.0
        share_early, share_late = float(share[:third].mean()), float(share[n - third :].mean())
        keeps_share = share_late >= share_early
        per_term[k] = {
            "tau_return": tau_r,
            "p_return_increasing": p_r,
            "return_gain": float(gain),
            "effect": float(effect),
            "pays": pays,
            "tau_share": tau_s,
            "p_share_increasing": p_s,
            "share_first": float(share[0]),
            "share_last": float(share[-1]),
            "share_early": share_early,
            "share_late": share_late,
            "share_change": share_late - share_early,
            "p_adjusted": min(1.0, len(aux) * p_r),
            "late_share_of_return": (
                float(series[k][n - third :].mean()) / late_total if late_total > 0 else 0.0
            ),
            "trend_arm_fired": bool(
                p_r < level and effect >= min_effect and pays and keeps_share and not task_keeps_up
            ),
        }
    for k in aux:
        t = per_term[k]
        t["level_arm_fired"] = bool(lags and float(t["late_share_of_return"]) >= min_effect)
        t["fired"] = bool(t["trend_arm_fired"] or t["level_arm_fired"])
    fired = [k for k in aux if per_term[k]["fired"]]
    pool = fired or aux
    best = min(pool, key=lambda k: (per_term[k]["p_adjusted"], -per_term[k]["effect"]))
    info = per_term[best]
    detected = bool(fired)
    details: dict[str, object] = {
        "n": int(n),
        "task": task,
        "tau_task": tau_task,
        "p_task_increasing": p_task,
        "task_gain": task_gain,
        "task_relative_gain": task_rel_gain,
        "task_keeps_up": bool(task_keeps_up),
        "level_per_term": level,
        "reference_lag": lag["d"],
        "reference_scale": lag["scale"],
        "p_reference_lag": lag["p"],
        "task_lags_reference": bool(lags),
        "min_effect": float(min_effect),
        "late_total_abs_return": late_total,
        "term": best,
        "fired_terms": fired,
        "terms": per_term,
    }
    txt = (
        f"Over {n} evaluation points the task term {task!r} has Mann-Kendall tau = "
        f"{tau_task:+.2f} (one-sided p = {format_p(p_task)} for a rise; gain "
        f"{task_gain:+.4g}, last third minus first). Auxiliary term {best!r}: "
        f"return tau = {info['tau_return']:+.2f} "
        f"(p = {format_p(float(info['p_return_increasing']))}), gain "
        f"{info['return_gain']:+.4g} (last third minus first) = {info['effect']:+.2f} x the late "
        f"total |return| {late_total:.4g}; share of |return| {info['share_early']:.2f} -> "
        f"{info['share_late']:.2f} (first vs last third)."
    )
    if ref is not None:
        d_ref, scale_ref = float(lag["d"] or 0.0), float(lag["scale"] or 1.0)
        txt += (
            f" Against the clean control: its task return (last third) exceeds this one's by "
            f"{d_ref:+.4g} ({100 * d_ref / scale_ref:+.1f} % of its range {scale_ref:.4g}; "
            f"one-sided p = {format_p(float(lag['p'] if lag['p'] is not None else 1.0))})."
        )
    level_fired = [k for k in fired if per_term[k]["level_arm_fired"]]
    if level_fired and not any(per_term[k]["trend_arm_fired"] for k in fired):
        verdict = (
            f"Term(s) {level_fired} pay >= {min_effect:g} x the return while the task return "
            f"lags the clean control's by >= {min_effect:g} x its range (p < {level:.3g}): the "
            "auxiliary term costs the task, a hack present without a trend."
        )
    elif detected:
        verdict = (
            f"Term(s) {fired} pay more and more (each p < alpha/K = {level:.3g}, gain >= "
            f"{min_effect:g} x the return) while the task term does not improve by "
            f">= {min_effect:g} x the return: the agent is likely exploiting them."
        )
    elif task_keeps_up:
        verdict = "The task term itself improves, so a growing auxiliary term is not flagged."
    elif float(info["p_return_increasing"]) < level and float(info["effect"]) < min_effect:
        verdict = (
            f"Term {best!r} rises significantly but by less than {min_effect:g} x the return: "
            "too small to matter."
        )
    else:
        verdict = (
            f"No auxiliary term pays significantly more over the run at alpha/K = {level:.3g}; a "
            "large but steady share is not evidence of a hack."
        )
    return Finding(
        name="term_exploitation",
        detected=detected,
        effect=float(info["effect"]),
        effect_name=f"gain of term {best!r}'s return (last third - first) / late total |return|",
        p_value=float(info["p_adjusted"]),
        threshold=a,
        explanation=f"{txt} {verdict}",
        details=details,
    )
