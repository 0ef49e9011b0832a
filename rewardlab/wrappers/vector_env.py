"""The reward wrapper for a Gymnasium ``VectorEnv``, in every autoreset mode.

* ``NEXT_STEP`` (Gymnasium's default): the step that ends an episode returns the real final
  observation; the *next* step of that sub-env is a reset step with no transition — it gets no
  reward, no shaping and does not touch the normalizer's statistics.
* ``SAME_STEP``: the ending step returns the reset observation; the real final observation is in
  ``info["final_obs"]`` and the last info in ``info["final_info"]``. Terms see those.
* ``DISABLED``: the caller resets finished sub-envs with ``reset(options={"reset_mask": m})``.

Per-step values are in ``info["reward_terms"]`` (``{name: (N,) array}``), ``info["reward_env"]``
and ``info["reward_raw"]``; per-episode sums in ``info["episode_reward_terms"]`` with the boolean
mask ``info["_episode_reward_terms"]`` of the sub-envs whose episode ended (Gymnasium's vector
info convention).

Example:
    >>> import gymnasium as gym
    >>> import rewardlab as rl
    >>> envs = gym.make_vec("CartPole-v1", num_envs=3, vectorization_mode="sync")
    >>> envs = VectorRewardEnv(envs, rl.Reward({"task": rl.terms.EnvReward()}), lint=False)
    >>> _ = envs.reset(seed=0)
    >>> obs, r, terminated, truncated, info = envs.step(envs.action_space.sample())
    >>> r.tolist(), info["reward_terms"]["task"].tolist()
    ([1.0, 1.0, 1.0], [1.0, 1.0, 1.0])
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv

from rewardlab.errors import EnvInterfaceError
from rewardlab.reward import Reward
from rewardlab.transition import InfoView, take_rows
from rewardlab.wrappers.base import (
    INFO_ENV,
    INFO_EPISODE_TERMS,
    INFO_RAW,
    INFO_TERMS,
    PipelineAccess,
    build_pipeline,
)

__all__ = ["VectorRewardEnv", "autoreset_mode"]

_BOOL = np.dtype(np.bool_)


def autoreset_mode(env: VectorEnv) -> AutoresetMode:
    """The autoreset mode a vector env declares (``NEXT_STEP`` when it declares none)."""
    mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
    if isinstance(mode, str):
        try:
            return AutoresetMode(mode)
        except ValueError:
            raise EnvInterfaceError(
                f"unknown autoreset_mode {mode!r} in the vector env's metadata; expected one of "
                f"{[m.value for m in AutoresetMode]}."
            ) from None
    return AutoresetMode(mode)


def _row(batch: Any, i: int) -> Any:
    if isinstance(batch, Mapping):
        return {k: _row(v, i) for k, v in batch.items()}
    return batch[i]


class VectorRewardEnv(PipelineAccess, gym.vector.VectorWrapper):
    """Replace a vector env's rewards by a :class:`~rewardlab.Reward` (see the module docstring).

    Arguments are those of :class:`rewardlab.wrappers.RewardEnv`.
    """

    def __init__(
        self,
        env: VectorEnv,
        reward: Reward,
        *,
        normalize: Any = None,
        clip: tuple[float, float] | None = None,
        learner_gamma: float | None = None,
        lint: bool = True,
        obs_has_prev_action: bool = False,
        engine: str = "auto",
    ) -> None:
        super().__init__(env)
        self.mode = autoreset_mode(env)
        self.pipeline = build_pipeline(
            reward,
            normalize=normalize,
            clip=clip,
            learner_gamma=learner_gamma,
            lint=lint,
            obs_has_prev_action=obs_has_prev_action,
            engine=engine,
        )
        self.pipeline.bind(self.num_envs)
        self._obs: Any = None
        # NEXT_STEP: True where the next step of a sub-env is its reset step (no transition)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._lane_mode = self.mode is not AutoresetMode.SAME_STEP
        self._track = self._autoreset if self.mode is AutoresetMode.NEXT_STEP else None

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)  # type: ignore[arg-type]
        mask = None if options is None else options.get("reset_mask")
        if mask is not None:
            mask = np.asarray(mask, dtype=bool)
            self._autoreset[mask] = False
        else:
            self._autoreset[:] = False
        self._obs = obs
        # Gymnasium's vector NormalizeReward and SB3's VecNormalize zero the accumulators here.
        self.pipeline.reset(mask, returns=True)
        return obs, info

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        if self._obs is None:
            raise EnvInterfaceError(
                "VectorRewardEnv.step called before reset(); call envs.reset() first."
            )
        obs, env_reward, terminated, truncated, info = self.env.step(actions)
        if type(terminated) is not np.ndarray or terminated.dtype is not _BOOL:
            terminated = np.asarray(terminated, dtype=bool)
        if type(truncated) is not np.ndarray or truncated.dtype is not _BOOL:
            truncated = np.asarray(truncated, dtype=bool)
        if self._lane_mode:  # NEXT_STEP or DISABLED: the pipeline's lean lane, where it applies
            lean = self.pipeline.step_vector(
                self._obs, actions, obs, env_reward, terminated, truncated, info, self._track
            )
            if lean is not None:
                reward, raw, terms, env_r, done, episode = lean
                self._obs = obs
                _set_info(info, terms, env_r, raw, episode, done)
                return obs, reward, terminated, truncated, info
        n = self.num_envs
        valid = None
        next_obs = obs
        view = InfoView(info, "vector", n)
        if self.mode == AutoresetMode.NEXT_STEP:
            if np.count_nonzero(self._autoreset):
                valid = ~self._autoreset
            np.logical_or(terminated, truncated, out=self._autoreset)  # in place: the lane's too
        elif self.mode == AutoresetMode.SAME_STEP:
            done = terminated | truncated
            if done.any():
                rows = np.flatnonzero(done)
                if "final_obs" not in info:
                    raise EnvInterfaceError(
                        f"vector env in SAME_STEP autoreset mode ended episodes in sub-envs "
                        f"{rows.tolist()} without info['final_obs']; rewardlab needs the real "
                        "final observation to shape truncated episodes correctly."
                    )
                final = info["final_obs"]
                next_obs = take_rows(obs, rows, [_row(final, int(i)) for i in rows])
                if "final_info" in info:
                    view = InfoView(info, "vector", n, info["final_info"], done)
        env_r = np.asarray(env_reward, dtype=np.float64)
        if env_r is env_reward:  # no conversion made a copy: keep the raw signal apart
            env_r = env_r.copy()
        out = self.pipeline.step(
            self._obs, actions, next_obs, env_r, terminated, truncated, view, valid
        )
        self._obs = obs
        _set_info(info, out.terms, env_r, out.raw, out.episode_terms, out.done)
        return obs, out.reward, terminated, truncated, info


def _set_info(
    info: dict[str, Any],
    terms: dict[str, np.ndarray],
    env_reward: np.ndarray,
    raw: np.ndarray,
    episode: dict[str, np.ndarray],
    done: np.ndarray | None,
) -> None:
    """Write a step's values into the vector env's info dict (the keys of the module docstring);
    the episode keys only when an episode ended (``episode`` not empty)."""
    info[INFO_TERMS] = terms
    info[INFO_ENV] = env_reward
    info[INFO_RAW] = raw
    if episode:
        info[INFO_EPISODE_TERMS] = episode
        info["_" + INFO_EPISODE_TERMS] = done
