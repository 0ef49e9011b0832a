"""The reward wrapper for a Stable-Baselines3 ``VecEnv`` (imports SB3; load it through rl.wrap).

SB3 VecEnvs reset finished sub-envs at once: the observation returned on the ending step is the
reset observation, the real final one is in ``info["terminal_observation"]``, and ``dones``
merges termination and truncation — SB3 marks truncation with ``info["TimeLimit.truncated"]``.
This wrapper separates them again (``terminated = done ∧ ¬TimeLimit.truncated``) so that
truncated episodes are shaped with the potential of their real final observation.

Each sub-env's info gains ``"reward_terms"``, ``"reward_env"``, ``"reward_raw"`` and, when its
episode ends, ``"episode_reward_terms"`` — :class:`rewardlab.sb3.RewardTermsCallback` sends the
latter to SB3's logger (TensorBoard shows ``reward_terms/<name>``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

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

__all__ = ["RewardVecEnv"]


class RewardVecEnv(PipelineAccess, VecEnvWrapper):
    """Replace an SB3 VecEnv's rewards by a :class:`~rewardlab.Reward`.

    Arguments are those of :class:`rewardlab.wrappers.RewardEnv`. Rewards are returned as
    float32, as SB3 expects. ``get_original_reward()`` returns the env's own last rewards, like
    SB3's ``VecNormalize``.
    """

    def __init__(
        self,
        venv: VecEnv,
        reward: Reward,
        *,
        normalize: Any = None,
        clip: tuple[float, float] | None = None,
        learner_gamma: float | None = None,
        lint: bool = True,
        obs_has_prev_action: bool = False,
        engine: str = "auto",
    ) -> None:
        super().__init__(venv)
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
        self._actions: Any = None
        self._original_reward = np.zeros(self.num_envs)

    def get_original_reward(self) -> np.ndarray:
        """The env's own rewards of the last step (before rewardlab)."""
        return self._original_reward.copy()

    def reset(self) -> Any:
        obs = self.venv.reset()
        self._obs = obs
        self.pipeline.reset(returns=True)  # as SB3's VecNormalize.reset zeroes its returns
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions
        self.venv.step_async(actions)

    def step_wait(self) -> Any:
        if self._obs is None:
            raise EnvInterfaceError("RewardVecEnv.step called before reset(); call reset() first.")
        obs, rewards, dones, infos = self.venv.step_wait()
        dones = np.asarray(dones, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        terminated = dones
        next_obs = obs
        if np.count_nonzero(dones):  # only then is there anything to read in the infos
            rows = np.flatnonzero(dones)
            for i in rows.tolist():
                truncated[i] = bool(infos[i].get("TimeLimit.truncated", False))
            terminated = dones & ~truncated
            missing = [int(i) for i in rows if "terminal_observation" not in infos[i]]
            if missing:
                raise EnvInterfaceError(
                    f"SB3 VecEnv ended episodes in sub-envs {missing} without "
                    "info['terminal_observation']; rewardlab needs the real final observation."
                )
            next_obs = take_rows(obs, rows, [infos[i]["terminal_observation"] for i in rows])
        env_reward = np.asarray(rewards, dtype=np.float64)
        out = self.pipeline.step(
            self._obs,
            self._actions,
            next_obs,
            env_reward,
            terminated,
            truncated,
            InfoView(infos, "list", self.num_envs),
        )
        self._obs = obs
        self._original_reward = env_reward
        # one tolist() per array, then plain Python per sub-env
        names = list(out.terms)
        per_env = list(zip(*(v.tolist() for v in out.terms.values()), strict=True))
        episode = (
            list(zip(*(v.tolist() for v in out.episode_terms.values()), strict=True))
            if out.episode_terms
            else None
        )
        for i, (info, env_r, raw, done) in enumerate(
            zip(infos, env_reward.tolist(), out.raw.tolist(), out.done.tolist(), strict=True)
        ):
            info[INFO_TERMS] = dict(zip(names, per_env[i], strict=True))
            info[INFO_ENV] = env_r
            info[INFO_RAW] = raw
            if done and episode is not None:
                info[INFO_EPISODE_TERMS] = dict(zip(names, episode[i], strict=True))
        return obs, out.reward.astype(np.float32), dones, infos
