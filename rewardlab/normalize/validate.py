"""Checks shared by the normalizers: step arrays, clip, state keys, non-finite values."""

from __future__ import annotations

import math

import numpy as np

from rewardlab.checks import check_bounds
from rewardlab.errors import InvalidParameterError, NonFiniteRewardError, TermShapeError

Clip = tuple[float, float] | None


def parse_clip(clip: object, where: str) -> Clip:
    """``None`` → no clipping; ``c > 0`` → ``(−c, c)``; ``(low, high)`` with ``low < high``.

    Example:
        >>> parse_clip(10, "ReturnScaling"), parse_clip((-1, 2), "ReturnScaling")
        ((-10.0, 10.0), (-1.0, 2.0))
    """
    if clip is None:
        return None
    if isinstance(clip, (tuple, list)):
        return check_bounds(tuple(clip), f"{where}: clip")
    if isinstance(clip, bool) or not isinstance(clip, (int, float)) or math.isnan(clip):
        raise InvalidParameterError(
            f"{where}: clip must be None, a bound c > 0 (meaning [-c, c]) or a pair (low, high), "
            f"got {clip!r} ({type(clip).__name__}). Example: clip=10.0."
        )
    if clip <= 0:
        raise InvalidParameterError(
            f"{where}: clip must be > 0 when given as one number (it means [-clip, clip]), got "
            f"{clip!r}. Pass a positive bound such as clip=10.0, or a pair (low, high)."
        )
    return (-float(clip), float(clip))


def _as_bool(x: object, name: str, n: int, where: str) -> np.ndarray:
    arr = np.asarray(x)
    if arr.dtype != np.bool_:
        raise InvalidParameterError(
            f"{where}: {name} must be a boolean array, got dtype {arr.dtype}. Pass "
            f"{name}.astype(bool) if it holds 0/1 flags."
        )
    if arr.shape != (n,):
        raise TermShapeError(
            f"{where}: {name} has shape {arr.shape} but reward has shape ({n},); pass one flag "
            "per env."
        )
    return arr


def step_arrays(
    reward: object, terminated: object, truncated: object, valid: object, where: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]:
    """Validate one step's ``(reward, terminated, truncated, valid)``, each of shape ``(N,)``.

    Returns the reward as float64 (a lossless cast from any float or integer dtype) and the three
    boolean arrays (``valid`` stays ``None`` when not given).

    Raises:
        TermShapeError: a shape is not ``(N,)``.
        InvalidParameterError: a dtype is wrong (flags must be bool, rewards real numbers).
        NonFiniteRewardError: a reward is NaN or ±inf; the message names the env index.
    """
    r = np.asarray(reward)
    if r.ndim != 1 or r.shape[0] == 0:
        raise TermShapeError(
            f"{where}: reward must have shape (N,) with N >= 1 envs, got shape {r.shape}. "
            "For a single env pass np.array([reward])."
        )
    kind = r.dtype.kind
    if kind != "f":
        if kind not in "iu":
            raise InvalidParameterError(
                f"{where}: reward must be a float array, got dtype {r.dtype}. Convert it with "
                "reward.astype(np.float64)."
            )
        r = r.astype(np.float64)
    elif r.dtype != np.float64:
        if r.dtype.itemsize > 8:
            raise InvalidParameterError(
                f"{where}: reward has dtype {r.dtype}, which cannot be cast to float64 without "
                "loss. Convert it with reward.astype(np.float64) if that is acceptable."
            )
        r = r.astype(np.float64)
    n = r.shape[0]
    if n == 1:
        if not math.isfinite(r[0]):
            _raise_nonfinite(r, where)
    elif not np.isfinite(r).all():
        _raise_nonfinite(r, where)
    term = _as_bool(terminated, "terminated", n, where)
    trunc = _as_bool(truncated, "truncated", n, where)
    ok = None if valid is None else _as_bool(valid, "valid", n, where)
    return r, term, trunc, ok


def _raise_nonfinite(r: np.ndarray, where: str) -> None:
    bad = np.flatnonzero(~np.isfinite(r))
    i = int(bad[0])
    others = f" ({bad.size} envs in all: {bad[:8].tolist()})" if bad.size > 1 else ""
    raise NonFiniteRewardError(
        f"{where}: reward of env {i} is {float(r[i])!r}{others}. A normalizer cannot scale a "
        "NaN/inf reward and it would poison the running statistics; find the term or env that "
        "produced it."
    )


def raise_nonfinite_stats(mean: float, var: float, where: str) -> None:
    """The statistics became non-finite although every reward was finite (overflow)."""
    raise NonFiniteRewardError(
        f"{where}: the running statistics overflowed (mean={mean!r}, var={var!r}) although every "
        "reward was finite; the rewards (or the discounted return) exceed float64's range. Scale "
        "the rewards down before normalizing. The statistics were left unchanged."
    )


def check_state_keys(state: object, keys: tuple[str, ...], where: str) -> None:
    if not isinstance(state, dict):
        raise InvalidParameterError(
            f"{where}: expected the dict returned by state_dict(), got {type(state).__name__}."
        )
    missing = [k for k in keys if k not in state]
    extra = sorted(str(k) for k in state if k not in keys)
    if missing or extra:
        raise InvalidParameterError(
            f"{where}: the state's keys must be {list(keys)}; missing {missing}, unexpected "
            f"{extra}. Pass the dict returned by state_dict()."
        )
