"""``rl.diagnose``: is this reward too sparse, too dense, or badly scaled for this env?"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from rewardlab.checks import check_gamma
from rewardlab.diagnose.diagnosis import (
    CreditWindow,
    Diagnosis,
    Horizon,
    ReturnScale,
    SuccessRate,
    TermStats,
)
from rewardlab.diagnose.recommend import DENSE_FRACTION, recommend
from rewardlab.diagnose.rollouts import Episode, as_policy, check_env, rollout
from rewardlab.diagnose.stats import (
    Distribution,
    discounted_returns_to_go,
    gaps_between_nonzero,
    mode_and_informative_fraction,
    nonzero,
)
from rewardlab.errors import InvalidParameterError, UnknownTermError
from rewardlab.reward import Reward
from rewardlab.stats.proportions import wilson_interval

__all__ = ["DEFAULT_SUCCESS_CRITERION", "default_success", "diagnose"]

DEFAULT_SUCCESS_CRITERION = (
    "info['is_success'] if reported, else terminated with a final task reward > 0 and > all earlier"
)


def default_success(episode: Episode) -> bool:
    """The default success criterion (:data:`DEFAULT_SUCCESS_CRITERION`).

    * If the last step's ``info`` has ``"is_success"`` (SB3 and Gymnasium-Robotics convention):
      ``bool(info["is_success"])``.
    * Otherwise: the episode *terminated* (truncation is never success) and its final task
      reward ``r_T`` is positive and larger than every earlier ``r_t`` — a goal bonus. The second
      half keeps a per-step reward that happens to end an episode (CartPole's +1 on the step it
      falls) from counting as success.

    Example:
        >>> import numpy as np
        >>> ep = lambda r, term: Episode({}, np.array(r), np.array(r), np.array(r), np.array(r),
        ...                              term, not term)
        >>> default_success(ep([0.0, 0.0, 1.0], True)), default_success(ep([1.0, 1.0], True))
        (True, False)
        >>> default_success(ep([0.0, 1.0], False))
        False
    """
    if "is_success" in episode.final_info:
        return bool(episode.final_info["is_success"])
    if not episode.terminated or episode.truncated or episode.length == 0:
        return False
    last = float(episode.task[-1])
    earlier = float(episode.task[:-1].max()) if episode.length > 1 else -math.inf
    return last > 0.0 and last > earlier


def frozen_replay(normalizer: Any, episodes: list[Episode]) -> list[np.ndarray]:
    """Each episode's raw total, normalized by a frozen copy of ``normalizer`` (final statistics).

    This is the steady-state scale: what the critic sees once the statistics have settled, without
    the warm-up of the first steps (a running std that starts near 0 can divide early rewards by
    a tiny number). The copy's return accumulator restarts at each episode (``reset_returns``);
    the episode's last step carries its ``terminated`` / ``truncated`` flag. A normalizer with no
    ``freeze()`` gives back the rewards received during the rollout.

    Example:
        >>> import numpy as np
        >>> from rewardlab.normalize import ReturnScaling
        >>> rs = ReturnScaling(gamma=0.9)
        >>> _ = rs.normalize(np.array([2.0]), np.array([True]), np.array([False]))
        >>> ep = Episode({}, np.ones(2), np.ones(2), np.array([1.0, -2.0]), np.ones(2), True, False)
        >>> [np.round(x * rs.scale, 9).tolist() for x in frozen_replay(rs, [ep])]
        [[1.0, -2.0]]
        >>> rs.stats.count  # the normalizer passed in is not updated
        1.0001
    """
    if not callable(getattr(normalizer, "freeze", None)):
        return [e.reward for e in episodes]
    frozen = copy.deepcopy(normalizer)
    frozen.freeze()
    reset = getattr(frozen, "reset_returns", None)
    out = []
    for e in episodes:
        if callable(reset) and getattr(frozen, "accumulator", None) is not None:
            reset()
        done = np.zeros(e.length, dtype=bool)
        term, trunc = done.copy(), done.copy()
        term[-1], trunc[-1] = e.terminated, e.truncated
        out.append(
            np.array(
                [
                    float(frozen.normalize(e.raw[t : t + 1], term[t : t + 1], trunc[t : t + 1])[0])
                    for t in range(e.length)
                ]
            )
        )
    return out


def _describe_normalizer(n: Any) -> str:
    gamma = getattr(n, "gamma", None)
    return type(n).__name__ + (f"(gamma={gamma:g})" if isinstance(gamma, float) else "")


def _env_name(env: Any) -> str:
    spec = getattr(env, "spec", None)
    return str(spec.id) if spec is not None and getattr(spec, "id", None) else type(env).__name__


def diagnose(
    env: Any,
    reward: Reward,
    policy: Any = None,
    episodes: int = 100,
    seed: int = 0,
    *,
    gamma: float = 0.99,
    normalize: Any = None,
    task: str | None = "task",
    max_steps: int | None = None,
    success: Callable[[Episode], bool] | None = None,
) -> Diagnosis:
    """Roll out ``policy`` with ``reward``: is the reward sparse, dense, well scaled?

    The policy acts in ``rl.wrap(env, reward, normalize=...)`` for ``episodes`` episodes (first
    reset seeded with ``seed``). The :class:`Diagnosis` reports:

    * per term: mean, std, min, max and fraction of non-zero steps of the unweighted per-step
      value, and its share of the absolute return ``Σ_t|w_i x_{i,t}| / Σ_j Σ_t|w_j x_{j,t}|``;
    * the success rate with a Wilson 95 % interval (:func:`~rewardlab.stats.
      wilson_interval`; Wilson, 1927), by ``success(episode)`` or :func:`default_success`;
    * the episode-length distribution; the effective horizon ``H = 1/(1−γ)`` against the mean
      length ``L`` (and ``γ^L``);
    * the credit window: steps between non-zero task rewards, and the fraction of episodes with
      none;
    * the return scale a critic sees: the std of the discounted return-to-go of the raw total and
      of the normalized reward, normalized by ``normalize`` or, if None, a fresh
      ``rl.ReturnScaling(gamma)`` (a copy is used: the normalizer passed in is not updated);
    * a recommendation ``"sparse" | "dense" | "hybrid"`` with the rule and its numbers: the rule set
      and what each label means are in :mod:`rewardlab.diagnose.recommend`. In short, with the
      *signal* = the task term plus potential-based shaping terms: signal non-zero on ≥ 50 % of
      steps ⇒ ``"dense"`` (keep it); else random success ≥ 10 % and median gap ≤ H ⇒ ``"sparse"``
      (the task reward alone is enough); else ⇒ ``"hybrid"`` (add potential-based shaping);
    * the linter's findings, ``rl.lint(reward, learner_gamma=gamma, normalize=normalize)``.

    Args:
        env: a single :class:`gymnasium.Env` (vector envs and SB3 VecEnvs raise
            :class:`~rewardlab.errors.EnvInterfaceError`: diagnose one copy, ``gym.make(id)``).
            It is reset and stepped, not closed.
        reward: the :class:`rl.Reward <rewardlab.Reward>` to diagnose.
        policy: None (uniform random over ``env.action_space``, seeded by ``seed``), a callable
            ``obs -> action``, or a model with ``predict(obs, deterministic=True)`` (SB3).
        episodes: number of episodes, ≥ 1.
        seed: seeds the env's first reset and the random policy.
        gamma: the learner's discount, in [0, 1].
        normalize: the normalizer the learner will use (default: ``rl.ReturnScaling(gamma)`` for
            the "after" scale only; the linter then sees none).
        task: the name of the task term; None uses the env's own reward as the task signal.
        max_steps: cut episodes after this many steps (recorded as truncated). None relies on the
            env's time limit.
        success: ``success(episode) -> bool`` on an :class:`~rewardlab.diagnose.rollouts.Episode`,
            replacing :func:`default_success`.

    Example:
        >>> import gymnasium as gym
        >>> import rewardlab as rl
        >>> d = rl.diagnose(gym.make("CartPole-v1"), rl.Reward({"task": rl.terms.EnvReward()}),
        ...                 episodes=20, seed=0)
        >>> d.recommendation, d.rule, d.terms["task"].nonzero_fraction
        ('dense', 'rule 1: dense signal', 1.0)
    """
    from rewardlab.lint import lint
    from rewardlab.normalize import ReturnScaling

    where = "rl.diagnose"
    check_env(env, where)
    if not isinstance(reward, Reward):
        raise InvalidParameterError(
            f"{where}: reward must be an rl.Reward, got {type(reward).__name__} ({reward!r}). "
            "Example: rl.Reward({'task': rl.terms.EnvReward()})."
        )
    for name, value, low in (("episodes", episodes, 1), ("seed", seed, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise InvalidParameterError(
                f"{where}: {name} must be an integer ≥ {low}, got {value!r}."
            )
    if max_steps is not None and (
        isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1
    ):
        raise InvalidParameterError(
            f"{where}: max_steps must be None or an integer ≥ 1, got {max_steps!r}."
        )
    gamma = check_gamma(gamma, f"{where} gamma")
    if task is not None and task not in reward:
        raise UnknownTermError(
            f"{where}: task={task!r} is not a term of the reward; the terms are {reward.names}. "
            "Pass task=<the task term's name>, or task=None to use the env's own reward."
        )
    if success is not None and not callable(success):
        raise InvalidParameterError(
            f"{where}: success must be a callable episode -> bool, got {success!r}."
        )
    normalizer = copy.deepcopy(normalize) if normalize is not None else ReturnScaling(gamma)
    _, policy_name = as_policy(policy, env.action_space, seed)
    eps = rollout(
        env,
        reward,
        policy,
        int(episodes),
        int(seed),
        normalize=normalizer,
        max_steps=max_steps,
        task=task,
    )

    names = reward.names
    weights = reward.weights
    values = {k: np.concatenate([e.terms[k] for e in eps]) for k in names}
    n_steps = int(sum(e.length for e in eps))
    abs_sum = {k: float(np.abs(weights[k] * values[k]).sum()) for k in names}
    total_abs = sum(abs_sum.values())
    nz = {k: nonzero(values[k]) for k in names}
    terms = {
        k: TermStats(
            weight=weights[k],
            mean=float(values[k].mean()),
            std=float(values[k].std()),
            min=float(values[k].min()),
            max=float(values[k].max()),
            nonzero_fraction=float(nz[k].mean()),
            abs_share=abs_sum[k] / total_abs if total_abs > 0 else math.nan,
            episode_return_mean=float(np.mean([weights[k] * e.terms[k].sum() for e in eps])),
        )
        for k in names
    }

    judge = success if success is not None else default_success
    k_success = int(sum(bool(judge(e)) for e in eps))
    lo, hi = wilson_interval(k_success, len(eps))
    success_rate = SuccessRate(
        successes=k_success,
        episodes=len(eps),
        rate=k_success / len(eps),
        low=lo,
        high=hi,
        confidence=0.95,
        criterion="custom success()" if success is not None else DEFAULT_SUCCESS_CRITERION,
    )

    truncated_fraction = float(np.mean([e.truncated for e in eps]))
    lengths = np.array([e.length for e in eps], dtype=np.float64)
    length_dist = Distribution.of(lengths)
    h = math.inf if gamma >= 1.0 else 1.0 / (1.0 - gamma)
    horizon = Horizon(
        gamma=gamma,
        effective_horizon=h,
        mean_length=length_dist.mean,
        ratio=length_dist.mean / h,
        discount_at_mean_length=gamma**length_dist.mean,
    )

    gaps = [gaps_between_nonzero(e.task) for e in eps]
    task_values = np.concatenate([e.task for e in eps])
    credit = CreditWindow(
        gaps=Distribution.of(np.concatenate(gaps)),
        fraction_episodes_without=float(np.mean([g.size == 0 for g in gaps])),
        task_nonzero_fraction=float(nonzero(task_values).mean()),
    )

    def rtg_std(series: list[np.ndarray]) -> tuple[float, float]:
        g = [discounted_returns_to_go(x, gamma) for x in series]
        return float(np.concatenate(g).std()), float(np.std([x[0] for x in g]))

    raw_std, raw_ep_std = rtg_std([e.raw for e in eps])
    norm_std, norm_ep_std = rtg_std(frozen_replay(normalizer, eps))
    online_std, _ = rtg_std([e.reward for e in eps])
    scale = getattr(normalizer, "scale", None)
    return_scale = ReturnScale(
        raw_std=raw_std,
        raw_episode_std=raw_ep_std,
        normalized_std=norm_std,
        normalized_episode_std=norm_ep_std,
        normalized_online_std=online_std,
        normalizer=("" if normalize is not None else "default ") + _describe_normalizer(normalizer),
        final_scale=float(scale) if isinstance(scale, (int, float)) else None,
    )

    shaping = [k for k in reward.shaping_terms() if weights[k] != 0.0]
    signal_terms = ([task] if task is not None else ["env reward"]) + [
        k for k in shaping if k != task
    ]
    signal_mask = nonzero(task_values)
    for k in shaping:
        signal_mask = signal_mask | nz[k]
    signal_fraction = float(signal_mask.mean())
    signal_values = np.asarray(task_values, dtype=np.float64)
    for k in shaping:
        if k != task:
            signal_values = signal_values + weights[k] * values[k]
    mode, informative = mode_and_informative_fraction(signal_values)
    other_dense = {
        k: terms[k].nonzero_fraction
        for k in names
        if k != task
        and k not in shaping
        and weights[k] != 0.0
        and terms[k].nonzero_fraction >= DENSE_FRACTION
    }
    rec = recommend(
        signal_fraction=signal_fraction,
        task_fraction=credit.task_nonzero_fraction,
        success_rate=success_rate.rate,
        success_ci=(lo, hi),
        episodes=len(eps),
        mean_length=length_dist.mean,
        median_gap=credit.gaps.median if credit.gaps.n else math.inf,
        fraction_without=credit.fraction_episodes_without,
        gamma=gamma,
        truncated_fraction=truncated_fraction,
        task=task if task is not None else "env reward",
        signal_terms=signal_terms,
        other_dense=other_dense,
        shaping_fraction={k: terms[k].nonzero_fraction for k in shaping},
        informative_fraction=informative,
        constant_value=mode,
        random_policy=policy is None,
    )
    return Diagnosis(
        env=_env_name(env),
        policy=policy_name,
        episodes=len(eps),
        steps=n_steps,
        seed=int(seed),
        gamma=gamma,
        task=task,
        signal_terms=tuple(signal_terms),
        signal_nonzero_fraction=signal_fraction,
        terms=terms,
        success=success_rate,
        episode_length=length_dist,
        truncated_fraction=truncated_fraction,
        horizon=horizon,
        credit_window=credit,
        return_scale=return_scale,
        recommendation=rec.label,
        rule=rec.rule,
        reasons=rec.reasons,
        lint=lint(reward, learner_gamma=gamma, normalize=normalize),
    )
