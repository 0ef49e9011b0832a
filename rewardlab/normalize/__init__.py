"""Reward normalization with stated estimators: return scaling (default) and z-scoring.

* :class:`ReturnScaling` divides rewards by the running std of a discounted return accumulator and
  never subtracts a mean; ``semantics`` selects Gymnasium's, SB3's, or the episodic reset rule.
* :class:`RewardZScore` subtracts the running mean of raw rewards (not policy-neutral in episodic
  tasks; see its note).
* :class:`Normalizer` is the protocol a reward pipeline calls (``normalize``, ``reset_returns``);
  both classes satisfy it, and so can a user's own normalizer.
* :class:`RunningStats` with :func:`update` / :func:`merge` is the mergeable (Chan et al.)
  statistics they share, as plain data.

Example:
    >>> import numpy as np
    >>> from rewardlab.normalize import ReturnScaling
    >>> rs = ReturnScaling(gamma=0.99, semantics="gymnasium")
    >>> f = np.array([False, False])
    >>> rs.normalize(np.array([1.0, 2.0]), f, f).round(4)
    array([1.9994, 3.9988])
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.normalize.protocol import Normalizer
    from rewardlab.normalize.return_scaling import SEMANTICS, ReturnScaling
    from rewardlab.normalize.running_stats import RunningStats, merge, update
    from rewardlab.normalize.zscore import RewardZScore

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "SEMANTICS",
    "Normalizer",
    "ReturnScaling",
    "RewardZScore",
    "RunningStats",
    "merge",
    "update",
]
