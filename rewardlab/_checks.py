"""Argument checks shared by every module: each raises an error that names the value and the fix."""

from __future__ import annotations

import math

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
