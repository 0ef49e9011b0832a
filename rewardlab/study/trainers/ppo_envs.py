"""The training envs of a PPO batch: ``K`` runs × ``n_envs`` Gymnasium envs, one reward pipeline
per run.

Each run owns ``n_envs`` envs built by its :class:`~rewardlab.study.EnvSpec` and one
:class:`~rewardlab.pipeline.RewardPipeline` (its variant's reward, a fresh normalizer, its clip) —
the arithmetic every rewardlab wrapper runs — bound to those ``n_envs`` envs. A step of run ``k``:

1. each env steps with its action (a Box action clipped to the space's bounds here, and only
   here: the learner keeps the unclipped sample);
2. the pipeline scores the transitions ``(s, a, s', r_env, terminated, truncated, info)`` with
   ``s'`` the **real** final observation of an episode that ended and the ``info`` of that last
   step (SB3's list-of-dicts convention), so shaping sees truncation correctly;
3. envs whose episode ended are reset (SB3 ``DummyVecEnv``'s autoreset: the next observation is
   the reset one, the final one is returned separately for bootstrapping).

Sub-env ``i`` of a run with seed ``s`` is first reset with ``seed =``
``stream_key("rewardlab.ppo.env", s, i) >> 1`` and later without a seed (its own generator
continues), so a run's env randomness is its own, whatever else shares the batch.

Note:
    Gymnasium's native vector implementations (``CartPoleVectorEnv``, reached by
    ``gym.make_vec(..., vectorization_mode="vector_entry_point")``) are not used: they draw the
    initial states of all sub-envs from one shared generator, so a run's episodes would depend on
    which runs share its batch (and a resumed study would not reproduce), and they support only the
    NEXT_STEP autoreset, whose reset steps carry no transition. Plain envs keep every run a
    deterministic function of its task; the env steps are a small share of the time
    (``benchmarks/batched_ppo.py`` prints it).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from rewardlab.errors import ConfigError
from rewardlab.pipeline import RewardPipeline
from rewardlab.study.trainers.rng import stream_key
from rewardlab.transition import InfoView

__all__ = ["RunEnvs", "SpaceInfo", "env_seed", "space_info"]


def env_seed(seed: int, i: int) -> int:
    """The first reset seed of training sub-env ``i`` of a run with ``seed`` (63-bit)."""
    return stream_key("rewardlab.ppo.env", int(seed), int(i)) >> 1


class SpaceInfo:
    """What the networks need to know of an env's spaces.

    Attributes:
        obs_dim: flattened observation size (one-hot size for a ``Discrete`` observation).
        obs_discrete: the observation space is ``Discrete`` (encoded one-hot).
        n_actions: number of actions (``Discrete``) or action dimensions (``Box``).
        continuous: ``Box`` actions (diagonal Gaussian policy).
        low / high: the ``Box`` bounds (flattened), else None.
        action_shape: the ``Box`` shape (to reshape a flat action for the env).
    """

    def __init__(self, obs_space: gym.Space[Any], act_space: gym.Space[Any], where: str) -> None:
        from gymnasium import spaces

        if isinstance(obs_space, spaces.Box):
            self.obs_discrete = False
            self.obs_dim = int(np.prod(obs_space.shape)) if obs_space.shape else 1
        elif isinstance(obs_space, spaces.Discrete):
            self.obs_discrete = True
            self.obs_dim = int(obs_space.n)
            self._obs_start = int(obs_space.start)
        else:
            raise ConfigError(
                f"trainer 'ppo': {where} has observation space {obs_space}; the trainer supports "
                "Box and Discrete observations. Flatten it (gymnasium.wrappers.FlattenObservation "
                "in an env factory) or use trainer 'sb3' (MultiInputPolicy, CnnPolicy)."
            )
        if isinstance(act_space, spaces.Discrete):
            self.continuous = False
            self.n_actions = int(act_space.n)
            self.act_start = int(act_space.start)
            self.low = self.high = None
            self.action_shape: tuple[int, ...] = ()
        elif isinstance(act_space, spaces.Box):
            self.continuous = True
            self.action_shape = tuple(act_space.shape)
            self.n_actions = int(np.prod(act_space.shape)) if act_space.shape else 1
            self.low = np.asarray(act_space.low, dtype=np.float64).reshape(-1)
            self.high = np.asarray(act_space.high, dtype=np.float64).reshape(-1)
            self.act_dtype = act_space.dtype
            self.act_start = 0
        else:
            raise ConfigError(
                f"trainer 'ppo': {where} has action space {act_space}; the trainer supports "
                "Discrete and Box actions (MultiDiscrete, MultiBinary, Dict and Tuple are not). "
                "Use trainer 'sb3' or wrap the env to a Discrete or Box action space."
            )

    def encode(self, obs: list[Any]) -> np.ndarray:
        """A list of observations as a float32 array ``(len(obs), obs_dim)``."""
        if self.obs_discrete:
            idx = np.asarray(obs, dtype=np.int64) - self._obs_start
            out = np.zeros((len(obs), self.obs_dim), dtype=np.float32)
            out[np.arange(len(obs)), idx] = 1.0
            return out
        return np.asarray(obs, dtype=np.float32).reshape(len(obs), self.obs_dim)

    def to_env(self, action: np.ndarray) -> Any:
        """One sampled action as the env takes it (Box: clipped to the bounds and reshaped)."""
        if not self.continuous:
            return int(action) + self.act_start
        assert self.low is not None and self.high is not None
        a = np.clip(np.asarray(action, dtype=np.float64), self.low, self.high)
        return a.astype(self.act_dtype).reshape(self.action_shape)


def space_info(env: gym.Env[Any, Any], where: str) -> SpaceInfo:
    """:class:`SpaceInfo` of an env (raises :class:`ConfigError` for unsupported spaces)."""
    return SpaceInfo(env.observation_space, env.action_space, where)


class RunEnvs:
    """``K × n_envs`` envs and their reward pipelines (see the module docstring).

    Args:
        spec: the training env.
        pipelines: the reward pipelines, each with the runs it scores in ``groups``.
        groups: ``groups[j]`` — the runs (indices into ``seeds``) that ``pipelines[j]`` scores.
            A pipeline's state is per env except its normalizer's, so runs of one variant without
            a normalizer may share one (the numbers are those of one pipeline per run); a run
            with a normalizer needs its own.
        seeds: the runs' seeds.
        n_envs: envs per run.
        info: the spaces.

    Attributes:
        obs: the current observations, float32 ``(K, n_envs, obs_dim)``.
        episodes: per run, the finished training episodes ``{"step", "proxy_return",
            "env_return", "length", "term_returns"}`` (``step``: the run's env steps so far).
        steps: per run, env steps taken (``n_envs`` per step of a live run).
    """

    def __init__(
        self,
        spec: Any,
        pipelines: list[RewardPipeline],
        groups: list[list[int]],
        seeds: list[int],
        n_envs: int,
        info: SpaceInfo,
    ) -> None:
        self.info, self.n_envs = info, n_envs
        self.pipelines, self.groups = pipelines, groups
        k = len(seeds)
        self.envs = [[spec.make() for _ in range(n_envs)] for _ in seeds]
        self.raw_obs: list[list[Any]] = []
        for r, seed in enumerate(seeds):
            raw = [env.reset(seed=env_seed(seed, i))[0] for i, env in enumerate(self.envs[r])]
            self.raw_obs.append(raw)
        for pipe, runs in zip(pipelines, groups, strict=True):
            pipe.bind(len(runs) * n_envs)
        self.obs = np.stack([info.encode(raw) for raw in self.raw_obs])
        self.episodes: list[list[dict[str, Any]]] = [[] for _ in seeds]
        self.steps = [0] * k
        self._acc = np.zeros((3, k, n_envs))  # proxy, env return, length

    def step(
        self, actions: np.ndarray, alive: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[int, str]]:
        """Step every live run with its sampled actions ``(K, n_envs[, A])``.

        Returns ``(reward, terminated, truncated, final_obs, errors)``, arrays ``(K, n_envs)``
        (``final_obs`` ``(K, n_envs, obs_dim)``: the real final observations, the next ones where
        episodes go on), and ``{run: traceback}`` for runs whose env or reward raised (every run
        that shares the failing pipeline). :attr:`obs` becomes the observations the policy sees
        next (reset ones where an episode ended). Failed runs' envs are not stepped.
        """
        import traceback

        k, n, info = len(self.envs), self.n_envs, self.info
        reward = np.zeros((k, n))
        term = np.zeros((k, n), dtype=bool)
        trunc = np.zeros((k, n), dtype=bool)
        final = self.obs.copy()
        errors: dict[int, str] = {}
        for pipe, runs in zip(self.pipelines, self.groups, strict=True):
            live = [r for r in runs if alive[r]]
            if not live:
                continue
            rows = len(runs) * n
            prev = [o for r in runs for o in self.raw_obs[r]]
            nxt = list(prev)
            sent: list[Any] = [None] * rows
            env_r = np.zeros(rows)
            te = np.zeros(rows, dtype=bool)
            tr = np.zeros(rows, dtype=bool)
            infos: list[dict[str, Any]] = [{} for _ in range(rows)]
            valid = None if len(live) == len(runs) else np.repeat([alive[r] for r in runs], n)
            default = self._default_action()
            for j, r in enumerate(runs):
                for i in range(n):
                    row = j * n + i
                    if not alive[r] or r in errors:
                        sent[row] = default
                        continue
                    a = info.to_env(actions[r, i])
                    sent[row] = a
                    try:
                        o, rew, a_te, a_tr, inf = self.envs[r][i].step(a)
                    except Exception:
                        errors[r] = f"the env raised at env step {self.steps[r]}:\n" + (
                            traceback.format_exc()
                        )
                        continue
                    nxt[row], env_r[row], te[row], tr[row], infos[row] = o, rew, a_te, a_tr, inf
            if errors:
                valid = np.repeat([alive[r] and r not in errors for r in runs], n)
                if not valid.any():
                    continue
            try:
                out = pipe.step(
                    np.asarray(prev),
                    np.asarray(sent),
                    np.asarray(nxt),
                    env_r,
                    te,
                    tr,
                    InfoView(infos, "list", rows),
                    valid,
                )
            except Exception:
                err = "the reward raised:\n" + traceback.format_exc()
                for r in live:
                    errors.setdefault(r, err)
                continue
            for j, r in enumerate(runs):
                if not alive[r] or r in errors:
                    continue
                sl = slice(j * n, (j + 1) * n)
                self.steps[r] += n
                reward[r], term[r], trunc[r] = out.reward[sl], te[sl], tr[sl]
                acc = self._acc[:, r]
                acc[0] += out.raw[sl]
                acc[1] += env_r[sl]
                acc[2] += 1
                raw_next = nxt[sl]
                final[r] = info.encode(raw_next)
                done = te[sl] | tr[sl]
                if done.any():
                    for i in np.flatnonzero(done).tolist():
                        self.episodes[r].append(
                            {
                                "step": self.steps[r],
                                "proxy_return": float(acc[0, i]),
                                "env_return": float(acc[1, i]),
                                "length": int(acc[2, i]),
                                "term_returns": {
                                    name: float(v[j * n + i])
                                    for name, v in out.episode_terms.items()
                                },
                            }
                        )
                        acc[:, i] = 0.0
                        raw_next[i] = self.envs[r][i].reset()[0]
                    self.obs[r] = info.encode(raw_next)
                else:
                    self.obs[r] = final[r]
                self.raw_obs[r] = raw_next
        return reward, term, trunc, final, errors

    def _default_action(self) -> Any:
        """The action recorded for a failed run's rows (which the pipeline marks invalid)."""
        if not self.info.continuous:
            return self.info.act_start
        assert self.info.low is not None
        return np.zeros(self.info.action_shape, dtype=self.info.act_dtype)

    def close(self) -> None:
        """Close every env."""
        for envs in self.envs:
            for env in envs:
                env.close()
