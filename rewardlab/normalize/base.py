"""What rewardlab's normalizers share: running statistics, divisor, clip, freeze flag."""

from __future__ import annotations

import math

import numpy as np

from rewardlab.errors import InvalidParameterError
from rewardlab.normalize.running_stats import RunningStats, merge
from rewardlab.normalize.validate import Clip, raise_nonfinite_stats

__all__ = ["StatsNormalizer"]


class StatsNormalizer:
    """Base of :class:`~rewardlab.ReturnScaling` and :class:`~rewardlab.RewardZScore`.

    Holds running statistics ``(μ, σ², n)`` as plain floats, the divisor ``√(σ² + ε)``, the
    optional clip of the output and the freeze flag; subclasses define what the statistics are
    statistics *of* and how a step is normalized. Besides the checked ``normalize`` of the
    :class:`~rewardlab.normalize.protocol.Normalizer` protocol they offer ``step`` (batched) and
    ``step_one`` (one env, Python scalars): the same arithmetic without the input checks that the
    reward pipeline has already made.
    """

    _epsilon: float
    _clip: Clip
    _frozen: bool
    _mean: float
    _var: float
    _count: float
    _scale: float

    @property
    def epsilon(self) -> float:
        """ε under the square root."""
        return self._epsilon

    @property
    def clip(self) -> Clip:
        """``(low, high)`` applied to the normalized reward, or None."""
        return self._clip

    @property
    def stats(self) -> RunningStats:
        """The running statistics."""
        return RunningStats(mean=self._mean, var=self._var, count=self._count)

    @property
    def scale(self) -> float:
        """``√(σ² + ε)``, the current divisor."""
        return self._scale

    def commit_stats(self, mean: float, var: float, count: float) -> None:
        """Adopt statistics updated outside this object (the reward pipeline's fused kernel,
        which applies this class's formulas); refuses non-finite ones and changes nothing then."""
        if not (math.isfinite(mean) and math.isfinite(var)):
            raise_nonfinite_stats(mean, var, f"{type(self).__name__}.normalize")
        self._set_stats(mean, var, count)

    @property
    def frozen(self) -> bool:
        """When True, :meth:`normalize` does not update the statistics."""
        return self._frozen

    def step(
        self,
        reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        valid: np.ndarray | None = None,
    ) -> np.ndarray:  # pragma: no cover - abstract
        """``normalize`` without input validation (float64 ``(N,)`` finite rewards, bool flags)."""
        raise NotImplementedError

    def step_one(
        self, reward: float, terminated: bool, truncated: bool, valid: bool = True
    ) -> float:  # pragma: no cover - abstract
        """:meth:`step` for one env on Python scalars (the pipeline's single-env path)."""
        raise NotImplementedError

    def freeze(self) -> None:
        """Stop updating the statistics (evaluation)."""
        self._frozen = True

    def unfreeze(self) -> None:
        """Resume updating the statistics."""
        self._frozen = False

    def _set_stats(self, mean: float, var: float, count: float) -> None:
        self._mean, self._var, self._count = mean, var, count
        self._scale = math.sqrt(var + self._epsilon)

    def _commit(self, mean: float, var: float, count: float) -> None:
        """Adopt new statistics, refusing (and changing nothing) if they overflowed."""
        if not (math.isfinite(mean) and math.isfinite(var)):
            raise_nonfinite_stats(mean, var, f"{type(self).__name__}.normalize")
        self._set_stats(mean, var, count)

    def _merge(self, other: object) -> None:
        """Merge another normalizer's (of this class) or a :class:`RunningStats`' statistics."""
        name = type(self).__name__
        if isinstance(other, type(self)):
            stats = other.stats
        elif isinstance(other, RunningStats):
            stats = other
        else:
            raise InvalidParameterError(
                f"{name}.merge_stats: expected a {name} or RunningStats, got "
                f"{type(other).__name__}. Pass the other worker's normalizer or its .stats."
            )
        m = merge(self.stats, stats)
        self._set_stats(m.mean, m.var, m.count)
