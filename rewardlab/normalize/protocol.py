"""What a reward pipeline calls on a normalizer: the :class:`Normalizer` protocol.

Any object with these two methods can be passed as ``normalize=`` to ``rl.wrap`` or
:class:`~rewardlab.pipeline.RewardPipeline`; rewardlab's :class:`~rewardlab.ReturnScaling` and
:class:`~rewardlab.RewardZScore` satisfy it.

Example:
    >>> import numpy as np
    >>> class Halve:
    ...     def normalize(self, reward, terminated, truncated, valid=None):
    ...         return reward / 2.0
    ...     def reset_returns(self, mask=None):
    ...         pass
    >>> isinstance(Halve(), Normalizer)
    True
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Normalizer"]


@runtime_checkable
class Normalizer(Protocol):
    """A per-step reward normalizer, as the reward pipeline uses it.

    The pipeline calls :meth:`normalize` once per env step with the weighted reward of every env
    (float64 ``(N,)``, finite) and :meth:`reset_returns` on an explicit ``env.reset()``. It checks
    that the result has shape ``(N,)`` and is finite.

    Note:
        The linter also reads, where present, ``gamma`` (the discount of a return accumulator),
        ``subtracts_mean`` (True for z-scoring, which can change the optimal policy in episodic
        tasks) and ``clip`` (``(low, high)`` or None).
    """

    def normalize(
        self,
        reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        valid: np.ndarray | None = None,
    ) -> np.ndarray:
        """Return the normalized rewards, shape ``(N,)``, and update the statistics.

        ``valid`` is None (every env has a real transition) or a bool ``(N,)`` mask that is False
        on Gymnasium ``NEXT_STEP`` autoreset steps (no transition).
        """
        ...

    def reset_returns(self, mask: np.ndarray | None = None) -> None:
        """Forget per-env episode state (a return accumulator) for the envs in ``mask`` (all if
        None), as on an explicit ``env.reset()``. A normalizer without such state does nothing."""
        ...
