"""Wrappers that move data between environments and the reward pipeline.

``RewardEnv`` (Gymnasium ``Env``), ``VectorRewardEnv`` (Gymnasium ``VectorEnv``) and, loaded only
when used, ``rewardlab.wrappers.sb3_vec_env.RewardVecEnv`` (SB3 ``VecEnv``) share one pipeline;
``PreviousActionObservation`` makes action-smoothness terms Markovian; ``AdviceEnv`` and
``VectorAdviceEnv`` deliver look-ahead advice one step late in ``info``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.wrappers.advice import AdviceEnv, VectorAdviceEnv
    from rewardlab.wrappers.gym_env import RewardEnv
    from rewardlab.wrappers.previous_action import PreviousActionObservation
    from rewardlab.wrappers.vector_env import VectorRewardEnv, autoreset_mode
    from rewardlab.wrappers.wrap import wrap

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "AdviceEnv",
    "PreviousActionObservation",
    "RewardEnv",
    "VectorAdviceEnv",
    "VectorRewardEnv",
    "autoreset_mode",
    "wrap",
]
