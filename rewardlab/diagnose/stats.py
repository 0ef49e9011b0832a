"""The statistics behind :func:`rewardlab.diagnose`, as small pure functions on arrays.

Each function states its formula (and reference where there is one); :mod:`.core` only combines
them. The Wilson interval of the success rate is :func:`rewardlab.stats.wilson_interval`.
Standard deviations are population standard deviations (``ddof = 0``) throughout.

Example:
    >>> gaps_between_nonzero(np.array([0.0, 0.0, 1.0, 0.0, 1.0]))
    array([3, 2])
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

__all__ = [
    "NONZERO_ATOL",
    "Distribution",
    "discounted_returns_to_go",
    "gaps_between_nonzero",
    "mode_and_informative_fraction",
    "nonzero",
]

#: A per-step value counts as non-zero when ``|x| > NONZERO_ATOL`` (so that a shaping term whose
#: potentials cancel up to rounding, e.g. ``1e-17``, counts as zero).
NONZERO_ATOL = 1e-12


def nonzero(x: np.ndarray) -> np.ndarray:
    """``|x| > NONZERO_ATOL``, elementwise.

    Example:
        >>> nonzero(np.array([0.0, 1e-17, -0.5])).tolist()
        [False, False, True]
    """
    return np.abs(np.asarray(x, dtype=np.float64)) > NONZERO_ATOL


def mode_and_informative_fraction(x: np.ndarray) -> tuple[float, float]:
    """The most common per-step value ``v*`` of ``x`` and the fraction of steps that differ from it.

    ``informative = mean(|x_t - v*| > NONZERO_ATOL)``, with ``v*`` the mode of ``x`` rounded to 12
    decimals: how often the per-step reward tells states apart. A constant reward (MountainCar's
    −1 per step) has ``informative = 0`` although it is non-zero on every step.

    Example:
        >>> mode_and_informative_fraction(np.array([-1.0, -1.0, -1.0, 0.0]))
        (-1.0, 0.25)
    """
    v = np.asarray(x, dtype=np.float64).reshape(-1)
    if v.size == 0:
        return 0.0, 0.0
    vals, counts = np.unique(np.round(v, 12), return_counts=True)
    mode = float(vals[int(np.argmax(counts))])
    return mode, float(np.mean(np.abs(v - mode) > NONZERO_ATOL))


def discounted_returns_to_go(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """``G_t = Σ_{k=t}^{T−1} γ^{k−t} r_k`` for every step of one episode (the critic's target).

    Computed backwards: ``G_{T−1} = r_{T−1}``, ``G_t = r_t + γ·G_{t+1}``. Nothing is bootstrapped
    past the last step, so for a truncated episode ``G_t`` is the return *observed* up to the cut.

    Example:
        >>> discounted_returns_to_go(np.array([1.0, 0.0, 2.0]), 0.5).tolist()
        [1.5, 1.0, 2.0]
    """
    r = np.asarray(rewards, dtype=np.float64)
    out = np.empty_like(r)
    g = 0.0
    for t in range(r.shape[0] - 1, -1, -1):
        g = float(r[t]) + gamma * g
        out[t] = g
    return out


def gaps_between_nonzero(rewards: np.ndarray) -> np.ndarray:
    """Steps the learner waits for each non-zero reward of one episode (the credit window).

    With ``t_1 < t_2 < …`` the 1-based steps where ``r`` is non-zero (:func:`nonzero`), the gaps
    are ``t_1`` (from the episode's start) and ``t_{i+1} − t_i``. An episode with no non-zero
    reward gives no gap (it is counted apart, as an episode without reward).

    Example:
        >>> gaps_between_nonzero(np.ones(3)).tolist(), gaps_between_nonzero(np.zeros(4)).tolist()
        ([1, 1, 1], [])
    """
    steps = np.flatnonzero(nonzero(rewards)) + 1
    if steps.size == 0:
        return np.zeros(0, dtype=np.int64)
    return np.diff(steps, prepend=0).astype(np.int64)


@dataclass(frozen=True)
class Distribution:
    """Summary of a sample: size, mean, population std, min, percentiles and max.

    Percentiles use :func:`numpy.percentile`'s default (linear interpolation). An empty sample has
    ``n = 0`` and every statistic NaN (``None`` in :meth:`to_dict`).

    Example:
        >>> d = Distribution.of([1, 2, 3, 4])
        >>> d.mean, d.median, d.p25, d.max
        (2.5, 2.5, 1.75, 4.0)
    """

    n: int
    mean: float
    std: float
    min: float
    p5: float
    p25: float
    median: float
    p75: float
    p95: float
    max: float

    @classmethod
    def of(cls, values: Any) -> Distribution:
        """Summarize a 1-D sample."""
        x = np.asarray(values, dtype=np.float64).ravel()
        if x.size == 0:
            nan = math.nan
            return cls(0, nan, nan, nan, nan, nan, nan, nan, nan, nan)
        q = np.percentile(x, [5, 25, 50, 75, 95])
        return cls(
            n=int(x.size),
            mean=float(x.mean()),
            std=float(x.std()),
            min=float(x.min()),
            p5=float(q[0]),
            p25=float(q[1]),
            median=float(q[2]),
            p75=float(q[3]),
            p95=float(q[4]),
            max=float(x.max()),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: NaN becomes None."""
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in asdict(self).items()
        }
