"""``rl.wrap``: one call for a Gymnasium ``Env``, a Gymnasium ``VectorEnv`` or an SB3 ``VecEnv``."""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
from gymnasium.vector import VectorEnv

from rewardlab.errors import EnvInterfaceError, InvalidParameterError
from rewardlab.reward import Reward

__all__ = ["wrap"]


def wrap(
    env: Any,
    reward: Reward,
    *,
    normalize: Any = None,
    clip: tuple[float, float] | None = None,
    learner_gamma: float | None = None,
    lint: bool = True,
    obs_has_prev_action: bool | None = None,
    engine: str = "auto",
) -> Any:
    """Wrap ``env`` so that it returns ``reward`` (normalized, then clipped) instead of its own.

    Returns a :class:`~rewardlab.wrappers.RewardEnv` (``gymnasium.Wrapper``) for a Gymnasium
    ``Env``, a :class:`~rewardlab.wrappers.VectorRewardEnv` (``gymnasium.vector.VectorWrapper``)
    for a Gymnasium ``VectorEnv`` (NEXT_STEP, SAME_STEP and DISABLED autoreset), and a
    :class:`~rewardlab.wrappers.sb3_vec_env.RewardVecEnv` (SB3 ``VecEnvWrapper``) for an SB3
    ``VecEnv``. All three run the same :class:`~rewardlab.pipeline.RewardPipeline`.

    Args:
        env: the environment.
        reward: an :class:`rl.Reward <rewardlab.Reward>`.
        normalize: optional normalizer, e.g. ``rl.ReturnScaling(gamma=0.99)``.
        clip: optional ``(low, high)`` applied after normalization.
        learner_gamma: the learner's discount; the linter compares it with shaping and
            normalizer discounts.
        lint: run :func:`rewardlab.lint` and warn once (``rewardlab.errors.LintWarning``) with its
            warnings and errors. Pass False to silence.
        obs_has_prev_action: whether the observation contains the previous action (detected for
            :class:`~rewardlab.wrappers.PreviousActionObservation` on single envs).
        engine: how a vector env's batch is computed (``RewardPipeline(engine=...)``):
            ``"auto"`` (the fused numba kernel when numba is installed), ``"numba"`` or
            ``"numpy"`` (skips numba's one-off import and kernel load, ~1 s, for short runs).

    Example:
        >>> import gymnasium as gym
        >>> import rewardlab as rl
        >>> env = rl.wrap(gym.make("CartPole-v1"), rl.Reward({"task": rl.terms.EnvReward()}),
        ...               normalize=rl.ReturnScaling(gamma=0.99), learner_gamma=0.99)
        >>> type(env).__name__
        'RewardEnv'
    """
    if not isinstance(reward, Reward):
        raise InvalidParameterError(
            f"rl.wrap: reward must be an rl.Reward, got {type(reward).__name__} ({reward!r})."
        )
    kwargs = dict(
        normalize=normalize, clip=clip, learner_gamma=learner_gamma, lint=lint, engine=engine
    )
    if isinstance(env, VectorEnv):
        from rewardlab.wrappers.vector_env import VectorRewardEnv

        return VectorRewardEnv(env, reward, obs_has_prev_action=bool(obs_has_prev_action), **kwargs)
    if isinstance(env, gym.Env):
        from rewardlab.wrappers.gym_env import RewardEnv

        return RewardEnv(env, reward, obs_has_prev_action=obs_has_prev_action, **kwargs)
    if "stable_baselines3" in sys.modules:
        from stable_baselines3.common.vec_env import VecEnv

        if isinstance(env, VecEnv):
            from rewardlab.wrappers.sb3_vec_env import RewardVecEnv

            return RewardVecEnv(
                env, reward, obs_has_prev_action=bool(obs_has_prev_action), **kwargs
            )
    raise EnvInterfaceError(
        f"rl.wrap: expected a gymnasium.Env, a gymnasium.vector.VectorEnv or a "
        f"stable_baselines3 VecEnv, got {type(env).__name__}."
    )
