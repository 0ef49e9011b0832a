"""The ``info`` keys the reward wrappers write, for trainers and callbacks that read them.

Each wrapper (:func:`rewardlab.wrap`) adds these to the step's ``info`` (Gymnasium), to each env's
info dict (SB3 VecEnv), or as arrays over the envs (Gymnasium vector envs).
"""

from __future__ import annotations

__all__ = ["INFO_ENV", "INFO_EPISODE_TERMS", "INFO_RAW", "INFO_TERMS"]

INFO_TERMS = "reward_terms"  # per step: {name: unweighted value}
INFO_ENV = "reward_env"  # per step: the env's own reward
INFO_RAW = "reward_raw"  # per step: the weighted total before normalization and clipping
INFO_EPISODE_TERMS = "episode_reward_terms"  # at episode end: {name: sum over the episode}
