"""Tests on one series: trends (Mann–Kendall, Theil–Sen), sign changes (runs test) and spectra.

Small pure functions on 1-D float arrays, each stating its formula and reference; the detectors of
:mod:`rewardlab.detect` only combine them and explain. The spectral tests include the AR(1)
red-noise null of the oscillation detector (:func:`lag1_autocorrelation`, :func:`prewhiten`,
:func:`fisher_g_peaks`).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
import numpy.typing as npt
from scipy import stats

__all__ = [
    "THEIL_SEN_MAX_POINTS",
    "Alternative",
    "dominant_frequency",
    "fisher_g",
    "fisher_g_peaks",
    "lag1_autocorrelation",
    "mann_kendall",
    "mann_kendall_hamed_rao",
    "power_share_at",
    "prewhiten",
    "runs_test",
    "theil_sen",
    "welch_serial",
]

Alternative = Literal["greater", "less", "two-sided"]
FloatArray = npt.NDArray[np.float64]

#: Theil–Sen needs all n(n-1)/2 pairwise slopes; longer series are reduced to this many block means.
THEIL_SEN_MAX_POINTS = 2000


def mann_kendall(x: FloatArray, alternative: Alternative = "greater") -> tuple[float, float]:
    """Mann–Kendall trend test: Kendall's tau between time ``t = 0..n-1`` and ``x``.

    ``S = sum_{i<j} sign(x_j - x_i)``; ``tau_b = S / sqrt((n0 - n1)(n0 - n2))`` with tie
    corrections, and under H0 (no trend, serially independent) ``S`` is approximately normal with
    ``Var S = [n(n-1)(2n+5) - sum_t t(t-1)(2t+5)] / 18`` (exact permutation distribution for small
    n without ties). Computed by :func:`scipy.stats.kendalltau`. A constant series has no trend:
    ``tau = 0, p = 1``. References: Mann (1945), Kendall (1975).

    Example:
        >>> tau, p = mann_kendall(np.arange(10.0))
        >>> round(tau, 3), p < 1e-5
        (1.0, True)
    """
    if np.ptp(x) == 0.0:
        return 0.0, 1.0
    res = stats.kendalltau(np.arange(x.size), x, alternative=alternative)
    tau, p = float(res.statistic), float(res.pvalue)
    if math.isnan(tau) or math.isnan(p):
        return 0.0, 1.0
    return tau, p


def mann_kendall_hamed_rao(
    x: FloatArray, alternative: Alternative = "greater", rho: float | None = None
) -> tuple[float, float, float]:
    """Mann–Kendall trend test with the Hamed–Rao variance correction for autocorrelation.

    ``S = sum_{i<j} sign(x_j - x_i)`` and ``Var0 S = [n(n-1)(2n+5) - sum_t t(t-1)(2t+5)] / 18``
    (ties ``t``) as in :func:`mann_kendall`; serial correlation inflates the variance of ``S``, so
    ``Var* S = Var0 S * c`` with
    ``c = 1 + 2 / (n(n-1)(n-2)) * sum_k (n-k)(n-k-1)(n-k-2) rho_k``, where ``rho_k`` is the lag-k
    autocorrelation of the ranks of the series detrended by its Theil–Sen slope. Hamed & Rao keep
    only the individually significant sample lags; on the short windows of a learning curve those
    are rarely significant, so ``rho_k = rho^k`` of a fitted AR(1) instead, with ``rho`` the
    lag-1 rank autocorrelation, bias-corrected by ``(1 + 4 rho) / n`` and clipped to [0, 0.99]
    (so ``c >= 1``: never made anti-conservative). A ``rho`` given (e.g. estimated on a longer
    stretch of the same process) is used instead of the estimate from ``x``.
    ``z = (S - sign S) / sqrt(Var* S)`` (continuity-corrected) gives the normal p-value for
    ``alternative``. Returns ``(tau_b, p, c)``. Series longer than
    :data:`THEIL_SEN_MAX_POINTS` are reduced to block means first. Reference: Hamed & Rao (1998),
    "A modified Mann-Kendall trend test for autocorrelated data", J. Hydrology 204.

    Example:
        >>> tau, p, c = mann_kendall_hamed_rao(np.arange(10.0))
        >>> round(tau, 3), p < 1e-4, c
        (1.0, True, 1.0)
    """
    if x.size > THEIL_SEN_MAX_POINTS:
        x = np.array([b.mean() for b in np.array_split(x, THEIL_SEN_MAX_POINTS)])
    n = x.size
    if n < 3 or np.ptp(x) == 0.0:
        return 0.0, 1.0, 1.0
    tau, _ = mann_kendall(x, "two-sided")
    diff = x[None, :] - x[:, None]
    s = float(np.sign(diff[np.triu_indices(n, 1)]).sum())
    _, counts = np.unique(x, return_counts=True)
    ties = float(np.sum(counts * (counts - 1) * (2 * counts + 5)))
    var0 = (n * (n - 1) * (2 * n + 5) - ties) / 18.0
    t = np.arange(n, dtype=np.float64)
    slope = theil_sen(x)[0]
    ranks = stats.rankdata(x - slope * t)
    r = ranks - ranks.mean()
    denom = float(r @ r)
    c = 1.0
    if denom > 0:
        if rho is None:
            r1 = float(r[:-1] @ r[1:]) / denom
            rho = min(0.99, max(0.0, r1 + (1.0 + 4.0 * r1) / n))  # bias-corrected, red only
        k = np.arange(1, n)
        w = (n - k) * (n - k - 1.0) * (n - k - 2.0)
        c = 1.0 + 2.0 / (n * (n - 1.0) * (n - 2.0)) * float(np.sum(w * rho**k))
    var = var0 * c
    if var <= 0:
        return tau, 1.0, c
    z = (s - math.copysign(1.0, s)) / math.sqrt(var) if s != 0 else 0.0
    if alternative == "greater":
        p = float(stats.norm.sf(z))
    elif alternative == "less":
        p = float(stats.norm.cdf(z))
    else:
        p = float(2.0 * stats.norm.sf(abs(z)))
    return tau, min(1.0, p), c


def welch_serial(
    x: FloatArray, y: FloatArray, alternative: Alternative = "two-sided"
) -> tuple[float, float, float, float]:
    """Welch's t-test of ``mean(x) - mean(y)`` for two serially correlated series.

    Each sample is treated as an AR(1) process: its variance of the mean is ``s^2 / n_e`` with the
    **effective sample size** ``n_e = n (1 - rho) / (1 + rho)`` (Zwiers & von Storch 1995, "Taking
    serial correlation into account in tests of the mean", J. Climate 8; Bretherton et al. 1999),
    ``rho`` the bias-corrected lag-1 autocorrelation of that sample around its mean
    (:func:`lag1_autocorrelation`, clipped to [0, 0.99], so ``n_e <= n``; a trend inside a sample
    counts as serial correlation, which keeps the test conservative: removing a line first
    underestimates ``rho`` on short AR(1) windows and fires on 20 % of 12-point pairs with
    ``rho = 0.8``), and ``n_e`` floored at 2. Then
    ``t = (mean(x) - mean(y)) / sqrt(s_x^2 / n_ex + s_y^2 / n_ey)`` with the Welch–Satterthwaite
    degrees of freedom ``(v_x + v_y)^2 / (v_x^2 / (n_ex - 1) + v_y^2 / (n_ey - 1))``,
    ``v = s^2 / n_e``; ``alternative`` as in :func:`scipy.stats.ttest_ind` (``"greater"``:
    ``mean(x) > mean(y)``). Two constant samples give ``p = 1`` when equal, ``p = 0`` otherwise.
    Returns ``(t, p, n_ex, n_ey)``.

    Example:
        >>> rng = np.random.default_rng(0)
        >>> x = np.cumsum(rng.normal(size=30)) * 0.1 + 1.0   # slowly wandering: red noise
        >>> t, p, nx, ny = welch_serial(x, x[::-1] + 5.0)
        >>> p < 0.01, nx < 30
        (True, True)
    """
    if x.size < 2 or y.size < 2:
        return 0.0, 1.0, float(x.size), float(y.size)
    ne = []
    for s in (x, y):
        rho = lag1_autocorrelation(s)
        ne.append(max(2.0, s.size * (1.0 - rho) / (1.0 + rho)))
    nx, ny = ne
    vx, vy = float(np.var(x, ddof=1)) / nx, float(np.var(y, ddof=1)) / ny
    diff = float(x.mean() - y.mean())
    if vx + vy <= 0.0:
        if diff == 0.0:
            return 0.0, 1.0, nx, ny
        t = math.copysign(math.inf, diff)
        p_one = 0.0
        if alternative == "two-sided":
            return t, 0.0, nx, ny
        return t, (p_one if (diff > 0) == (alternative == "greater") else 1.0), nx, ny
    t = diff / math.sqrt(vx + vy)
    dof = (vx + vy) ** 2 / (vx**2 / (nx - 1.0) + vy**2 / (ny - 1.0))
    if alternative == "greater":
        p = float(stats.t.sf(t, dof))
    elif alternative == "less":
        p = float(stats.t.cdf(t, dof))
    else:
        p = float(2.0 * stats.t.sf(abs(t), dof))
    return t, min(1.0, p), nx, ny


def theil_sen(x: FloatArray, confidence: float = 0.95) -> tuple[float, float, float]:
    """Theil–Sen slope of ``x`` against ``t = 0..n-1``: the median of ``(x_j - x_i)/(j - i)``, i<j.

    Returns ``(slope, low, high)`` with the distribution-free confidence interval of Sen (1968),
    via :func:`scipy.stats.theilslopes`. Series longer than :data:`THEIL_SEN_MAX_POINTS` are first
    reduced to that many equal block means (placed at the block centres), because the estimator
    needs every pairwise slope. References: Theil (1950), Sen (1968).

    Example:
        >>> theil_sen(np.array([0.0, 2.0, 4.0, 6.0]))[0]
        2.0
    """
    t = np.arange(x.size, dtype=np.float64)
    y = x
    if x.size > THEIL_SEN_MAX_POINTS:
        blocks = np.array_split(np.arange(x.size), THEIL_SEN_MAX_POINTS)
        t = np.array([b.mean() for b in blocks])
        y = np.array([x[b].mean() for b in blocks])
    res = stats.theilslopes(y, t, alpha=confidence)
    return float(res.slope), float(res.low_slope), float(res.high_slope)


def runs_test(x: FloatArray) -> tuple[int, int, float, float]:
    """Wald–Wolfowitz runs test for too many sign changes of ``x - median(x)``.

    Values equal to the median are assigned to the smaller of the two sides (above if fewer values
    lie strictly above the median than strictly below, else below), so that a signal taking few
    distinct values is still split in two: a bang-bang action alternating between −1 and +1 with
    a few more +1s has the median +1, and dropping the ties would leave one side empty and hide a
    perfect period-2 oscillation. For continuous data at most one value (n odd) ties.
    With ``n1`` signs above and ``n2`` below, ``n = n1+n2``
    and ``R`` runs, under H0 (exchangeable, e.g. white noise) ``E R = 1 + 2 n1 n2 / n`` and
    ``Var R = 2 n1 n2 (2 n1 n2 - n) / (n^2 (n - 1))``; the one-sided p-value for *more* runs than
    chance is ``1 - Phi((R - 0.5 - E R) / sqrt(Var R))`` (continuity-corrected). Returns
    ``(sign_changes, n_signs, expected_changes, p_value)`` where ``sign_changes = R - 1``.
    Reference: Wald & Wolfowitz (1940).

    Example:
        >>> changes, n, expected, p = runs_test(np.array([1.0, -1.0] * 20))
        >>> changes, n, p < 1e-6
        (39, 40, True)
        >>> changes, n, expected, p = runs_test(np.array([1.0] * 4 + [-1.0, 1.0] * 48))
        >>> changes, n, p < 1e-6   # median +1: the +1s are counted as the side above
        (96, 100, True)
    """
    centred = x - np.median(x)
    above, below = int((centred > 0.0).sum()), int((centred < 0.0).sum())
    signs = np.where(
        centred > 0.0, 1.0, np.where(centred < 0.0, -1.0, 1.0 if above < below else -1.0)
    )
    n = int(signs.size)
    n1 = int((signs > 0).sum())
    n2 = n - n1
    changes = int((signs[1:] != signs[:-1]).sum()) if n > 1 else 0
    if n1 == 0 or n2 == 0 or n < 3:
        return changes, n, 0.0, 1.0
    mean_runs = 1.0 + 2.0 * n1 * n2 / n
    var_runs = 2.0 * n1 * n2 * (2.0 * n1 * n2 - n) / (n * n * (n - 1.0))
    if var_runs <= 0.0:
        return changes, n, mean_runs - 1.0, 1.0
    z = (changes + 1 - 0.5 - mean_runs) / math.sqrt(var_runs)
    return changes, n, mean_runs - 1.0, float(stats.norm.sf(z))


def _periodogram(x: FloatArray, nyquist: bool = False) -> tuple[FloatArray, FloatArray]:
    """Fourier frequencies ``k / n`` and the periodogram of the linearly detrended ``x``.

    ``k = 1..floor((n-1)/2)``; with ``nyquist=True`` and n even, ``k = n/2`` is included too.
    """
    n = x.size
    m = n // 2 if nyquist else (n - 1) // 2
    t = np.arange(n, dtype=np.float64)
    slope, intercept = np.polyfit(t, x, 1)
    resid = x - (slope * t + intercept)
    power = np.abs(np.fft.rfft(resid)[1 : m + 1]) ** 2
    return np.arange(1, m + 1) / n, power


def dominant_frequency(x: FloatArray) -> float:
    """The Fourier frequency (cycles per step, Nyquist included) with the most periodogram power.

    Example:
        >>> dominant_frequency(np.array([1.0, -1.0] * 10))
        0.5
    """
    freqs, power = _periodogram(x, nyquist=True)
    if power.size == 0 or float(power.max()) <= 1e-300 * x.size:
        return 0.0
    return float(freqs[int(np.argmax(power))])


def fisher_g(x: FloatArray) -> tuple[float, float, float]:
    """Dominant frequency of ``x`` and Fisher's g test for a hidden periodicity.

    ``x`` is linearly detrended, ``I_k = |sum_t x_t e^{-2 pi i k t / n}|^2`` for the Fourier
    frequencies ``f_k = k / n``, ``k = 1..m``, ``m = floor((n - 1) / 2)`` (zero and Nyquist
    excluded), and ``g = max_k I_k / sum_k I_k``. Under Gaussian white noise each ``I_k / sum I``
    is Beta(1, m - 1), so the Bonferroni bound ``p = min(1, m (1 - g)^(m - 1))`` is a valid,
    slightly conservative p-value (the first term of Fisher's exact series). Returns
    ``(frequency in cycles per step, g, p_value)``. The Nyquist frequency is left out because its
    ordinate is chi-square with 1, not 2, degrees of freedom. Reference: Fisher (1929).

    Example:
        >>> f, g, p = fisher_g(np.cos(2 * np.pi * 0.25 * np.arange(64)))
        >>> f, p < 1e-6
        (0.25, True)
    """
    freqs, power = _periodogram(x)
    m = power.size
    total = float(power.sum())
    if m < 2 or total <= 1e-300 * x.size:
        return 0.0, 0.0, 1.0
    k = int(np.argmax(power))
    g = float(power[k] / total)
    return float(freqs[k]), g, float(min(1.0, m * (1.0 - g) ** (m - 1)))


def power_share_at(x: FloatArray, frequency: float) -> tuple[float, float]:
    """Share of ``x``'s periodogram at the Fourier frequency nearest ``frequency``, and its p-value.

    For one frequency fixed in advance the share ``g_f = I_f / sum_k I_k`` is Beta(1, m - 1) under
    white noise, so ``p = (1 - g_f)^(m - 1)`` (Fisher 1929, one frequency, no max).

    Example:
        >>> g, p = power_share_at(np.cos(2 * np.pi * 0.25 * np.arange(64)), 0.25)
        >>> round(g, 3), p < 1e-6
        (1.0, True)
    """
    freqs, power = _periodogram(x)
    total = float(power.sum())
    if power.size < 2 or total <= 1e-300 * x.size:
        return 0.0, 1.0
    k = int(np.argmin(np.abs(freqs - frequency)))
    g = float(power[k] / total)
    return g, float((1.0 - g) ** (power.size - 1))


def lag1_autocorrelation(x: FloatArray) -> float:
    """Red-noise coefficient of ``x``: bias-corrected lag-1 autocorrelation, clipped to [0, 0.99].

    ``r = sum_t (x_t - xbar)(x_{t+1} - xbar) / sum_t (x_t - xbar)^2`` is biased low by about
    ``(1 + 4 r) / n`` for an AR(1) series with fitted intercept and trend (Marriott & Pope 1954;
    Kendall 1954), so ``rho = clip(r + (1 + 4 r) / n, 0, 0.99)``. Clipped at 0 because red noise
    has ``rho >= 0``: a negative lag-1 correlation is the signature of twitching, which the null
    must not absorb; clipped at 0.99 so that the prewhitening filter stays invertible.

    Example:
        >>> round(lag1_autocorrelation(np.array([1.0, -1.0] * 10)), 3)   # alternating: not red
        0.0
    """
    c = x - x.mean()
    denom = float(c @ c)
    if x.size < 3 or denom <= 1e-300 * x.size:
        return 0.0
    r = float(c[:-1] @ c[1:]) / denom
    return float(min(0.99, max(0.0, r + (1.0 + 4.0 * r) / x.size)))


def prewhiten(x: FloatArray, rho: float) -> FloatArray:
    """Residuals of the AR(1) red-noise model: ``e_t = d_{t+1} - rho d_t`` for the detrended ``d``.

    ``d`` is ``x`` minus its least-squares line. Under the null ``x_t = a + b t + u_t`` with
    ``u_t = rho u_{t-1} + eps_t`` (white ``eps``), ``e`` is white noise, and a periodic component
    of ``x`` survives the filter with gain ``|1 - rho e^{-2 pi i f}|`` (a smooth function of the
    frequency ``f``), so a spectral line stays a line. This is the time-domain form of dividing the
    periodogram by the fitted AR(1) spectrum ``S(f) = s^2 / |1 - rho e^{-2 pi i f}|^2`` (Gilman,
    Fuglister & Mitchell 1963; Mann & Lees 1996), without the leakage of a steep red spectrum.
    With ``rho = 0`` it returns ``d`` unchanged (length ``n``).

    Example:
        >>> prewhiten(np.array([0.0, 1.0, 2.0, 3.0]), 0.5)   # a line detrends to zero
        array([0., 0., 0.])
    """
    t = np.arange(x.size, dtype=np.float64)
    slope, intercept = np.polyfit(t, x, 1)
    d = x - (slope * t + intercept)
    if rho == 0.0:
        return d
    return np.asarray(d[1:] - rho * d[:-1], dtype=np.float64)


def fisher_g_peaks(
    x: FloatArray,
    min_cycles: float,
    n_cycles: int | None = None,
    max_period: float | None = None,
) -> tuple[float, float, float, float]:
    """Fisher's g for the strongest periodogram peak that makes at least ``min_cycles`` cycles.

    ``I_k = |sum_t (x_t - xbar) e^{-2 pi i k t / N}|^2`` for ``k = 1..m``, ``m = floor((N-1)/2)``
    (zero and Nyquist left out). Candidates are the local maxima of ``I`` (``I_k >= I_{k+-1}``)
    whose frequency, refined on an 8x zero-padded periodogram within one bin, makes
    ``f * n_cycles >= min_cycles`` cycles over the signal (``n_cycles`` defaults to ``N``) and,
    with ``max_period``, has a period ``1 / f <= max_period`` steps: the
    refinement keeps a slow drift of 3.9 cycles out of the bin k = 4, and leakage from a drift
    decays monotonically, so it makes no local maximum. With ``I_*`` the largest candidate,
    ``g = I_* / sum_k I_k`` (the sum over **all** bins, drift included, so a dominant slow drift
    leaves a small g) and, since each ``I_k / sum I`` is Beta(1, m - 1) under Gaussian white noise,
    ``p = min(1, m (1 - g)^(m - 1))`` is a valid, slightly conservative p-value (Fisher 1929).
    Returns ``(frequency, g, p, cycles)``; ``(0, 0, 1, 0)`` without a candidate.

    Example:
        >>> f, g, p, c = fisher_g_peaks(np.cos(2 * np.pi * 0.25 * np.arange(64)), 4.0)
        >>> f, c, p < 1e-6
        (0.25, 16.0, True)
        >>> fisher_g_peaks(np.sin(2 * np.pi * 3.9 * np.arange(64) / 64), 4.0)[2]   # a drift
        1.0
    """
    n = x.size
    span = n if n_cycles is None else n_cycles
    m = (n - 1) // 2
    c = x - x.mean()
    if m < 2:
        return 0.0, 0.0, 1.0, 0.0
    power = np.abs(np.fft.rfft(c)[1 : m + 1]) ** 2
    total = float(power.sum())
    if total <= 1e-300 * n:
        return 0.0, 0.0, 1.0, 0.0
    pad = 8
    fine = np.abs(np.fft.rfft(c, pad * n)) ** 2
    left = np.concatenate([[-np.inf], power[:-1]])
    right = np.concatenate([power[1:], [-np.inf]])
    best_k, best_f = -1, 0.0
    for k in np.flatnonzero((power >= left) & (power >= right)):
        j0, j1 = pad * k, pad * (k + 2) + 1  # bins k..k+2 of the fine grid (bin index k+1)
        j = j0 + int(np.argmax(fine[j0:j1]))
        f_ref = j / (pad * n)
        fast = max_period is None or f_ref * max_period >= 1.0
        if f_ref * span >= min_cycles and fast and (best_k < 0 or power[k] > power[best_k]):
            best_k, best_f = int(k), f_ref
    if best_k < 0:
        return 0.0, 0.0, 1.0, 0.0
    g = float(power[best_k] / total)
    freq = float((best_k + 1) / n)
    return freq, g, float(min(1.0, m * (1.0 - g) ** (m - 1))), float(best_f * span)
