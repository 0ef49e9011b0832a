"""Small deterministic environments for the tests."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class ReplayEnv(gym.Env):
    """Replays a list of scripted episodes, one per reset, ignoring the actions.

    Each episode is a dict with ``obs`` (T+1 observations, shape (T+1, 2)), ``rewards`` (T,), and
    ``end`` ("terminated" or "truncated") marking how its last step ends. The observation is
    ``[value, episode index]``; the info of every step carries ``"is_success"`` on a terminating
    step and ``"clearance"`` = the value.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self, episodes: list[dict[str, Any]]) -> None:
        self.episodes = episodes
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
        self._ep = -1
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._ep = (self._ep + 1) % len(self.episodes)
        self._t = 0
        return self._obs(), {"clearance": float(self._obs()[0])}

    def _obs(self) -> np.ndarray:
        ep = self.episodes[self._ep]
        return np.array([ep["obs"][self._t], float(self._ep)])

    def step(self, action: Any):
        ep = self.episodes[self._ep]
        r = float(ep["rewards"][self._t])
        self._t += 1
        last = self._t == len(ep["rewards"])
        terminated = last and ep["end"] == "terminated"
        truncated = last and ep["end"] == "truncated"
        obs = self._obs()
        info = {"clearance": float(obs[0])}
        if terminated:
            info["is_success"] = True
        return obs, r, terminated, truncated, info


class DriftEnv(gym.Env):
    """A seeded 1-D drift task: x += a + noise; terminates when |x| > 2; truncated by TimeLimit.

    Observations ``[x, v]`` (v = last displacement); continuous actions in [-1, 1]. Episodes end
    by termination or by the TimeLimit wrapper that :func:`make_drift` adds.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(self) -> None:
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(2,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float64)
        self._x = 0.0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self._x = float(self.np_random.uniform(-0.5, 0.5))
        return np.array([self._x, 0.0]), {}

    def step(self, action: Any):
        a = float(np.asarray(action).reshape(-1)[0])
        dx = a + float(self.np_random.normal(0.0, 0.3))
        self._x += dx
        terminated = abs(self._x) > 2.0
        reward = 1.0 if terminated and self._x > 0 else -0.1
        info = {"is_success": bool(terminated and self._x > 0), "clearance": 2.0 - abs(self._x)}
        return np.array([self._x, dx]), reward, terminated, False, info


def make_drift(max_steps: int = 6) -> gym.Env:
    """A :class:`DriftEnv` with a time limit."""
    return gym.wrappers.TimeLimit(DriftEnv(), max_episode_steps=max_steps)
