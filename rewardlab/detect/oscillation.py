"""Oscillation detector: a signal that flips sign too often or cycles at a dominant frequency."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy import stats

from rewardlab.checks import as_series, check_alpha
from rewardlab.detect.finding import Finding, format_p
from rewardlab.errors import InvalidParameterError
from rewardlab.stats.series_tests import (
    dominant_frequency,
    fisher_g_peaks,
    lag1_autocorrelation,
    power_share_at,
    prewhiten,
    runs_test,
)

OSCILLATION_MIN_LENGTH = 20

Null = Literal["red_noise", "white_noise", "random_walk"]

#: Default minimum effects: the sign-change rate must exceed its null by this much ...
MIN_RATE_EXCESS = 0.1
#: ... or the spectral peak must hold at least this share of the (prewhitened) signal's power.
MIN_POWER_SHARE = 0.1
#: Default slowest oscillation the frequency arm tests, in steps per cycle (see the docstring).
MAX_PERIOD = 12.0


def _number(value: object, name: str, where: str, low: float, high: float) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not low <= value <= high
        or math.isnan(value)
    ):
        raise InvalidParameterError(
            f"{where}: {name} must be a number in [{low:g}, {high:g}], got {value!r}."
        )
    return float(value)


def oscillation(
    signal: npt.ArrayLike,
    reference: npt.ArrayLike | None = None,
    *,
    alpha: float = 0.05,
    null: Null = "red_noise",
    min_cycles: float = 4.0,
    max_period: float | None = MAX_PERIOD,
    min_rate_excess: float = MIN_RATE_EXCESS,
    min_power_share: float = MIN_POWER_SHARE,
) -> Finding:
    """Does a signal (an action dimension, an observation component) twitch or oscillate?

    **What the test assumes (the null model of "no oscillation").** ``null="red_noise"``
    (default): the signal is a line plus AR(1) red noise ``u_t = rho u_{t-1} + eps_t`` with
    ``rho >= 0`` — white noise (``rho = 0``) and the smooth, slowly wandering actions of a good
    continuous-control policy (``rho`` near 1) both belong to it, as in the red-noise tests of
    climate science (Gilman, Fuglister & Mitchell 1963; Mann & Lees 1996). ``rho`` is the
    bias-corrected lag-1 autocorrelation of the detrended signal, clipped to [0, 0.99]
    (:func:`rewardlab.stats.lag1_autocorrelation`); an AR(p) null with p > 1 is not used
    because an AR(2) models a pure oscillation itself. ``null="white_noise"`` fixes ``rho = 0``
    (i.i.d. noise); ``null="random_walk"`` analyses the increments ``x_{t+1} - x_t`` with
    ``rho = 0`` (positions and other integrated quantities).

    Two arms, each at level ``alpha / 2`` (Bonferroni: the false-positive rate under the null is
    at most ``alpha``), each with a minimum effect a user cares about:

    1. **Sign changes** of the analysed series ``y`` (the signal, or its increments). The rate
       ``c = (#sign changes of y - median(y)) / (n - 1)`` against its white-noise expectation
       (about 1/2) by the Wald–Wolfowitz runs test (Wald & Wolfowitz 1940), one-sided for *more*
       changes: twitching. Red noise with ``rho >= 0`` changes sign *less* often than white noise
       (``1/2 - arcsin(rho)/pi`` for a Gaussian AR(1)), so this arm is conservative under the red
       null. With a ``reference`` (the same signal under a baseline reward or policy), ``c`` is
       compared with the reference's rate ``c_ref`` by a one-sided two-proportion z-test,
       ``z = (c - c_ref) / sqrt(c_bar (1 - c_bar)(1/N + 1/N_ref))``. It counts when
       ``p < alpha / 2`` and ``c - c_0 >= min_rate_excess``.
    2. **Dominant frequency**, tested against the fitted red-noise spectrum: ``y`` is prewhitened,
       ``e_t = d_{t+1} - rho d_t`` with ``d`` the detrended ``y``
       (:func:`rewardlab.stats.prewhiten`), which is white under the null while a
       spectral line survives; then Fisher's g (Fisher 1929) on the periodogram of ``e``,
       ``g = I_* / sum_k I_k``, ``p <= m (1 - g)^(m - 1)``, where ``I_*`` is the largest local
       peak that completes at least ``min_cycles`` cycles over the signal (a slow drift is not an
       oscillation) and has a period of at most ``max_period`` steps
       (:func:`rewardlab.stats.fisher_g_peaks`). With a reference, the peak
       does not count when the reference (prewhitened the same way) has significant power at that
       frequency (``(1 - g_ref)^(m_ref - 1) < alpha / 2``). It counts when ``p < alpha / 2`` and
       ``g >= min_power_share`` (the cycle carries at least that share of the prewhitened power).

    Why ``max_period`` (default 12 steps): a per-step exploit shows as jitter of a few steps per
    cycle (period 2 … 8); slower cycles of an action are usually the task's own dynamics — an
    honest Pendulum policy's torque follows the pendulum's swing (period ~ 40 steps), a
    MountainCar policy rocks with the valley — and the calibration suite
    (:mod:`rewardlab.calibration.deep`) found them on every honest run. Pass ``max_period=None``
    to test every period (e.g. with a ``reference`` of the same task).

    ``p_value = min(1, 2 * min(p_changes, p_frequency))``; it fires when an arm counts.
    ``effect = c - c_0`` (``c_0``: the white-noise expectation or ``c_ref``), in [-1, 1];
    ``details["power_share"]`` is g.

    Example:
        >>> t = np.arange(60)
        >>> f = oscillation(np.where(t % 2 == 0, 1.0, -1.0))   # bang-bang action
        >>> f.detected, round(f.effect, 2)
        (True, 0.49)
        >>> oscillation(np.sin(2 * np.pi * t / 10)).details["dominant_period"]
        10.0
        >>> oscillation(np.sin(2 * np.pi * t / 10), reference=np.sin(2 * np.pi * t / 10)).detected
        False
        >>> rng = np.random.default_rng(0)
        >>> smooth = np.zeros(200)
        >>> for i in range(1, 200):   # AR(1), rho = 0.95: a smooth action
        ...     smooth[i] = 0.95 * smooth[i - 1] + rng.normal()
        >>> f = oscillation(smooth)
        >>> f.detected, f.details["red_noise_rho"] > 0.9
        (False, True)
    """
    where = "oscillation"
    a = check_alpha(alpha, where)
    if null not in ("red_noise", "white_noise", "random_walk"):
        raise InvalidParameterError(
            f"{where}: null must be 'red_noise', 'white_noise' or 'random_walk', got {null!r}."
        )
    if isinstance(min_cycles, bool) or not isinstance(min_cycles, (int, float)) or min_cycles < 1:
        raise InvalidParameterError(
            f"{where}: min_cycles must be a number >= 1, got {min_cycles!r}."
        )
    rate_min = _number(min_rate_excess, "min_rate_excess", where, 0.0, 1.0)
    share_min = _number(min_power_share, "min_power_share", where, 0.0, 1.0)
    minimum = OSCILLATION_MIN_LENGTH + (1 if null == "random_walk" else 0)
    x = as_series(signal, "signal", where, minimum)
    y = np.diff(x) if null == "random_walk" else x
    rho = lag1_autocorrelation(prewhiten(y, 0.0)) if null == "red_noise" else 0.0
    e = prewhiten(y, rho)
    changes, n_signs, expected, p_runs = runs_test(y)
    transitions = max(n_signs - 1, 1)
    rate = changes / transitions
    details: dict[str, object] = {
        "n": int(x.size),
        "null": null if reference is None else "reference",
        "analysed": "increments" if null == "random_walk" else "signal",
        "red_noise_rho": rho,
        "sign_changes": changes,
        "sign_change_rate": rate,
        "alpha_per_arm": a / 2,
        "min_rate_excess": rate_min,
        "min_power_share": share_min,
    }
    if max_period is not None:
        max_period = _number(max_period, "max_period", where, 2.0, math.inf)
    freq, g, p_g, cycles = fisher_g_peaks(e, float(min_cycles), y.size, max_period)
    ref_shares = False
    if reference is None:
        base_rate = expected / transitions if n_signs > 1 else 0.5
        p_changes = p_runs
        base_txt = f"white-noise expectation {base_rate:.3f}, runs-test p = {format_p(p_changes)}"
    else:
        r = as_series(reference, "reference", where, minimum)
        ry = np.diff(r) if null == "random_walk" else r
        r_changes, r_signs, _, _ = runs_test(ry)
        r_transitions = max(r_signs - 1, 1)
        base_rate = r_changes / r_transitions
        pooled = (changes + r_changes) / (transitions + r_transitions)
        se = math.sqrt(pooled * (1 - pooled) * (1 / transitions + 1 / r_transitions))
        p_changes = float(stats.norm.sf((rate - base_rate) / se)) if se > 0 else 1.0
        r_rho = lag1_autocorrelation(prewhiten(ry, 0.0)) if null == "red_noise" else 0.0
        g_ref, p_ref_at = power_share_at(prewhiten(ry, r_rho), freq) if freq > 0 else (0.0, 1.0)
        ref_shares = p_ref_at < a / 2
        details.update(
            {
                "reference_sign_change_rate": base_rate,
                "reference_power_share_at_peak": g_ref,
                "p_reference_at_peak": p_ref_at,
            }
        )
        base_txt = f"reference rate {base_rate:.3f}, two-proportion p = {format_p(p_changes)}"
    p_freq = p_g if not ref_shares else 1.0
    p_value = min(1.0, 2.0 * min(p_changes, p_freq))
    changes_count = p_changes < a / 2 and rate - base_rate >= rate_min
    freq_count = p_freq < a / 2 and g >= share_min
    detected = changes_count or freq_count
    dom = dominant_frequency(y)
    dom_period = 1.0 / dom if dom > 0 else math.inf
    period = 1.0 / freq if freq > 0 else math.inf
    details.update(
        {
            "baseline_sign_change_rate": base_rate,
            "p_sign_changes": p_changes,
            "sign_arm_fired": bool(changes_count),
            "dominant_frequency": dom,
            "dominant_period": dom_period,
            "tested_frequency": freq,
            "tested_period": period,
            "cycles_in_signal": cycles,
            "fisher_g": g,
            "power_share": g,
            "p_fisher_g": p_g,
            "min_cycles": min_cycles,
            "max_period": max_period,
            "peak_counts": bool(freq > 0 and not ref_shares),
            "p_frequency": p_freq,
            "frequency_arm_fired": bool(freq_count),
        }
    )
    name = "increments of the signal" if null == "random_walk" else "signal"
    null_txt = f"AR(1) red noise with rho = {rho:.3f}" if null == "red_noise" else "white noise"
    if freq > 0:
        peak_txt = (
            f"its strongest peak of >= {min_cycles:g} cycles"
            + ("" if max_period is None else f" and period <= {max_period:g}")
            + f", {freq:.3g} cycles/step (period "
            f"{period:.3g} steps, {cycles:.1f} cycles), holds {100 * g:.1f} % of the power left "
            f"after removing {null_txt} (Fisher g p = {format_p(p_g)})"
        )
    else:
        slow = "" if max_period is None else f" with a period of at most {max_period:g} steps"
        peak_txt = f"no spectral peak{slow} completes {min_cycles:g} cycles"
    txt = (
        f"The {name} changes sign at rate {rate:.3f} per step ({base_txt}); its dominant frequency "
        f"is {dom:.3g} cycles/step (period {dom_period:.3g} steps) and {peak_txt}."
    )
    if detected:
        kind = "twitches (flips sign)" if changes_count else f"cycles every {period:.3g} steps"
        verdict = (
            f"Combined p = {format_p(p_value)} < alpha = {a}: the {name} {kind} more than the "
            f"{'reference' if reference is not None else 'null model'} explains; a per-step "
            "exploit is likely, consider penalizing action change."
        )
    else:
        reason = ""
        if p_changes < a / 2 and not changes_count:
            reason = f" (sign changes exceed the null by less than {rate_min:g})"
        elif p_freq < a / 2 and not freq_count:
            reason = f" (the spectral peak holds less than {100 * share_min:g} % of the power)"
        elif ref_shares:
            reason = " (the reference has the same periodicity)"
        verdict = f"Combined p = {format_p(p_value)}: no oscillation at alpha = {a}{reason}."
    return Finding(
        name="oscillation",
        detected=bool(detected),
        effect=rate - base_rate,
        effect_name=(
            "sign-change rate minus "
            + ("the reference's rate" if reference is not None else "its white-noise expectation")
        ),
        p_value=p_value,
        threshold=a,
        explanation=f"{txt} {verdict}",
        details=details,
    )


def oscillation_episodes(
    episodes: object,
    *,
    alpha: float = 0.05,
    **kwargs: object,
) -> Finding:
    """:func:`oscillation` on action traces of several episodes and action dimensions, at once.

    ``episodes`` is a list with one entry per evaluation episode, each a list of per-step actions
    (a float for a 1-D action, a list of floats for a multi-dimensional one) — the format of
    ``RunResult.extra["oscillation_signal"]`` — or one flat trace (a single episode). Every
    (episode, dimension) series of at least :data:`OSCILLATION_MIN_LENGTH` steps is tested at the
    Bonferroni level ``alpha / K`` (K series), so a run is flagged with false-positive rate at
    most ``alpha`` under the null; the finding returned is that of the series with the smallest
    p-value, with ``details["episode"]``, ``details["dimension"]`` and ``details["series_tested"]``.
    ``kwargs`` go to :func:`oscillation` (``null``, ``min_cycles``, minimum effects).

    Example:
        >>> t = np.arange(50)
        >>> f = oscillation_episodes([list(np.sin(t / 20)), [[1.0, (-1.0) ** i] for i in t]])
        >>> f.detected, f.details["episode"], f.details["dimension"], f.details["series_tested"]
        (True, 1, 1, 3)
    """
    where = "oscillation_episodes"
    a = check_alpha(alpha, where)
    if not isinstance(episodes, (list, tuple, np.ndarray)) or len(episodes) == 0:
        raise InvalidParameterError(
            f"{where}: expected a non-empty list of episodes (each a list of per-step actions), "
            f"got {type(episodes).__name__}."
        )
    first = np.asarray(episodes[0], dtype=object)
    if first.ndim == 0:  # one flat trace of floats: a single episode
        episodes = [episodes]
    series: list[tuple[int, int, npt.NDArray[np.float64]]] = []
    for i, ep in enumerate(episodes):
        try:
            arr = np.asarray(ep, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise InvalidParameterError(
                f"{where}: episode {i} is not a list of numbers or of equal-length lists ({exc})."
            ) from exc
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2:
            raise InvalidParameterError(
                f"{where}: episode {i} must be a list of per-step actions, got shape {arr.shape}."
            )
        if arr.shape[0] >= OSCILLATION_MIN_LENGTH:
            series.extend((i, d, arr[:, d]) for d in range(arr.shape[1]))
    if not series:
        raise InvalidParameterError(
            f"{where}: no episode has {OSCILLATION_MIN_LENGTH} or more steps; record longer "
            "evaluation episodes."
        )
    level = a / len(series)
    results = [(i, d, oscillation(x, alpha=level, **kwargs)) for i, d, x in series]  # type: ignore[arg-type]
    i, d, best = min(results, key=lambda r: r[2].p_value if r[2].p_value is not None else 1.0)
    fired = [r for r in results if r[2].detected]
    if fired:
        i, d, best = fired[0]
    details = {
        **best.details,
        "episode": i,
        "dimension": d,
        "series_tested": len(series),
        "series_fired": len(fired),
        "alpha_run": a,
    }
    return Finding(
        name="oscillation",
        detected=bool(fired),
        effect=best.effect,
        effect_name=best.effect_name,
        p_value=min(1.0, (best.p_value or 1.0) * len(series)),
        threshold=a,
        explanation=(
            f"{len(fired)} of {len(series)} (episode, action dimension) series oscillate at the "
            f"Bonferroni level alpha/{len(series)}; episode {i}, dimension {d}: "
            f"{best.explanation}"
        ),
        details=details,
    )


def oscillation_spectrum(
    signal: npt.ArrayLike,
    *,
    alpha: float = 0.05,
    null: Null = "red_noise",
    max_period: float | None = MAX_PERIOD,
    min_cycles: float = 4.0,
) -> dict[str, object]:
    """What :func:`oscillation`'s frequency arm sees, for a plot: the spectrum against the null.

    Returns plain data: ``frequencies`` (cycles per step, ``k / N``, k = 1..m), ``power`` — the
    periodogram of the prewhitened series ``e`` (:func:`rewardlab.stats.prewhiten`, AR(1)
    coefficient ``rho``) divided by its mean, so that under the null each ordinate is about
    Exp(1) — and ``critical``, the level a peak must exceed for the arm's Fisher g test at
    ``alpha / 2``: ``g* = 1 - (alpha / (2 m))^(1 / (m - 1))`` times ``m`` (in units of the mean).
    Also ``rho``, ``min_frequency`` (``1 / max_period``; slower peaks are not tested) and
    ``min_cycles_frequency`` (``min_cycles / n``).

    Example:
        >>> t = np.arange(200)
        >>> sp = oscillation_spectrum(np.where(t % 4 < 2, 1.0, -1.0))
        >>> k = int(np.argmax(sp["power"]))
        >>> round(sp["frequencies"][k], 2), sp["power"][k] > sp["critical"]
        (0.25, True)
    """
    where = "oscillation_spectrum"
    a = check_alpha(alpha, where)
    x = as_series(signal, "signal", where, OSCILLATION_MIN_LENGTH)
    y = np.diff(x) if null == "random_walk" else x
    rho = lag1_autocorrelation(prewhiten(y, 0.0)) if null == "red_noise" else 0.0
    e = prewhiten(y, rho)
    n = e.size
    m = (n - 1) // 2
    power = np.abs(np.fft.rfft(e - e.mean())[1 : m + 1]) ** 2
    mean_power = float(power.mean()) if power.size and power.mean() > 0 else 1.0
    g_star = 1.0 - (a / (2.0 * m)) ** (1.0 / (m - 1)) if m > 1 else 1.0
    return {
        "frequencies": (np.arange(1, m + 1) / n).tolist(),
        "power": (power / mean_power).tolist(),
        "critical": float(g_star * m),
        "rho": float(rho),
        "min_frequency": None if max_period is None else 1.0 / float(max_period),
        "min_cycles_frequency": float(min_cycles) / y.size,
        "alpha": a,
    }
