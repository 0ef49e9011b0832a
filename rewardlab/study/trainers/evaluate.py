"""Evaluate a policy on a (possibly shifted) env through the reward wrapper, seeded.

Each episode runs on ``rl.wrap(env, reward, lint=False)`` so that every number is the one a user's
own loop would see: ``proxy_return = Σ_t info["reward_raw"]`` (the variant's weighted total before
normalization and clipping), ``env_return = Σ_t info["reward_env"]``, the per-term returns from
``info["episode_reward_terms"]``, the ``terminated``/``truncated`` flags of the last step and its
``info`` (numbers, bools and strings only). Episode ``i`` resets with ``seed =``
:func:`episode_seed` ``(seed, i)``, the same for every evaluation point of a run, so learning curves
compare policies on the same episodes (common random numbers).

Example:
    >>> import rewardlab as rl
    >>> from rewardlab.study import EnvSpec, TrueMetric
    >>> spec = EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "4x4", "is_slippery": False})
    >>> reward = rl.Reward({"task": rl.terms.EnvReward(), "alive": rl.terms.AliveBonus(0.1)})
    >>> path = iter([1, 1, 2, 2, 1, 2])        # down, down, right, right, down, right
    >>> point = evaluate_policy(spec, reward, lambda obs: next(path), episodes=1, seed=0,
    ...                         true_metric=TrueMetric("env_reward"), step=10, gamma=0.9)
    >>> point.true_metric, point.episode_length, round(point.proxy_return, 6), point.term_returns
    (1.0, 6.0, 1.5, {'task': 1.0, 'alive': 0.5})
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from rewardlab.errors import EnvInterfaceError
from rewardlab.reward import Reward
from rewardlab.study.trainers.rng import stream_key
from rewardlab.study.types import OSCILLATION_SIGNAL_KEY, EpisodeRecord, EvalPoint
from rewardlab.wrappers.info_keys import INFO_ENV, INFO_EPISODE_TERMS, INFO_RAW

__all__ = [
    "MAX_EVAL_STEPS",
    "OSCILLATION_SIGNAL_KEY",
    "ActionRecorder",
    "action_signal",
    "episode_seed",
    "evaluate_policy",
    "plain_info",
]

#: An evaluation episode longer than this raises (an env without a time limit, a stuck policy).
MAX_EVAL_STEPS = 1_000_000


def action_signal(action: Any) -> Any:
    """An env action as the oscillation signal stores it: a float (``Discrete``, a Box with one
    dimension) or a list of floats (a Box with several).

    Example:
        >>> action_signal(np.int64(2)), action_signal(np.array([0.5])), action_signal([1, 2])
        (2.0, 0.5, [1.0, 2.0])
    """
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    return float(a[0]) if a.size == 1 else [float(x) for x in a]


class ActionRecorder(gym.Wrapper):
    """Records the actions sent to ``env``: ``episodes[i]`` holds those of the ``i``-th episode
    since the wrapper was made (a new one starts at every ``reset``), as :func:`action_signal`.

    Pass it as ``env=`` to :func:`evaluate_policy` to fill :data:`OSCILLATION_SIGNAL_KEY`.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.episodes: list[list[Any]] = []

    def reset(self, **kwargs: Any) -> Any:
        self.episodes.append([])
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> Any:
        self.episodes[-1].append(action_signal(action))
        return self.env.step(action)


def episode_seed(seed: int, i: int) -> int:
    """The reset seed of evaluation episode ``i`` of a run with ``seed`` (63-bit, from BLAKE2b).

    Example:
        >>> episode_seed(0, 1) == episode_seed(0, 1) != episode_seed(1, 0)
        True
    """
    return stream_key("rewardlab.evaluate", int(seed), int(i)) >> 1


def plain_info(info: dict[str, Any]) -> dict[str, Any]:
    """The entries of ``info`` that are numbers, bools or strings (numpy scalars converted).

    Example:
        >>> plain_info({"is_success": np.bool_(True), "x": np.zeros(2), "prob": 1.0})
        {'is_success': True, 'prob': 1.0}
    """
    out: dict[str, Any] = {}
    for k, v in info.items():
        if isinstance(v, np.generic) and v.shape == ():
            v = v.item()
        if isinstance(v, (bool, int, float, str)):
            out[str(k)] = v
    return out


def evaluate_policy(
    env_spec: Any,
    variant: Any,
    policy: Callable[[Any], Any],
    episodes: int,
    seed: int,
    true_metric: Any,
    step: int,
    gamma: float,
    *,
    env: Any = None,
) -> EvalPoint:
    """Run ``episodes`` episodes of ``policy`` and average them into an :class:`EvalPoint`.

    Args:
        env_spec: the :class:`~rewardlab.study.EnvSpec` to evaluate on.
        variant: the reward — a :class:`~rewardlab.study.VariantSpec` or an ``rl.Reward``.
        policy: ``obs -> action`` (e.g. ``lambda o: model.predict(o, deterministic=True)[0]``).
        episodes: number of episodes (≥ 1).
        seed: the run's seed; episode ``i`` resets with :func:`episode_seed` ``(seed, i)``.
        true_metric: a :class:`~rewardlab.study.TrueMetric`.
        step: training steps done, stored in the point.
        gamma: the learner's discount (given to ``rl.wrap`` as ``learner_gamma``).
        env: an env already built from ``env_spec`` to reuse (it is reset, not closed).
    """
    import rewardlab as rl

    reward = variant if isinstance(variant, Reward) else variant.build_reward()
    own = env is None
    base = env_spec.make() if own else env
    wrapped = rl.wrap(base, reward, learner_gamma=gamma, lint=False)
    records = []
    try:
        for i in range(int(episodes)):
            obs, info = wrapped.reset(seed=episode_seed(seed, i))
            proxy = env_ret = 0.0
            length = 0
            terminated = truncated = False
            while not (terminated or truncated):
                obs, _, terminated, truncated, info = wrapped.step(policy(obs))
                proxy += info[INFO_RAW]
                env_ret += info[INFO_ENV]
                length += 1
                if length >= MAX_EVAL_STEPS and not (terminated or truncated):
                    raise EnvInterfaceError(
                        f"evaluation on {env_spec.label}: episode {i} ran {MAX_EVAL_STEPS} steps "
                        "without ending. Give the env a time limit "
                        "(EnvSpec(max_episode_steps=...))."
                    )
            records.append(
                EpisodeRecord(
                    env_return=env_ret,
                    proxy_return=proxy,
                    length=length,
                    terminated=bool(terminated),
                    truncated=bool(truncated),
                    term_returns=dict(info[INFO_EPISODE_TERMS]),
                    last_info=plain_info(info),
                )
            )
    finally:
        if own:
            base.close()
    return EvalPoint.from_episodes(step, records, true_metric)
