"""Reward z-scoring: subtract the running mean of raw rewards and divide by their running std."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from rewardlab.checks import check_positive
from rewardlab.errors import InvalidParameterError
from rewardlab.normalize.base import StatsNormalizer
from rewardlab.normalize.running_stats import (
    INITIAL_COUNT,
    RunningStats,
    batch_moments,
    combine_moments,
)
from rewardlab.normalize.validate import (
    check_state_keys,
    parse_clip,
    step_arrays,
)

__all__ = ["RewardZScore"]

_STATE_KEYS = ("type", "epsilon", "clip", "stats")


class RewardZScore(StatsNormalizer):
    r"""``r̃_t = clip((r_t − μ_t) / √(σ²_t + ε))`` with the running stats of the raw rewards.

    ``μ_t, σ²_t`` are the running mean and population variance (Chan et al., 1979; see
    :mod:`~rewardlab.normalize.running_stats`, starting from mean 0, variance 1, count 1e-4) of
    every valid reward so far, including ``r_t``: each step's valid rewards enter as one batch
    *before* they are normalized. ``terminated`` / ``truncated`` are accepted for the same API as
    :class:`~rewardlab.normalize.ReturnScaling` and checked, but not used.

    Args:
        epsilon: ``ε > 0`` under the square root.
        clip: ``None`` (default, never clip), a bound ``c > 0`` for ``[−c, c]``, or ``(low, high)``.

    Note:
        Subtracting the mean is **not** policy-neutral. In an episodic task whose length depends
        on the policy, ``−μ/σ`` is added to every step: a living bonus (μ < 0) or penalty (μ > 0).
        E.g. reward −1 per step until the goal and −5 at a hazard: with μ = −2, σ = 2 a step
        becomes (−1 + 2)/2 = +0.5, so never reaching the goal now beats reaching it.
        Prefer :class:`~rewardlab.normalize.ReturnScaling`; the linter warns about this one.

    Note:
        Steps with ``valid=False`` (Gymnasium ``NEXT_STEP`` autoreset steps) are skipped: the
        statistics are untouched and the output is 0. Frozen, the statistics are not updated.

    Example:
        >>> import numpy as np
        >>> z = RewardZScore()
        >>> f = np.array([False, False])
        >>> z.normalize(np.array([1.0, 3.0]), f, f)
        array([-0.99980003,  1.        ])
        >>> z.unnormalize(z.normalize(np.array([1.0, 3.0]), f, f)).round(12)
        array([1., 3.])
        >>> z.subtracts_mean, z.gamma
        (True, None)
    """

    subtracts_mean: ClassVar[bool] = True
    gamma: ClassVar[None] = None
    semantics: ClassVar[str] = "zscore"

    def __init__(
        self, epsilon: float = 1e-8, clip: float | tuple[float, float] | None = None
    ) -> None:
        where = "RewardZScore"
        self._epsilon = check_positive(epsilon, "epsilon", where)
        self._clip = parse_clip(clip, where)
        self._frozen = False
        self._set_stats(0.0, 1.0, INITIAL_COUNT)

    def normalize(
        self,
        reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        valid: np.ndarray | None = None,
    ) -> np.ndarray:
        """One env step for all N envs: update the statistics, return the z-scores, shape (N,).

        Raises:
            NonFiniteRewardError: a reward is NaN/inf (the message names the env index).
            TermShapeError: the arrays' shapes disagree.
            InvalidParameterError: a dtype is wrong (flags must be bool).
        """
        r, term, trunc, ok = step_arrays(
            reward, terminated, truncated, valid, "RewardZScore.normalize"
        )
        return self.step(r, term, trunc, ok)

    def step(
        self,
        reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        valid: np.ndarray | None = None,
    ) -> np.ndarray:
        """:meth:`normalize` without input validation, for callers that guarantee float64 ``(N,)``
        finite rewards and bool ``(N,)`` flags (rewardlab's reward pipeline)."""
        r, ok = reward, valid
        n = r.shape[0]
        clip = self._clip
        if n == 1:  # scalar path: the same operations on Python floats, identical numbers
            return np.array([self.step_one(float(r[0]), False, False, ok is None or bool(ok[0]))])
        skip = ok is not None and not ok.all()
        batch = r[ok] if skip else r
        if not self._frozen and batch.shape[0]:
            b_mean, b_m2 = batch_moments(batch)
            self._commit(
                *combine_moments(self._mean, self._var, self._count, b_mean, b_m2, batch.shape[0])
            )
        out = (r - self._mean) / self._scale
        if clip is not None:
            np.clip(out, clip[0], clip[1], out=out)
        if skip:
            assert ok is not None
            out[~ok] = 0.0
        return out

    def step_one(
        self, reward: float, terminated: bool, truncated: bool, valid: bool = True
    ) -> float:
        """:meth:`step` for a single env on Python scalars (the reward pipeline's single-env path).

        The caller guarantees a finite ``reward``; ``terminated`` and ``truncated`` do not matter.
        """
        if not valid:
            return 0.0
        if not self._frozen:
            self._commit(*combine_moments(self._mean, self._var, self._count, reward, 0.0, 1))
        z = (reward - self._mean) / self._scale
        clip = self._clip
        if clip is not None:
            z = min(max(z, clip[0]), clip[1])
        return z

    def reset_returns(self, mask: np.ndarray | None = None) -> None:
        """Nothing to do: z-scoring keeps no per-env episode state (see :class:`Normalizer`)."""

    def unnormalize(self, normalized: np.ndarray) -> np.ndarray:
        """``r̃ · √(σ² + ε) + μ`` with the current statistics: the raw reward, unless clipped."""
        return np.asarray(normalized, dtype=np.float64) * self._scale + self._mean

    def merge_stats(self, other: RewardZScore | RunningStats) -> None:
        """Combine another worker's reward statistics into these (Chan et al., see ``merge``)."""
        self._merge(other)

    def state_dict(self) -> dict[str, Any]:
        """Plain data: ``type``, ``epsilon``, ``clip`` (None or ``[low, high]``), ``stats``.

        The frozen flag is a mode of use, not state, and is not included.
        """
        return {
            "type": "RewardZScore",
            "epsilon": self._epsilon,
            "clip": None if self._clip is None else list(self._clip),
            "stats": self.stats.to_dict(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output; epsilon and clip must equal this object's."""
        where = "RewardZScore.load_state_dict"
        check_state_keys(state, _STATE_KEYS, where)
        if state["type"] != "RewardZScore":
            raise InvalidParameterError(
                f"{where}: the state is of type {state['type']!r}, not 'RewardZScore'. Load it "
                "into the normalizer class that saved it."
            )
        mine = self.state_dict()
        for key in ("epsilon", "clip"):
            if state[key] != mine[key]:
                raise InvalidParameterError(
                    f"{where}: the state was saved with {key}={state[key]!r} but this "
                    f"RewardZScore has {key}={mine[key]!r}. Construct it with the saved arguments."
                )
        stats = RunningStats.from_dict(state["stats"], where=f"{where}: stats")
        self._set_stats(stats.mean, stats.var, stats.count)

    def __repr__(self) -> str:
        return f"RewardZScore(epsilon={self._epsilon!r}, clip={self._clip!r})"
