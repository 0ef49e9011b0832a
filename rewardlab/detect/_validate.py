"""Input checks for the detectors: 1-D, finite, long enough — each error names the argument."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from rewardlab.errors import InvalidParameterError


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
