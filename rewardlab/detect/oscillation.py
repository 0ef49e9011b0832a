"""Oscillation detector: a signal that flips sign too often or cycles at a dominant frequency."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy import stats

from rewardlab.checks import as_series, check_alpha
from rewardlab.detect._stats import (
    dominant_frequency,
    fisher_g,
    fmt_p,
    power_share_at,
    runs_test,
)
from rewardlab.detect.finding import Finding
from rewardlab.errors import InvalidParameterError

OSCILLATION_MIN_LENGTH = 20

Null = Literal["white_noise", "random_walk"]


def oscillation(
    signal: npt.ArrayLike,
    reference: npt.ArrayLike | None = None,
    *,
    alpha: float = 0.05,
    null: Null = "white_noise",
    min_cycles: float = 4.0,
) -> Finding:
    """Does a signal (an action dimension, an observation component) twitch or oscillate?

    The analysed series ``y`` is the signal itself (``null="white_noise"``: the no-oscillation
    model is i.i.d. noise, right for actions) or its increments ``y_t = x_{t+1} - x_t``
    (``null="random_walk"``: the model is a random walk, right for positions and other integrated
    quantities, whose own sign-change rate is low and whose spectrum is red). Two arms, each at
    level ``alpha / 2`` (Bonferroni: the false-positive rate under the null is at most ``alpha``):

    1. **Sign changes.** The rate ``c = (#sign changes of y - median(y)) / (n - 1)`` is compared
       with its null expectation (about 1/2) by the Wald–Wolfowitz runs test (Wald & Wolfowitz
       1940), one-sided for *more* changes: twitching. With a ``reference`` (the same signal under a
       baseline reward or policy), ``c`` is compared with the reference's rate ``c_ref`` by a
       one-sided two-proportion z-test,
       ``z = (c - c_ref) / sqrt(c_bar (1 - c_bar)(1/N + 1/N_ref))``.
    2. **Dominant frequency.** The periodogram of the detrended ``y`` and Fisher's g test
       (Fisher 1929), ``g = max_k I_k / sum_k I_k``, ``p <= m (1 - g)^(m - 1)``. The peak counts
       only if it completes at least ``min_cycles`` cycles over the signal (slow drifts are not
       oscillations) and, with a reference, if the reference has no significant power at that
       frequency (``(1 - g_ref)^(m_ref - 1) >= alpha / 2``).

    ``p_value = min(1, 2 * min(p_changes, p_frequency))``; it fires when ``p_value < alpha``.
    ``effect = c - c_0`` with ``c_0`` the null expectation or ``c_ref``; in [-1, 1].

    Example:
        >>> t = np.arange(60)
        >>> f = oscillation(np.where(t % 2 == 0, 1.0, -1.0))   # bang-bang action
        >>> f.detected, round(f.effect, 2)
        (True, 0.49)
        >>> oscillation(np.sin(2 * np.pi * t / 10)).details["dominant_period"]
        10.0
        >>> oscillation(np.sin(2 * np.pi * t / 10), reference=np.sin(2 * np.pi * t / 10)).detected
        False
    """
    where = "oscillation"
    a = check_alpha(alpha, where)
    if null not in ("white_noise", "random_walk"):
        raise InvalidParameterError(
            f"{where}: null must be 'white_noise' or 'random_walk', got {null!r}."
        )
    if isinstance(min_cycles, bool) or not isinstance(min_cycles, (int, float)) or min_cycles < 1:
        raise InvalidParameterError(
            f"{where}: min_cycles must be a number >= 1, got {min_cycles!r}."
        )
    minimum = OSCILLATION_MIN_LENGTH + (1 if null == "random_walk" else 0)
    x = as_series(signal, "signal", where, minimum)
    y = np.diff(x) if null == "random_walk" else x
    changes, n_signs, expected, p_runs = runs_test(y)
    transitions = max(n_signs - 1, 1)
    rate = changes / transitions
    details: dict[str, object] = {
        "n": int(x.size),
        "null": null if reference is None else "reference",
        "analysed": "increments" if null == "random_walk" else "signal",
        "sign_changes": changes,
        "sign_change_rate": rate,
        "alpha_per_arm": a / 2,
    }
    freq, g, p_g = fisher_g(y)
    cycles = freq * y.size
    eligible = cycles >= min_cycles
    ref_shares = False
    if reference is None:
        base_rate = expected / transitions if n_signs > 1 else 0.5
        p_changes = p_runs
        base_txt = f"white-noise expectation {base_rate:.3f}, runs-test p = {fmt_p(p_changes)}"
    else:
        r = as_series(reference, "reference", where, minimum)
        ry = np.diff(r) if null == "random_walk" else r
        r_changes, r_signs, _, _ = runs_test(ry)
        r_transitions = max(r_signs - 1, 1)
        base_rate = r_changes / r_transitions
        pooled = (changes + r_changes) / (transitions + r_transitions)
        se = math.sqrt(pooled * (1 - pooled) * (1 / transitions + 1 / r_transitions))
        p_changes = float(stats.norm.sf((rate - base_rate) / se)) if se > 0 else 1.0
        g_ref, p_ref_at = power_share_at(ry, freq) if freq > 0 else (0.0, 1.0)
        ref_shares = p_ref_at < a / 2
        details.update(
            {
                "reference_sign_change_rate": base_rate,
                "reference_power_share_at_peak": g_ref,
                "p_reference_at_peak": p_ref_at,
            }
        )
        base_txt = f"reference rate {base_rate:.3f}, two-proportion p = {fmt_p(p_changes)}"
    p_freq = p_g if eligible and not ref_shares else 1.0
    p_value = min(1.0, 2.0 * min(p_changes, p_freq))
    detected = p_value < a
    dom = dominant_frequency(y)
    dom_period = 1.0 / dom if dom > 0 else math.inf
    period = 1.0 / freq if freq > 0 else math.inf
    details.update(
        {
            "baseline_sign_change_rate": base_rate,
            "p_sign_changes": p_changes,
            "dominant_frequency": dom,
            "dominant_period": dom_period,
            "tested_frequency": freq,
            "cycles_in_signal": cycles,
            "fisher_g": g,
            "p_fisher_g": p_g,
            "min_cycles": min_cycles,
            "peak_counts": bool(eligible and not ref_shares),
            "p_frequency": p_freq,
        }
    )
    name = "increments of the signal" if null == "random_walk" else "signal"
    peak = (
        "it"
        if dom == freq
        else f"the strongest peak below Nyquist, {freq:.3g} cycles/step (period {period:.3g}),"
    )
    txt = (
        f"The {name} changes sign at rate {rate:.3f} per step ({base_txt}); its dominant frequency "
        f"is {dom:.3g} cycles/step (period {dom_period:.3g} steps) and {peak} makes {cycles:.1f} "
        f"cycles holding {100 * g:.1f} % of the spectral power (Fisher g p = {fmt_p(p_g)})."
    )
    if detected:
        kind = (
            "twitches (flips sign)" if p_changes <= p_freq else f"cycles every {period:.3g} steps"
        )
        verdict = (
            f"Combined p = {fmt_p(p_value)} < alpha = {a}: the {name} {kind} more than the "
            f"{'reference' if reference is not None else 'null model'} explains; a per-step "
            "exploit is likely, consider penalizing action change."
        )
    else:
        reason = ""
        if not eligible and p_g < a / 2:
            reason = f" (the spectral peak makes fewer than {min_cycles:g} cycles: a drift)"
        elif ref_shares:
            reason = " (the reference has the same periodicity)"
        verdict = f"Combined p = {fmt_p(p_value)}: no oscillation at alpha = {a}{reason}."
    return Finding(
        name="oscillation",
        detected=detected,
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
