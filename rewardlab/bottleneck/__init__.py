"""Reward or algorithm? Which one is holding the learner back, with the evidence.

- :func:`bottleneck` (also ``rl.bottleneck(...)``): the verdict ``"reward"``, ``"algorithm"``,
  ``"neither"`` or ``"inconclusive"`` from the learner's and a reference's proxy returns and
  true metrics, with both gaps, their bootstrap intervals and a one-line explanation.
- :func:`tabular` (``rl.bottleneck.tabular(...)``): the exact form on a tabular MDP, against the
  true-optimal policy from value iteration, with the reward's share of the regret
  (:func:`rewardlab.verify.hackability`).
- :func:`policy_values`: exact discounted or ``H``-step values of a batch of policies.
- :mod:`.suites`: the demonstrations (boat race, FrozenLake with a tiny and an ample budget).

Example:
    >>> import rewardlab as rl
    >>> rl.bottleneck([9.0, 9.5, 10.0, 9.8], [1.0, 0.0, 2.0, 1.0],
    ...               [9.0, 9.6, 9.9, 9.7], [8.0, 9.0, 8.5, 9.5]).verdict
    'reward'
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import callable_package, lazy_exports

if TYPE_CHECKING:
    from rewardlab.bottleneck.tabular import policy_values, tabular
    from rewardlab.bottleneck.verdict import (
        DEFAULT_REL_MIN_EFFECT,
        VERDICTS,
        BottleneckResult,
        Gap,
        bottleneck,
        default_min_effect,
    )

__getattr__, __dir__ = lazy_exports(__name__, __file__)
callable_package(__name__, "bottleneck")  # rl.bottleneck(lp, lt, rp, rt) runs bottleneck

__all__ = [
    "DEFAULT_REL_MIN_EFFECT",
    "VERDICTS",
    "BottleneckResult",
    "Gap",
    "bottleneck",
    "default_min_effect",
    "policy_values",
    "tabular",
]
