"""Mergeable running mean and variance of a scalar stream, as plain immutable data.

The update is the parallel algorithm of Chan, Golub & LeVeque (1979), the batched form of
Welford's (1962) online update. Given statistics ``(μ_a, σ²_a, n_a)`` and a batch with
``(μ_b, σ²_b, n_b)``::

    n   = n_a + n_b
    δ   = μ_b − μ_a
    μ   = μ_a + δ·n_b / n
    σ²  = (σ²_a·n_a + σ²_b·n_b + δ²·n_a·n_b / n) / n

``σ²`` is the population variance (``np.var``, ``ddof=0``). The expression, and the order of its
floating-point operations, is the one in Gymnasium's and Stable-Baselines3's ``RunningMeanStd``
(``update_mean_var_count_from_moments``), so traces match theirs bit for bit.

Example:
    >>> import numpy as np
    >>> s = update(RunningStats.initial(), np.array([1.0, 2.0, 3.0]))
    >>> round(s.mean, 6), round(s.var, 6), s.count
    (1.999933, 0.666811, 3.0001)
    >>> a, b = RunningStats.from_data(np.array([1.0, 2.0])), RunningStats.from_data(np.array([3.0]))
    >>> merge(a, b) == RunningStats.from_data(np.array([1.0, 2.0, 3.0]))
    True
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from rewardlab.errors import InvalidParameterError, NonFiniteRewardError, TermShapeError

__all__ = ["RunningStats", "merge", "update"]

#: The pseudo-count Gymnasium and SB3 start their ``RunningMeanStd`` with.
INITIAL_COUNT = 1e-4

_STATS_KEYS = ("mean", "var", "count")


def _real(value: object, name: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InvalidParameterError(
            f"{where}: {name} must be a real number, got {value!r} ({type(value).__name__}). "
            "Pass a float."
        )
    v = float(value)
    if not math.isfinite(v):
        raise InvalidParameterError(
            f"{where}: {name} must be finite, got {value!r}. "
            "Statistics that are NaN or infinite cannot be used to normalize; start again from "
            "RunningStats.initial()."
        )
    return v


@dataclass(frozen=True, slots=True)
class RunningStats:
    """Running mean, population variance and (pseudo-)count of a scalar stream.

    Attributes:
        mean: the running mean ``μ``.
        var: the running population variance ``σ²`` (``ddof=0``), ``≥ 0``.
        count: the number of samples seen, plus the initial pseudo-count; ``> 0``.

    Note:
        ``count`` is a float because the conventional start, :meth:`initial`, is a pseudo-count of
        ``1e-4`` observations with mean 0 and variance 1 (see there).

    Example:
        >>> RunningStats(mean=0.5, var=0.25, count=4.0).to_dict()
        {'mean': 0.5, 'var': 0.25, 'count': 4.0}
    """

    mean: float
    var: float
    count: float

    def __post_init__(self) -> None:
        where = "RunningStats"
        mean = _real(self.mean, "mean", where)
        var = _real(self.var, "var", where)
        count = _real(self.count, "count", where)
        if var < 0:
            raise InvalidParameterError(
                f"{where}: var must be >= 0, got {self.var!r}. A variance cannot be negative; "
                "pass the population variance (np.var) of the data."
            )
        if count <= 0:
            raise InvalidParameterError(
                f"{where}: count must be > 0, got {self.count!r}. Use RunningStats.initial() "
                "(count=1e-4) for a stream with no data yet."
            )
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "var", var)
        object.__setattr__(self, "count", count)

    @classmethod
    def initial(cls, count: float = INITIAL_COUNT) -> RunningStats:
        """The starting statistics: mean 0, variance 1, pseudo-count ``count`` (default ``1e-4``).

        Note:
            This is the convention of OpenAI Baselines, Gymnasium and SB3
            (``RunningMeanStd(epsilon=1e-4)``): a prior of ``count`` pseudo-observations with mean 0
            and variance 1. It keeps every division well defined and the variance positive after a
            single sample (one sample ``x`` gives ``σ² ≈ 1e-4·(1 + x²)``, so the first scaled
            rewards are large, up to ~100; SB3 clips them to ±10). We keep it so that traces
            match those libraries exactly; its weight is negligible after a few samples.

        Example:
            >>> RunningStats.initial()
            RunningStats(mean=0.0, var=1.0, count=0.0001)
        """
        return cls(mean=0.0, var=1.0, count=count)

    @classmethod
    def from_data(cls, x: np.ndarray) -> RunningStats:
        """The statistics of the data alone: ``(np.mean(x), np.var(x), len(x))``, no prior.

        Example:
            >>> RunningStats.from_data(np.array([1.0, 3.0]))
            RunningStats(mean=2.0, var=1.0, count=2.0)
        """
        arr = _batch(x, "RunningStats.from_data")
        return cls(
            mean=float(np.mean(arr, axis=0)),
            var=float(np.var(arr, axis=0)),
            count=float(arr.shape[0]),
        )

    def to_dict(self) -> dict[str, float]:
        """Plain data: ``{"mean": float, "var": float, "count": float}``."""
        return {"mean": self.mean, "var": self.var, "count": self.count}

    @classmethod
    def from_dict(cls, d: Any, where: str = "RunningStats.from_dict") -> RunningStats:
        """Rebuild from :meth:`to_dict` output; keys must be exactly ``mean``, ``var``, ``count``.

        Example:
            >>> RunningStats.from_dict({"mean": 1.0, "var": 2.0, "count": 3.0})
            RunningStats(mean=1.0, var=2.0, count=3.0)
        """
        if not isinstance(d, dict):
            raise InvalidParameterError(
                f"{where}: expected a dict with keys {list(_STATS_KEYS)}, got "
                f"{type(d).__name__} {d!r}. Pass the output of RunningStats.to_dict()."
            )
        missing = [k for k in _STATS_KEYS if k not in d]
        extra = sorted(str(k) for k in d if k not in _STATS_KEYS)
        if missing or extra:
            raise InvalidParameterError(
                f"{where}: statistics keys must be exactly {list(_STATS_KEYS)}; missing "
                f"{missing}, unexpected {extra}. Pass the output of RunningStats.to_dict()."
            )
        for k in _STATS_KEYS:
            _real(d[k], k, where)
        try:
            return cls(mean=d["mean"], var=d["var"], count=d["count"])
        except InvalidParameterError as exc:
            raise InvalidParameterError(f"{where}: {exc}") from None


def _batch(x: np.ndarray, where: str) -> np.ndarray:
    arr = np.asarray(x)
    if arr.ndim != 1 or arr.shape[0] == 0:
        raise TermShapeError(
            f"{where}: expected a non-empty 1-D batch of scalars, got shape {arr.shape}. "
            "Flatten the data (x.ravel()) or pass at least one sample."
        )
    if arr.dtype.kind not in "fiu":
        raise InvalidParameterError(
            f"{where}: expected real numbers, got dtype {arr.dtype}. Convert with x.astype(float)."
        )
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise NonFiniteRewardError(
            f"{where}: sample {i} is {arr[i]!r} (non-finite, {bad.size} in all). Statistics need "
            "finite values; find where the NaN/inf comes from."
        )
    return arr


def batch_moments(x: np.ndarray) -> tuple[float, float]:
    """``(mean, σ²·n)`` of a 1-D batch, computed exactly as ``np.mean`` and ``np.var`` do.

    The same ufunc calls in the same order as NumPy's ``_methods._mean`` / ``_var`` (pairwise
    ``add.reduce``, true division by the count, squared deviations by ``multiply``), in the
    batch's own dtype, so results are bit-identical — at a third of the cost, which matters in a
    per-step hot path.

    Example:
        >>> batch_moments(np.array([1.0, 2.0, 6.0]))
        (3.0, 14.0)
    """
    n = x.shape[0]
    mean = np.add.reduce(x) / n
    d = x - mean
    np.multiply(d, d, out=d)
    var = np.add.reduce(d) / n
    return float(mean), float(var * n)


def combine_moments(
    mean: float, var: float, count: float, b_mean: float, b_m2: float, b_count: float
) -> tuple[float, float, float]:
    """Chan et al. (1979) merge of ``(mean, var, count)`` with a batch given by its moments.

    ``b_m2`` is the batch's ``σ²_b·n_b`` (computed by the caller in the batch's own dtype, as the
    reference implementations do). Returns ``(μ, σ², n)`` as floats.

    Example:
        >>> combine_moments(0.0, 1.0, 1.0, 2.0, 0.0, 1.0)
        (1.0, 1.5, 2.0)
    """
    delta = b_mean - mean
    tot = count + b_count
    new_mean = mean + delta * b_count / tot
    m2 = var * count + b_m2 + delta * delta * count * b_count / tot
    return new_mean, m2 / tot, tot


def update(stats: RunningStats, x: np.ndarray) -> RunningStats:
    """Update ``stats`` with the 1-D batch ``x`` (batch moments by ``np.mean`` / ``np.var``).

    Equal, bit for bit, to ``RunningMeanStd.update(x)`` of Gymnasium and SB3 for the same dtype
    of ``x`` (a float32 batch has its mean, variance and ``σ²_b·n_b`` computed in float32 there,
    and here).

    Raises:
        TermShapeError: ``x`` is not a non-empty 1-D array.
        NonFiniteRewardError: ``x`` holds NaN or ±inf (the message gives the index).

    Example:
        >>> update(RunningStats(mean=0.0, var=0.0, count=1.0), np.array([2.0]))
        RunningStats(mean=1.0, var=1.0, count=2.0)
    """
    arr = _batch(x, "rewardlab.normalize.update")
    b_mean, b_m2 = batch_moments(arr)
    mean, var, count = combine_moments(
        stats.mean, stats.var, stats.count, b_mean, b_m2, arr.shape[0]
    )
    return RunningStats(mean=mean, var=var, count=count)


def merge(a: RunningStats, b: RunningStats) -> RunningStats:
    """Statistics of the union of the two streams ``a`` and ``b`` (Chan et al., 1979).

    ``merge(from_data(x), from_data(y))`` equals ``from_data(concatenate([x, y]))`` up to rounding,
    and ``update(s, x) == merge(s, from_data(x))``.

    Note:
        Each stream started from :meth:`RunningStats.initial` carries its own ``1e-4`` prior, so
        merging ``k`` workers' statistics carries ``k·1e-4`` pseudo-observations (mean 0,
        variance 1). That is exactly what SB3's ``RunningMeanStd.combine`` does; the effect is
        below 1e-4 relative once each worker has seen a handful of samples.

    Example:
        >>> merge(RunningStats(0.0, 1.0, 1.0), RunningStats(2.0, 1.0, 1.0))
        RunningStats(mean=1.0, var=2.0, count=2.0)
    """
    mean, var, count = combine_moments(a.mean, a.var, a.count, b.mean, b.var * b.count, b.count)
    return RunningStats(mean=mean, var=var, count=count)
