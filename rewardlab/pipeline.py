"""The reward pipeline: terms → weighted total → normalization → clipping, per env.

This is the one implementation of the arithmetic behind every wrapper (Gymnasium ``Env``,
Gymnasium ``VectorEnv``, SB3 ``VecEnv``). Wrappers only move data in and out of
:meth:`RewardPipeline.step`.

Per step and env, in order:

1. the transition batch is built with the per-env episode step ``t``, the previous action and the
   ``valid`` mask (False on Gymnasium NEXT_STEP autoreset steps);
2. every term is evaluated (shaping terms use a per-env potential cache); ``raw = Σ w_i·term_i``;
3. non-finite values are handled by the reward's ``on_nonfinite`` policy;
4. ``normalized = normalizer.normalize(raw)`` if a normalizer is set;
5. ``reward = clip(normalized, low, high)`` if ``clip`` is set;
6. per-episode sums of every (unweighted) term are accumulated and reported when an episode ends
   (terminated or truncated), then the env's episode state is reset.

Example:
    >>> import numpy as np
    >>> import rewardlab as rl
    >>> from rewardlab.transition import InfoView
    >>> pipe = RewardPipeline(rl.Reward({"task": rl.terms.EnvReward()}), clip=(-1.0, 1.0))
    >>> pipe.bind(2)
    >>> z = np.zeros((2, 1))
    >>> out = pipe.step(z, z, z, np.array([3.0, -0.5]), np.array([True, False]),
    ...                 np.array([False, False]), InfoView({}, "vector", 2))
    >>> out.reward.tolist(), out.done.tolist(), out.episode_terms["task"].tolist()
    ([1.0, -0.5], [True, False], [3.0, -0.5])
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from rewardlab.checks import check_bounds
from rewardlab.errors import (
    EnvInterfaceError,
    InvalidParameterError,
    NonFiniteRewardError,
    NonFiniteRewardWarning,
)
from rewardlab.reward import Reward
from rewardlab.shaping.potential_shaping import PotentialCache, PotentialShaping
from rewardlab.terms.base import Term
from rewardlab.transition import InfoView, Transition

__all__ = ["RewardPipeline", "StepOutput"]


class StepOutput:
    """What one pipeline step returns (all arrays ``(N,)``).

    Attributes:
        reward: the reward handed to the learner (after normalization and clipping).
        raw: the weighted total ``Σ w_i·term_i`` before normalization and clipping.
        terms: ``{name: unweighted value}``.
        done: envs whose episode ended on this step (terminated or truncated, and valid).
        episode_terms: ``{name: sum over the episode}``; meaningful where ``done``.
    """

    __slots__ = ("done", "episode_terms", "raw", "reward", "terms")

    def __init__(
        self,
        reward: np.ndarray,
        raw: np.ndarray,
        terms: dict[str, np.ndarray],
        done: np.ndarray,
        episode_terms: dict[str, np.ndarray],
    ) -> None:
        self.reward = reward
        self.raw = raw
        self.terms = terms
        self.done = done
        self.episode_terms = episode_terms


class RewardPipeline:
    """Stateful per-env evaluation of a :class:`~rewardlab.Reward` (see the module docstring).

    Args:
        reward: the reward.
        normalize: an optional normalizer (``rl.ReturnScaling``, ``rl.RewardZScore``) with a
            ``normalize(reward, terminated, truncated, valid)`` method.
        clip: optional ``(low, high)``; applied last. Clipping saturates: values beyond a bound
            lose their ordering, and clipping after shaping breaks the invariance guarantee (the
            linter says so).
    """

    def __init__(
        self,
        reward: Reward,
        *,
        normalize: Any = None,
        clip: tuple[float, float] | None = None,
    ) -> None:
        if not isinstance(reward, Reward):
            raise InvalidParameterError(
                f"expected an rl.Reward, got {type(reward).__name__} ({reward!r}). Build one with "
                "rl.Reward({'task': rl.terms.EnvReward(), ...}) or rl.load_reward(path)."
            )
        if normalize is not None and not callable(getattr(normalize, "normalize", None)):
            raise InvalidParameterError(
                f"normalize must be a normalizer such as rl.ReturnScaling(gamma=0.99), got "
                f"{normalize!r}."
            )
        self.reward = reward
        self.normalizer = normalize
        # rewardlab's normalizers offer step(): normalize() minus the input checks this pipeline
        # has already made (float64 (N,), finite, bool flags).
        self._normalize = (
            None if normalize is None else getattr(normalize, "step", normalize.normalize)
        )
        self.clip = None if clip is None else check_bounds(clip, "clip")
        self._shaping = reward.shaping_terms()
        self._needs_prev = any(not term.markovian for term in reward.values())
        self._names = reward.names
        self.num_envs = 0
        self.global_step = 0
        self.nonfinite_count = 0

    def bind(self, num_envs: int) -> None:
        """Allocate per-env state for ``num_envs`` envs and start fresh episodes in all of them."""
        if not isinstance(num_envs, int) or num_envs < 1:
            raise InvalidParameterError(f"num_envs must be a positive int, got {num_envs!r}.")
        self.num_envs = num_envs
        self._t = np.zeros(num_envs, dtype=np.int64)
        self._prev_action: Any = None
        self._caches = {name: PotentialCache(num_envs) for name in self._shaping}
        self._sums = np.zeros((len(self.reward), num_envs))  # (K, N) per-episode term sums
        self._all_true = np.ones(num_envs, dtype=bool)

    def reset(self, mask: np.ndarray | None = None, *, returns: bool = False) -> None:
        """Start new episodes in the envs of ``mask`` (all envs if None).

        With ``returns=True`` (an explicit ``env.reset()``) the normalizer's return accumulator
        is zeroed for those envs too, if it has one (``reset_returns``). Episode ends seen by
        :meth:`step` need no such call: the normalizer resets its accumulator by its semantics.
        """
        if returns and self.normalizer is not None:
            reset_returns = getattr(self.normalizer, "reset_returns", None)
            if reset_returns is not None:
                reset_returns(mask)
        if self.num_envs == 0:
            raise EnvInterfaceError("RewardPipeline.reset called before bind(num_envs).")
        if mask is None:
            self._t[:] = 0
            self._sums[:] = 0.0
        else:
            self._t[mask] = 0
            self._sums[:, mask] = 0.0
        for c in self._caches.values():
            c.invalidate(mask)

    def _compute(self, name: str, term: Term, tr: Transition) -> np.ndarray:
        if name in self._caches:
            assert isinstance(term, PotentialShaping)
            f, _ = term.step(tr, self._caches[name])
            return f
        return term(tr)

    def step(
        self,
        obs: Any,
        action: Any,
        next_obs: Any,
        env_reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        infos: InfoView,
        valid: np.ndarray | None = None,
    ) -> StepOutput:
        """Evaluate one step of every env (arrays with a leading env axis of size ``num_envs``)."""
        n = self.num_envs
        if env_reward.shape != (n,):
            raise EnvInterfaceError(
                f"the env returned rewards of shape {env_reward.shape}; the pipeline is bound to "
                f"{n} envs."
            )
        all_valid = valid is None
        if valid is None:
            valid = self._all_true
        done = terminated | truncated
        any_done = bool(np.count_nonzero(done))  # count_nonzero: 4x cheaper than .any() here
        tr = Transition(
            obs,
            action,
            next_obs,
            env_reward,
            terminated,
            truncated,
            infos,
            self._t,
            self._prev_action,
            valid,
            all_valid=all_valid,
            any_terminated=any_done and bool(np.count_nonzero(terminated)),
        )
        raw, matrix = self.reward.evaluate_matrix(tr, self._compute)
        # NaN and ±inf in any term propagate into the weighted total
        if np.count_nonzero(np.isfinite(raw)) != n:
            raw, matrix = self._handle_nonfinite(raw, matrix, tr)
        reward = raw
        if self._normalize is not None:
            reward = self._normalize(raw, terminated, truncated, None if all_valid else valid)
        if self.clip is not None:
            reward = np.minimum(np.maximum(reward, self.clip[0]), self.clip[1])
        self._sums += matrix
        self.global_step += 1
        if self._needs_prev:
            self._prev_action = np.array(action, dtype=np.float64, copy=True)
        if all_valid:
            self._t = self._t + 1
        else:
            done = done & valid
            any_done = bool(np.count_nonzero(done))
            self._t = np.where(valid, self._t + 1, 0)
        names = self._names
        if any_done:
            episode = dict(zip(names, self._sums.copy(), strict=True))
            self.reset(done)
        else:
            episode = {}
        return StepOutput(reward, raw, dict(zip(names, matrix, strict=True)), done, episode)

    def _handle_nonfinite(
        self, raw: np.ndarray, matrix: np.ndarray, tr: Transition
    ) -> tuple[np.ndarray, np.ndarray]:
        policy = self.reward.on_nonfinite
        finite = np.isfinite(matrix)
        bad_rows = np.flatnonzero(~finite.all(axis=1))
        if bad_rows.size:
            k = int(bad_rows[0])
            name, i = self._names[k], int(np.argmax(~finite[k]))
            value = float(matrix[k, i])
        else:  # finite terms whose weighted sum is not finite (overflow)
            name, i = "<weighted total>", int(np.argmax(~np.isfinite(raw)))
            value = float(raw[i])
        where = (
            f"term {name!r} returned {value!r} for env {i} at step {self.global_step} "
            f"(episode step {int(tr.t[i])})"
        )
        if name in self._shaping:
            where += (
                " — the potential is non-finite at s or s' (it must be finite at every "
                "non-terminal state)"
            )
        if policy == "raise":
            raise NonFiniteRewardError(
                f"{where}. Fix the term (guard divisions, clip logs), or build the Reward with "
                "on_nonfinite='warn' or 'zero' to replace such values by 0."
            )
        self.nonfinite_count += 1
        if policy == "warn":
            warnings.warn(f"{where}; replaced by 0.", NonFiniteRewardWarning, stacklevel=4)
        matrix = np.where(finite, matrix, 0.0)
        wvec = np.array([self.reward.weights[k] for k in self._names])
        return wvec @ matrix, matrix
