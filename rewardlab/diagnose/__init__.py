"""Reward diagnostics: is this reward too sparse, too dense, or badly scaled for this env?

:func:`diagnose` rolls a policy (uniform random by default) out through :func:`rewardlab.wrap` and
returns a :class:`Diagnosis`: per-term statistics, the random-policy success rate with a Wilson
interval, episode lengths against the effective horizon ``1/(1−γ)``, the credit window between
task rewards, the return scale a critic sees before and after normalization, the linter's findings,
and a ``"sparse" | "dense" | "hybrid"`` recommendation with the rule and numbers behind it
(:mod:`rewardlab.diagnose.recommend`). The command line twin is ``rewardlab diagnose``.

Example:
    >>> import gymnasium as gym
    >>> import rewardlab as rl
    >>> d = rl.diagnose(gym.make("FrozenLake-v1", map_name="8x8"),
    ...                 rl.Reward({"task": rl.terms.EnvReward()}), episodes=200, seed=0)
    >>> d.recommendation, d.success.successes, round(d.success.high, 4)
    ('hybrid', 0, 0.0188)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.diagnose.core import DEFAULT_SUCCESS_CRITERION, default_success, diagnose
    from rewardlab.diagnose.diagnosis import (
        CreditWindow,
        Diagnosis,
        Horizon,
        ReturnScale,
        SuccessRate,
        TermStats,
    )
    from rewardlab.diagnose.recommend import DENSE_FRACTION, LABELS, LOW_SUCCESS, recommend
    from rewardlab.diagnose.rollouts import Episode, rollout
    from rewardlab.diagnose.stats import Distribution

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "DEFAULT_SUCCESS_CRITERION",
    "DENSE_FRACTION",
    "LABELS",
    "LOW_SUCCESS",
    "CreditWindow",
    "Diagnosis",
    "Distribution",
    "Episode",
    "Horizon",
    "ReturnScale",
    "SuccessRate",
    "TermStats",
    "default_success",
    "diagnose",
    "recommend",
    "rollout",
]
