"""The reward wrapper for a single Gymnasium ``Env``.

Shaping needs ``(s, a, s')``, so this subclasses ``gymnasium.Wrapper`` (not ``RewardWrapper``).
A single env never autoresets: the observation returned at the end of an episode is the real final
observation, which is what truncation needs.

Example:
    >>> import gymnasium as gym
    >>> import rewardlab as rl
    >>> env = RewardEnv(gym.make("CartPole-v1"), rl.Reward({"task": rl.terms.EnvReward(),
    ...                 "alive": rl.terms.AliveBonus(0.1)}), lint=False)
    >>> _ = env.reset(seed=0)
    >>> obs, r, terminated, truncated, info = env.step(0)
    >>> round(r, 6), info["reward_terms"], info["reward_env"]
    (1.1, {'task': 1.0, 'alive': 0.1}, 1.0)
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from rewardlab.errors import EnvInterfaceError
from rewardlab.normalize import ReturnScaling
from rewardlab.reward import Reward
from rewardlab.transition import batch1
from rewardlab.wrappers.base import (
    INFO_ENV,
    INFO_EPISODE_TERMS,
    INFO_RAW,
    INFO_TERMS,
    PipelineAccess,
    build_pipeline,
)

__all__ = ["RewardEnv"]


class RewardEnv(PipelineAccess, gym.Wrapper):
    """Replace the env's reward by a :class:`~rewardlab.Reward`, normalized and clipped.

    ``info`` gains ``"reward_terms"`` (``{name: unweighted value}``), ``"reward_env"`` (the env's
    own reward), ``"reward_raw"`` (the weighted total before normalization and clipping) and, on
    the step that ends an episode, ``"episode_reward_terms"`` (``{name: episode sum}``).

    Args:
        env: the env.
        reward: the reward.
        normalize: optional normalizer (e.g. ``rl.ReturnScaling(gamma=0.99)``).
        clip: optional ``(low, high)`` applied after normalization.
        learner_gamma: the learner's discount, for the linter.
        lint: run the linter and warn once with its findings (default True).
        obs_has_prev_action: tell the linter that the observation contains the previous action.
        engine: ``"auto"``, ``"numba"`` or ``"numpy"``: how batched steps are computed
            (:class:`~rewardlab.pipeline.RewardPipeline`); a single env runs ``step_single``.
    """

    def __init__(
        self,
        env: gym.Env,
        reward: Reward,
        *,
        normalize: Any = None,
        clip: tuple[float, float] | None = None,
        learner_gamma: float | None = None,
        lint: bool = True,
        obs_has_prev_action: bool | None = None,
        engine: str = "auto",
    ) -> None:
        super().__init__(env)
        if obs_has_prev_action is None:
            obs_has_prev_action = _has_previous_action(env)
        self.pipeline = build_pipeline(
            reward,
            normalize=normalize,
            clip=clip,
            learner_gamma=learner_gamma,
            lint=lint,
            obs_has_prev_action=obs_has_prev_action,
            engine=engine,
        )
        self.pipeline.bind(1)
        self._plain_action = self.pipeline.takes_plain_action
        self._obs: Any = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._obs = batch1(obs)
        # A new episode restarts the normalizer's return accumulator, except with Gymnasium's
        # single-env NormalizeReward semantics, which never does on reset (reproduced as is).
        norm = self.normalizer
        gymnasium_single = isinstance(norm, ReturnScaling) and norm.semantics == "gymnasium"
        self.pipeline.reset(returns=not gymnasium_single)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._obs is None:
            raise EnvInterfaceError("RewardEnv.step called before reset(); call env.reset() first.")
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        next_obs = obs[None] if type(obs) is np.ndarray else batch1(obs)
        terminated = bool(terminated)
        truncated = bool(truncated)
        env_reward = float(env_reward)
        # the pipeline's single-env loop shape: the same arithmetic on Python scalars
        batched: Any
        if type(action) is np.ndarray:
            batched = action[None]
        elif type(action) is int and self._plain_action:  # a Discrete action: no batch needed
            batched = action
        else:
            batched = batch1(action)
        reward, raw, terms, episode = self.pipeline.step_single(
            self._obs,
            batched,
            next_obs,
            env_reward,
            terminated,
            truncated,
            info,
        )
        self._obs = next_obs
        info[INFO_TERMS] = terms
        info[INFO_ENV] = env_reward
        info[INFO_RAW] = raw
        if episode is not None:
            info[INFO_EPISODE_TERMS] = episode
        return obs, reward, terminated, truncated, info


def _has_previous_action(env: Any) -> bool:
    from rewardlab.wrappers.previous_action import PreviousActionObservation

    while env is not None:
        if isinstance(env, PreviousActionObservation):
            return True
        env = getattr(env, "env", None)
    return False
