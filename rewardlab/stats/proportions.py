"""Intervals for a binomial proportion: detection rates, success rates.

Example:
    >>> p, (low, high) = proportion_ci(0, 40)
    >>> p, low, round(high, 4)
    (0.0, 0.0, 0.0876)
"""

from __future__ import annotations

import math

from scipy import stats

from rewardlab.errors import InvalidParameterError

__all__ = ["proportion_ci", "wilson_interval"]


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    r"""Wilson score interval for a binomial proportion (Wilson, 1927).

    With ``p̂ = k/n`` and ``z = Φ⁻¹((1 + confidence)/2)`` (1.95996 for 95 %)::

        centre = (p̂ + z²/(2n)) / (1 + z²/n)
        half   = z / (1 + z²/n) · √(p̂(1 − p̂)/n + z²/(4n²))
        CI     = [centre − half, centre + half]

    Unlike the normal (Wald) interval it never leaves [0, 1] and is not degenerate at ``k = 0``
    (a random policy that never succeeds still gets an informative upper bound).

    Reference: E. B. Wilson (1927), "Probable inference, the law of succession, and statistical
    inference", Journal of the American Statistical Association 22(158), 209–212.

    Args:
        successes: ``k``, in ``[0, n]``.
        n: the number of trials, ``n ≥ 1``.
        confidence: the coverage, in ``(0, 1)``.

    Example:
        >>> [round(v, 4) for v in wilson_interval(3, 10)]
        [0.1078, 0.6032]
    """
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise InvalidParameterError(f"wilson_interval: n must be an integer ≥ 1, got {n!r}.")
    if isinstance(successes, bool) or int(successes) != successes or not 0 <= successes <= n:
        raise InvalidParameterError(
            f"wilson_interval: successes must be an integer in [0, n={n}], got {successes!r}."
        )
    if not 0.0 < confidence < 1.0:
        raise InvalidParameterError(
            f"wilson_interval: confidence must be in (0, 1), got {confidence!r}; e.g. 0.95."
        )
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    p = successes / n
    z2n = z * z / n
    centre = (p + z2n / 2.0) / (1.0 + z2n)
    half = z / (1.0 + z2n) * math.sqrt(p * (1.0 - p) / n + z * z / (4.0 * n * n))
    # At k = 0 and k = n the bounds are exactly 0 and 1; rounding would leave ~1e-17 there.
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def proportion_ci(
    successes: int, n: int, confidence: float = 0.95
) -> tuple[float, tuple[float, float]]:
    """``(k / n, (low, high))`` with the Wilson score interval: the package's return convention.

    Example:
        >>> p, (low, high) = proportion_ci(3, 10)
        >>> p, round(low, 4), round(high, 4)
        (0.3, 0.1078, 0.6032)
    """
    low, high = wilson_interval(successes, n, confidence)
    return successes / n, (low, high)
