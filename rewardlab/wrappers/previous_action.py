"""Append the previous action to the observation, making action-smoothness terms Markovian.

``o'_t = concat(o_t, a_{t−1})`` with ``a_{−1} = 0`` after a reset. The observation and action
spaces must be 1-D ``Box`` spaces.

Example:
    >>> import gymnasium as gym
    >>> env = PreviousActionObservation(gym.make("MountainCarContinuous-v0"))
    >>> obs, _ = env.reset(seed=0)
    >>> obs.shape, obs[-1]
    ((3,), np.float32(0.0))
    >>> obs, *_ = env.step(np.array([0.5], dtype=np.float32))
    >>> obs[-1]
    np.float32(0.5)
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from rewardlab.errors import EnvInterfaceError

__all__ = ["PreviousActionObservation"]


class PreviousActionObservation(gym.ObservationWrapper):
    """Observation wrapper appending ``a_{t−1}`` (see the module docstring).

    For vector envs, apply it to each sub-env (``gym.make_vec(..., wrappers=[...])`` or
    ``SyncVectorEnv([lambda: PreviousActionObservation(gym.make(id))] * n)``): then each sub-env's
    autoreset clears its own previous action.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        obs_space, act_space = env.observation_space, env.action_space
        if not (
            isinstance(obs_space, spaces.Box)
            and isinstance(act_space, spaces.Box)
            and len(obs_space.shape) == 1
            and len(act_space.shape) == 1
        ):
            raise EnvInterfaceError(
                f"PreviousActionObservation needs 1-D Box observation and action spaces, got "
                f"{obs_space} and {act_space}."
            )
        dtype = np.result_type(obs_space.dtype, act_space.dtype)
        self.observation_space = spaces.Box(
            low=np.concatenate([obs_space.low, act_space.low]).astype(dtype),
            high=np.concatenate([obs_space.high, act_space.high]).astype(dtype),
            dtype=dtype,
        )
        self._zero = np.zeros(act_space.shape, dtype=dtype)
        self._prev = self._zero

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._prev = self._zero
        return super().reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._prev = np.asarray(action, dtype=self._zero.dtype).reshape(self._zero.shape)
        return self.observation(obs), reward, terminated, truncated, info

    def observation(self, observation: Any) -> Any:
        return np.concatenate([observation, self._prev]).astype(self._zero.dtype)
