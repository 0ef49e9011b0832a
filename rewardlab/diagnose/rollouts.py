"""Roll a policy out through :func:`rewardlab.wrap` and keep every step's reward signals.

A policy is ``None`` (uniform random over ``env.action_space``, seeded), a callable
``obs -> action``, or a model with ``predict(obs, deterministic=True) -> (action, state)`` (a
Stable-Baselines3 model, duck-typed: SB3 is never imported here).

Example:
    >>> import gymnasium as gym
    >>> import rewardlab as rl
    >>> eps = rollout(gym.make("CartPole-v1"), rl.Reward({"task": rl.terms.EnvReward()}),
    ...               policy=lambda obs: 0, episodes=2, seed=0)
    >>> [e.length for e in eps], eps[0].terms["task"][:3].tolist()
    ([11, 9], [1.0, 1.0, 1.0])
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from rewardlab.errors import EnvInterfaceError, InvalidParameterError
from rewardlab.reward import Reward

__all__ = ["EPISODE_STEP_GUARD", "Episode", "as_policy", "check_env", "rollout"]

#: An episode still running after this many steps (with ``max_steps=None``) is an error: the env
#: has no time limit, so pass ``max_steps``.
EPISODE_STEP_GUARD = 100_000


@dataclass(frozen=True)
class Episode:
    """One rolled-out episode; every array has one entry per step (length ``T``).

    Attributes:
        terms: ``{name: (T,) array}``, each term's *unweighted* value (``info["reward_terms"]``).
        env_reward: the env's own reward (``info["reward_env"]``).
        raw: the weighted total before normalization (``info["reward_raw"]``).
        reward: what the learner receives: the total after normalization (equal to ``raw`` when
            no normalizer is applied).
        terminated: whether the last step terminated the episode.
        truncated: whether it was truncated (by the env's time limit or by ``max_steps``).
        task: the task signal: the task term's values, or the env reward when the diagnosis has
            no task term (``task=None``).
        final_info: the ``info`` dict of the last step.
    """

    terms: dict[str, np.ndarray]
    task: np.ndarray
    env_reward: np.ndarray
    raw: np.ndarray
    reward: np.ndarray
    terminated: bool
    truncated: bool
    final_info: dict[str, Any] = field(default_factory=dict)

    @property
    def length(self) -> int:
        """``T``, the number of steps."""
        return int(self.raw.shape[0])


def check_env(env: Any, where: str = "rl.diagnose") -> gym.Env:
    """Return ``env`` if it is a single :class:`gymnasium.Env`; raise a clear error otherwise."""
    if isinstance(env, gym.vector.VectorEnv):
        raise EnvInterfaceError(
            f"{where}: expected a single gymnasium.Env, got the vector env {type(env).__name__} "
            f"with {env.num_envs} sub-envs. Diagnose one copy instead: pass gymnasium.make(ENV_ID) "
            "(the statistics are per episode, so one env gives the same answer)."
        )
    if not isinstance(env, gym.Env):
        raise EnvInterfaceError(
            f"{where}: expected a single gymnasium.Env, got {type(env).__name__} ({env!r}). "
            "Pass gymnasium.make(ENV_ID); SB3 VecEnvs and other env APIs are not accepted here."
        )
    return env


def as_policy(policy: Any, action_space: gym.Space, seed: int) -> tuple[Callable[[Any], Any], str]:
    """Turn ``policy`` into ``obs -> action``; returns it with a short description.

    ``None`` samples from a private copy of ``action_space`` seeded with ``seed`` (the env's own
    space, and its random state, are left untouched).

    Example:
        >>> act1, what = as_policy(None, gym.spaces.Discrete(3), seed=0)
        >>> act2, _ = as_policy(None, gym.spaces.Discrete(3), seed=0)
        >>> what, [int(act1(None)) for _ in range(4)] == [int(act2(None)) for _ in range(4)]
        ('uniform random', True)
    """
    if policy is None:
        space = copy.deepcopy(action_space)
        space.seed(seed)
        return (lambda obs: space.sample()), "uniform random"
    predict = getattr(policy, "predict", None)
    if callable(predict):
        return (lambda obs: predict(obs, deterministic=True)[0]), f"{type(policy).__name__}.predict"
    if callable(policy):
        name = getattr(policy, "__qualname__", None) or type(policy).__name__
        return policy, str(name)
    raise InvalidParameterError(
        f"rl.diagnose: policy must be None (uniform random), a callable obs -> action or a model "
        f"with .predict(obs, deterministic=True) (an SB3 model), got {type(policy).__name__} "
        f"({policy!r})."
    )


def rollout(
    env: gym.Env,
    reward: Reward,
    policy: Any = None,
    episodes: int = 100,
    seed: int = 0,
    *,
    normalize: Any = None,
    max_steps: int | None = None,
    task: str | None = "task",
) -> list[Episode]:
    """Run ``episodes`` episodes of ``policy`` in ``rl.wrap(env, reward, normalize=normalize)``.

    The first reset uses ``seed``; later resets continue the env's random stream, so the whole
    rollout is a function of ``seed``. ``normalize`` is used (and updated) as given: pass a copy
    to keep yours untouched. With ``max_steps``, an episode is cut after that many steps and
    recorded as truncated. ``task`` names the term recorded as :attr:`Episode.task` (None: the
    env reward).
    """
    from rewardlab.wrappers.wrap import wrap

    check_env(env)
    wrapped = wrap(env, reward, normalize=normalize, lint=False)
    act, _ = as_policy(policy, env.action_space, seed)
    limit = EPISODE_STEP_GUARD if max_steps is None else max_steps
    names = reward.names
    out: list[Episode] = []
    for ep in range(episodes):
        obs, info = wrapped.reset(seed=seed if ep == 0 else None)
        rows: list[list[float]] = []
        terminated = truncated = False
        while not (terminated or truncated):
            if len(rows) >= limit:
                if max_steps is None:
                    raise EnvInterfaceError(
                        f"rl.diagnose: episode {ep} is still running after {limit} steps; the env "
                        "seems to have no time limit. Pass max_steps= (or wrap it in "
                        "gymnasium.wrappers.TimeLimit)."
                    )
                truncated = True
                break
            obs, r, terminated, truncated, info = wrapped.step(act(obs))
            terms = info["reward_terms"]
            rows.append(
                [*(terms[k] for k in names), info["reward_env"], info["reward_raw"], float(r)]
            )
        m = np.asarray(rows, dtype=np.float64).reshape(-1, len(names) + 3)
        terms_ep = {k: m[:, i].copy() for i, k in enumerate(names)}
        out.append(
            Episode(
                terms=terms_ep,
                task=terms_ep[task] if task is not None else m[:, -3].copy(),
                env_reward=m[:, -3].copy(),
                raw=m[:, -2].copy(),
                reward=m[:, -1].copy(),
                terminated=bool(terminated),
                truncated=bool(truncated),
                final_info=dict(info),
            )
        )
    return out
