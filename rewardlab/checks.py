"""Argument checks shared by every module: each raises an error that names the value and the fix.

Scalars (:func:`check_gamma`, :func:`check_positive`, :func:`check_finite`, :func:`check_bounds`,
:func:`check_alpha`, :func:`check_fraction`, :func:`check_int`) and 1-D series for the detectors
(:func:`as_series`, :func:`same_length`).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from rewardlab.errors import InvalidParameterError


def check_gamma(gamma: object, where: str) -> float:
    """Return ``gamma`` as a float if it is a real number in [0, 1], else raise.

    Example:
        >>> check_gamma(0.99, "PotentialShaping")
        0.99
    """
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float)):
        raise InvalidParameterError(
            f"{where}: gamma must be a real number in [0, 1], got {gamma!r} "
            f"({type(gamma).__name__}). Pass the learner's discount, e.g. gamma=0.99."
        )
    g = float(gamma)
    if not (0.0 <= g <= 1.0) or math.isnan(g):
        raise InvalidParameterError(
            f"{where}: gamma must be in [0, 1], got {gamma!r}. "
            "Use the learner's discount factor (e.g. 0.99)."
        )
    return g


def check_positive(value: object, name: str, where: str) -> float:
    """Return ``value`` as a float if it is a finite number > 0, else raise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidParameterError(f"{where}: {name} must be a finite number > 0, got {value!r}.")
    if value <= 0:
        raise InvalidParameterError(
            f"{where}: {name} must be > 0, got {value!r}. Use a small positive value such as 1e-8."
        )
    return float(value)


def check_finite(value: object, name: str, where: str) -> float:
    """Return ``value`` as a float if it is a finite real number, else raise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidParameterError(f"{where}: {name} must be a finite real number, got {value!r}.")
    return float(value)


def check_bounds(bounds: object, where: str) -> tuple[float, float]:
    """Return ``(low, high)`` as floats if ``low < high``, else raise.

    Either bound may be ±inf (one-sided clipping), but not both NaN and not ``low >= high``.

    Example:
        >>> check_bounds((-1, 1), "clip")
        (-1.0, 1.0)
    """
    if not isinstance(bounds, (tuple, list)) or len(bounds) != 2:
        raise InvalidParameterError(
            f"{where}: expected a pair (low, high), got {bounds!r}. Example: clip=(-10.0, 10.0)."
        )
    low, high = bounds
    for name, v in (("low", low), ("high", high)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
            raise InvalidParameterError(f"{where}: {name} must be a real number, got {v!r}.")
    if not low < high:
        raise InvalidParameterError(
            f"{where}: low must be < high, got low={low!r}, high={high!r}. Swap them or widen "
            "the range."
        )
    return float(low), float(high)


def as_series(x: npt.ArrayLike, name: str, where: str, min_length: int) -> npt.NDArray[np.float64]:
    """Return ``x`` as a 1-D finite float array of length ``>= min_length``, else raise.

    Example:
        >>> as_series([1, 2, 3], "returns", "divergence", 3)
        array([1., 2., 3.])
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(
            f"{where}: {name} must be a 1-D array of real numbers, got {type(x).__name__} "
            f"that numpy cannot convert to float ({exc})."
        ) from exc
    if arr.ndim != 1:
        raise InvalidParameterError(
            f"{where}: {name} must be 1-D (one value per evaluation point / step), got shape "
            f"{arr.shape}. Pass one series, e.g. the mean return at each evaluation point."
        )
    if arr.size < min_length:
        raise InvalidParameterError(
            f"{where}: {name} has length {arr.size}, but at least {min_length} values are needed "
            f"for the test. Collect more evaluation points (or episodes) before calling it."
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = int(np.flatnonzero(bad)[0])
        raise InvalidParameterError(
            f"{where}: {name} must be finite, but {name}[{idx}] = {float(arr[idx])!r} "
            f"({int(bad.sum())} non-finite values in all). Drop or fix those entries."
        )
    return arr


def same_length(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], names: str, where: str
) -> None:
    """Raise unless ``a`` and ``b`` have the same length."""
    if a.size != b.size:
        raise InvalidParameterError(
            f"{where}: {names} must have the same length (one value each per evaluation point), "
            f"got {a.size} and {b.size}."
        )


def check_alpha(alpha: object, where: str) -> float:
    """Return ``alpha`` as a float in (0, 1), else raise.

    Example:
        >>> check_alpha(0.05, "proxy_gap")
        0.05
    """
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not math.isfinite(alpha):
        raise InvalidParameterError(f"{where}: alpha must be a number in (0, 1), got {alpha!r}.")
    if not 0.0 < alpha < 1.0:
        raise InvalidParameterError(
            f"{where}: alpha must be in (0, 1), got {alpha!r}. A common choice is alpha=0.05."
        )
    return float(alpha)


def check_fraction(value: object, name: str, where: str) -> float:
    """Return ``value`` as a float in (0, 1), else raise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InvalidParameterError(f"{where}: {name} must be a number in (0, 1), got {value!r}.")
    if not 0.0 < value < 1.0:
        raise InvalidParameterError(f"{where}: {name} must be in (0, 1), got {value!r}.")
    return float(value)


def check_int(value: object, name: str, where: str, minimum: int) -> int:
    """Return ``value`` as an int ``>= minimum``, else raise."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidParameterError(
            f"{where}: {name} must be an integer >= {minimum}, got {value!r}."
        )
    return int(value)
