"""The reward pipeline: terms → weighted total → normalization → clipping, per env.

This is the one implementation of the arithmetic behind every wrapper (Gymnasium ``Env``,
Gymnasium ``VectorEnv``, SB3 ``VecEnv``). Wrappers only move data in and out of
:meth:`RewardPipeline.step` (a batch of ``N`` envs, NumPy arrays) or, for a single env,
:meth:`RewardPipeline.step_single` (the same steps on Python scalars: two loop shapes over one
definition of each formula — the terms, :func:`~rewardlab.shaping.shaping_reward`, the
normalizer's update — with the same state, so both give the same numbers; tested). With numba
installed (extra ``fast``), :meth:`RewardPipeline.step` runs the batch as one compiled kernel
call (:mod:`rewardlab.pipeline_fused`: steps 2–6 below for the built-in terms and
:class:`~rewardlab.ReturnScaling`, on the same scalar formulas; ``engine="numpy"`` opts out), and
a Gymnasium vector wrapper whose terms are all built in calls :meth:`RewardPipeline.step_vector`,
the same kernel with the autoreset mask kept inside it.

Per step and env, in order:

1. the transition batch is built with the per-env episode step ``t``, the previous action and the
   ``valid`` mask (False on Gymnasium NEXT_STEP autoreset steps);
2. every term is evaluated (shaping terms use a per-env potential cache); ``raw = Σ w_i·term_i``;
   an exception inside a term or its potential is re-raised as a rewardlab error naming the
   term, the env (or the batch) and the episode step, chained to the original;
3. non-finite values are handled by the reward's ``on_nonfinite`` policy;
4. ``normalized = normalizer.normalize(raw)`` if a normalizer is set (any object with the
   :class:`~rewardlab.normalize.Normalizer` protocol; its output is checked for shape and
   finiteness);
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

import math
import operator
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from rewardlab.checks import check_bounds
from rewardlab.errors import (
    EnvInterfaceError,
    InvalidParameterError,
    NonFiniteRewardError,
    NonFiniteRewardWarning,
    TermShapeError,
    require_extra,
)
from rewardlab.normalize import Normalizer, ReturnScaling, RewardZScore
from rewardlab.pipeline_fused import FusedStep, LeanOutput, fusable
from rewardlab.reward import Reward, report_term_failure
from rewardlab.shaping.potential_shaping import PotentialCache, PotentialShaping
from rewardlab.terms.auxiliary import ActionCost
from rewardlab.terms.base import Term
from rewardlab.terms.task import EnvReward
from rewardlab.transition import (
    FALSE1,
    TRUE1,
    InfoView,
    Transition,
    as_float_array,
    step_index1,
)

__all__ = ["ENGINES", "RewardPipeline", "StepOutput"]

#: Accepted values of ``RewardPipeline(engine=...)``.
ENGINES = ("auto", "numba", "numpy")

# how step_single evaluates a term (see RewardPipeline.bind)
_GENERIC, _ENV_REWARD, _SHAPING, _ACTION_TABLE = 0, 1, 2, 3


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
        normalize: an optional normalizer: ``rl.ReturnScaling``, ``rl.RewardZScore``, or any
            object with the :class:`~rewardlab.normalize.Normalizer` protocol
            (``normalize(reward, terminated, truncated, valid)`` and ``reset_returns(mask)``).
        clip: optional ``(low, high)``; applied last. Clipping saturates: values beyond a bound
            lose their ordering, and clipping after shaping breaks the invariance guarantee (the
            linter says so).
        engine: how :meth:`step` runs a batch: ``"auto"`` (default: the fused numba kernel of
            :mod:`rewardlab.pipeline_fused` when numba is installed and the normalizer is None or
            a float64 :class:`~rewardlab.ReturnScaling`, else NumPy), ``"numba"`` (the same, but
            numba must be installed: extra ``fast``) or ``"numpy"``. Same numbers either way
            (to rounding; tested).
    """

    def __init__(
        self,
        reward: Reward,
        *,
        normalize: Normalizer | None = None,
        clip: tuple[float, float] | None = None,
        engine: str = "auto",
    ) -> None:
        if engine not in ENGINES:
            raise InvalidParameterError(
                f"RewardPipeline: engine must be one of {ENGINES}, got {engine!r}."
            )
        if not isinstance(reward, Reward):
            raise InvalidParameterError(
                f"expected an rl.Reward, got {type(reward).__name__} ({reward!r}). Build one with "
                "rl.Reward({'task': rl.terms.EnvReward(), ...}) or rl.load_reward(path)."
            )
        if normalize is not None and not isinstance(normalize, Normalizer):
            wanted = ("normalize", "reset_returns")
            missing = [m for m in wanted if not callable(getattr(normalize, m, None))]
            raise InvalidParameterError(
                f"normalize must be a normalizer such as rl.ReturnScaling(gamma=0.99), got "
                f"{normalize!r}, which lacks {' and '.join(missing)}. A normalizer of your own "
                "needs normalize(reward, terminated, truncated, valid=None) -> (N,) array and "
                "reset_returns(mask=None) (see rewardlab.normalize.Normalizer)."
            )
        self.reward = reward
        self.normalizer = normalize
        # rewardlab's normalizers offer step() and step_one(): normalize() minus the input checks
        # this pipeline has already made (float64 (N,), finite, bool flags).
        self._own_norm: ReturnScaling | RewardZScore | None = (
            normalize if isinstance(normalize, (ReturnScaling, RewardZScore)) else None
        )
        self._clip = None if clip is None else check_bounds(clip, "clip")
        self._shaping = reward.shaping_terms()
        self._needs_prev = any(not term.markovian for term in reward.values())
        self._names = reward.names
        self._weights = [reward.weights[name] for name in self._names]
        self.num_envs = 0
        self.global_step = 0
        self.nonfinite_count = 0
        self.engine = engine
        if engine == "numba":
            require_extra("numba", "fast", "the reward pipeline's fused step (engine='numba')")
        self._fused: FusedStep | None = None
        self._fuse = False
        self._lean = False  # whether step_vector's lane applies (set with the fused step)
        self.takes_plain_action = False

    @property
    def clip(self) -> tuple[float, float] | None:
        """The ``(low, high)`` bounds applied last, or None; settable (checked, and taken by the
        fused step from its next call on, as by the NumPy path)."""
        return self._clip

    @clip.setter
    def clip(self, clip: tuple[float, float] | None) -> None:
        self._clip = None if clip is None else check_bounds(clip, "clip")
        fused: FusedStep | None = getattr(self, "_fused", None)
        if fused is not None:
            fused.set_clip(self._clip)

    @property
    def names(self) -> list[str]:
        """The term names, in the order of every per-term list and matrix row."""
        return list(self._names)

    @property
    def uses_fused_step(self) -> bool:
        """Whether :meth:`step` runs the fused numba kernel (see ``engine``; after :meth:`bind`).

        The kernel is set up on the first :meth:`step` (or here), not at :meth:`bind`: a single
        env's wrapper, which calls :meth:`step_single` only, never imports numba.
        """
        if self._fused is None and self._fuse:
            self._build_fused()
        return self._fused is not None

    def _build_fused(self) -> FusedStep | None:
        self._fuse = False  # decided once per bind
        if not _has_numba():
            return None
        plan = [(name, term, shaping and shaping[1]) for name, term, shaping, _ in self._plan]
        self._fused = FusedStep(plan, self._weights, self.normalizer, self.clip, self.num_envs)
        self._lean = self._fused.lean and not self._needs_prev
        return self._fused

    def bind(self, num_envs: int) -> None:
        """Allocate per-env state for ``num_envs`` envs and start fresh episodes in all of them."""
        if not isinstance(num_envs, int) or num_envs < 1:
            raise InvalidParameterError(f"num_envs must be a positive int, got {num_envs!r}.")
        self.num_envs = num_envs
        self._t = np.zeros(num_envs, dtype=np.int64)
        self._prev_action: Any = None
        self._caches = {name: PotentialCache(num_envs) for name in self._shaping}
        # (name, term, (shaping term, its potential cache) or None, weight), in term order
        self._plan: list[tuple[str, Term, tuple[PotentialShaping, PotentialCache] | None, float]]
        self._plan = []
        for (name, term), w in zip(self.reward.items(), self._weights, strict=True):
            shaping = (self._shaping[name], self._caches[name]) if name in self._caches else None
            self._plan.append((name, term, shaping, w))
        # The single-env loop shape's plan: how step_single gets each term without a
        # Transition where it can (the env reward as is, shaping from the potential cache, a
        # discrete action-cost table); any other term makes it build the Transition.
        # Each entry: (name, term, kind, its potential cache or None, weight, the term's scalar
        # method for that kind or None).
        self._plan1: list[tuple[str, Term, int, PotentialCache | None, float, Any]] = []
        for name, term, shaping, w in self._plan:
            if shaping is not None:
                self._plan1.append((name, term, _SHAPING, shaping[1], w, shaping[0].step_one))
            elif type(term) is EnvReward:
                self._plan1.append((name, term, _ENV_REWARD, None, w, None))
            elif type(term) is ActionCost and term.costs is not None:
                self._plan1.append((name, term, _ACTION_TABLE, None, w, term.cost_one))
            else:
                self._plan1.append((name, term, _GENERIC, None, w, None))
        self._plan1_needs_tr = any(entry[2] == _GENERIC for entry in self._plan1)
        # step_single may then take a Discrete action as the plain int the env took
        self.takes_plain_action = not self._plan1_needs_tr and not self._needs_prev
        self._sums = np.zeros((len(self.reward), num_envs))  # (K, N) per-episode term sums
        # step_single keeps env 0's episode sums and step as Python scalars while it runs;
        # anything else that reads _sums or _t folds them back first (_fold_scalar_state)
        self._sums1: list[float] | None = None
        self._t1: int | None = None
        self._all_true = np.ones(num_envs, dtype=bool)
        self._fused = None
        self._lean = False
        self._fuse = self.engine != "numpy" and fusable(self.normalizer)

    def reset(self, mask: np.ndarray | None = None, *, returns: bool = False) -> None:
        """Start new episodes in the envs of ``mask`` (all envs if None).

        With ``returns=True`` (an explicit ``env.reset()``) the normalizer's return accumulator
        is zeroed for those envs too (``reset_returns``). Episode ends seen by :meth:`step` need
        no such call: the normalizer resets its accumulator by its semantics.
        """
        if self.num_envs == 0:
            raise EnvInterfaceError("RewardPipeline.reset called before bind(num_envs).")
        if returns and self.normalizer is not None:
            self.normalizer.reset_returns(mask)
        if mask is None:
            self._t = np.zeros(self.num_envs, dtype=np.int64)
            self._sums[:] = 0.0
            self._sums1 = None
            self._t1 = None
        else:
            self._fold_scalar_state()
            # copyto(where=): half the cost of np.where or boolean-mask assignment
            np.copyto(self._t, 0, where=mask)
            np.copyto(self._sums, 0.0, where=mask)
        for c in self._caches.values():
            c.invalidate(mask)

    def _fold_scalar_state(self) -> None:
        """Write step_single's scalar episode sums and step back into ``_sums`` and ``_t``
        (fresh arrays of the pipeline's own, which the fused kernel advances in place)."""
        # step_single sets _sums1 and _t1 together, and everything that clears one clears both
        if self._sums1 is not None:
            self._sums[:, 0] = self._sums1
            self._sums1 = None
        if self._t1 is not None:
            self._t = np.array([self._t1], dtype=np.int64)
            self._t1 = None

    def _compute(self, name: str, term: Term, tr: Transition) -> np.ndarray:
        cache = self._caches.get(name)
        if cache is not None:
            assert isinstance(term, PotentialShaping)
            return term.step(tr, cache)[0]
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
        if self._sums1 is not None:  # step_single ran last: its t and sums come back first
            self._fold_scalar_state()
        fused_step = self._fused
        if fused_step is None and self._fuse:
            fused_step = self._build_fused()
        if fused_step is not None:
            fused = fused_step.step(
                obs, action, next_obs, env_reward, terminated, truncated, infos, valid,
                self._t, self._sums, self._prev_action, self._handle_nonfinite,
            )  # fmt: skip
            self.global_step += 1
            if self._needs_prev:
                self._prev_action = np.array(action, dtype=np.float64, copy=True)
            return StepOutput(*fused)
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
            raw, matrix = self._handle_nonfinite(raw, matrix, tr.t)
        reward = raw
        own = self._own_norm
        if own is not None:
            reward = own.step(raw, terminated, truncated, None if all_valid else valid)
        elif self.normalizer is not None:
            reward = self._user_normalize(raw, terminated, truncated, None if all_valid else valid)
        clip = self._clip
        if clip is not None:
            reward = np.minimum(np.maximum(reward, clip[0]), clip[1])
        self._sums += matrix
        self.global_step += 1
        if self._needs_prev:
            self._prev_action = np.array(action, dtype=np.float64, copy=True)
        if all_valid:
            self._t = self._t + 1
        else:
            done = done & valid
            any_done = bool(np.count_nonzero(done))
            t = self._t + 1
            np.copyto(t, 0, where=~valid)
            self._t = t
        names = self._names
        if any_done:
            episode = dict(zip(names, self._sums.copy(), strict=True))
            self.reset(done)
        else:
            episode = {}
        return StepOutput(reward, raw, dict(zip(names, matrix, strict=True)), done, episode)

    def step_vector(
        self,
        obs: Any,
        action: Any,
        next_obs: Any,
        env_reward: Any,
        terminated: np.ndarray,
        truncated: np.ndarray,
        info: dict[str, Any],
        autoreset: np.ndarray | None,
    ) -> LeanOutput | None:
        """The vector wrappers' lean lane: :meth:`step` as one kernel call with nothing around
        it, where the fused step applies and every term has a kernel row (the built-in ones:
        no term needs a :class:`~rewardlab.transition.Transition` or the previous action).

        ``env_reward`` is the env's own (any float dtype; a float64 copy comes back),
        ``terminated`` and ``truncated`` bool ``(N,)``, ``info`` the env's info dict (read only
        to name a failing term), and ``autoreset`` the wrapper's NEXT_STEP mask (True where this
        step of an env is a reset step: no transition), which the kernel keeps (it becomes
        ``terminated | truncated``), or None where every step is a transition. Returns
        ``(reward, raw, terms, env_reward, done, episode_terms)`` (``done`` None and
        ``episode_terms`` empty when no episode ended), or None, having done nothing, where the
        lane does not apply: the caller then runs :meth:`step`. Same numbers, state and errors
        as :meth:`step` (tested).
        """
        fused = self._fused
        if fused is None:
            if not self._fuse:
                return None
            fused = self._build_fused()
            if fused is None:
                return None
        if not self._lean:
            return None
        if self._sums1 is not None:  # step_single ran last: its t and sums come back first
            self._fold_scalar_state()
        out = fused.step_vector(
            obs, action, next_obs, env_reward, terminated, truncated, info, autoreset,
            self._t, self._sums, self._handle_nonfinite,
        )  # fmt: skip
        if out is not None:
            self.global_step += 1
        return out

    def step_single(
        self,
        obs: Any,
        action: Any,
        next_obs: Any,
        env_reward: float,
        terminated: bool,
        truncated: bool,
        info: Mapping[str, Any],
    ) -> tuple[float, float, dict[str, float], dict[str, float] | None]:
        """:meth:`step` for a pipeline bound to one env, on Python scalars (the fast path).

        ``obs``, ``action`` and ``next_obs`` are batched (leading axis of size 1); the rest are
        the single env's plain values. Where :attr:`takes_plain_action` is True (no term needs
        the Transition or the previous action), ``action`` may also be a plain ``int``. Returns
        ``(reward, raw, terms, episode_terms)``: the term values and, when the episode ended,
        their episode sums, as ``{name: float}`` in :attr:`names` order (``episode_terms`` is
        None unless the episode ended). The steps, the formulas and the state are those of
        :meth:`step`.
        """
        if self.num_envs != 1:
            raise EnvInterfaceError(
                f"RewardPipeline.step_single needs a pipeline bound to 1 env; this one is bound "
                f"to {self.num_envs}. Call bind(1), or step() for a batch."
            )
        t = self._t1
        if t is None:
            t = self._t.item()
        args = (obs, action, next_obs, env_reward, terminated, truncated, info, t)
        tr = self._transition1(*args) if self._plan1_needs_tr else None
        sums = self._sums1
        if sums is None:
            sums = self._sums[:, 0].tolist()
        terms: dict[str, float] = {}
        new_sums = []  # the episode sums with this step's terms (kept once every term is in)
        raw = 0.0
        v: Any
        for (name, term, kind, cache, w, fast), s in zip(self._plan1, sums, strict=True):
            try:
                if kind == _ENV_REWARD:  # EnvReward: r_t = env_reward_t
                    v = env_reward
                elif kind == _SHAPING:  # PotentialShaping.step_one, on the term's cache
                    v = fast(obs, next_obs, t, terminated, cache)
                else:
                    # ActionCost.cost_one (None where its table does not apply), else the
                    # Transition-based evaluation, as in step()
                    v = fast(action) if kind == _ACTION_TABLE else None
                    if v is None:
                        if tr is None:
                            tr = self._transition1(*args)
                        v = term(tr)
            except Exception as err:  # costs nothing while no term raises
                if tr is None:
                    tr = self._transition1(*args)
                failure = report_term_failure(name, term, tr, err)
                if failure is err:
                    raise
                raise failure from err
            if type(v) is not float:
                if type(v) is not np.ndarray or v.shape != (1,):
                    v = as_float_array(v, 1, f"term {name!r}")
                v = v.item()
            terms[name] = v
            new_sums.append(s + v)
            raw += w * v
        if not math.isfinite(raw):
            if tr is None:
                tr = self._transition1(*args)
            raw_a, matrix = self._handle_nonfinite(
                np.array([raw]), np.array(list(terms.values())).reshape(-1, 1), tr.t
            )
            raw = raw_a.item()
            terms = dict(zip(self._names, matrix[:, 0].tolist(), strict=True))
            new_sums = list(map(operator.add, sums, terms.values()))
        own = self._own_norm
        if own is not None:
            reward = own.step_one(raw, terminated, truncated, True)
        elif self.normalizer is not None:
            reward = self._user_normalize(
                np.array([raw]),
                TRUE1 if terminated else FALSE1,
                TRUE1 if truncated else FALSE1,
                None,
            ).item()
        else:
            reward = raw
        clip = self._clip
        if clip is not None:
            reward = min(max(reward, clip[0]), clip[1])
        self._sums1 = new_sums
        self.global_step += 1
        if self._needs_prev:
            self._prev_action = np.array(action, dtype=np.float64, copy=True)
        if terminated or truncated:
            self.reset()
            return reward, raw, terms, dict(zip(self._names, new_sums, strict=True))
        self._t1 = t + 1
        return reward, raw, terms, None

    def _transition1(
        self,
        obs: Any,
        action: Any,
        next_obs: Any,
        env_reward: float,
        terminated: bool,
        truncated: bool,
        info: Mapping[str, Any],
        t: int,
    ) -> Transition:
        """The batch of one transition that :meth:`step` would build for env 0 at step ``t``."""
        return Transition(
            obs,
            action if type(action) is not int else np.array([action]),
            next_obs,
            np.array([env_reward], dtype=np.float64),
            TRUE1 if terminated else FALSE1,
            TRUE1 if truncated else FALSE1,
            InfoView(info, "single", 1),
            step_index1(t),
            self._prev_action,
            TRUE1,
            True,
            terminated,
        )

    def _user_normalize(
        self,
        raw: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        valid: np.ndarray | None,
    ) -> np.ndarray:
        norm = self.normalizer
        assert norm is not None
        out = np.asarray(norm.normalize(raw, terminated, truncated, valid), dtype=np.float64)
        if out.shape != raw.shape:
            raise TermShapeError(
                f"the normalizer {norm!r} returned shape {out.shape} for {raw.shape[0]} envs at "
                f"step {self.global_step}; normalize() must return one float per env, shape "
                f"{raw.shape}."
            )
        finite = np.isfinite(out)
        if np.count_nonzero(finite) != out.shape[0]:
            i = int(np.argmin(finite))
            raise NonFiniteRewardError(
                f"the normalizer {norm!r} returned {float(out[i])!r} for env {i} at step "
                f"{self.global_step} (its input was {float(raw[i])!r}). Fix the normalizer: it "
                "must map finite rewards to finite rewards."
            )
        return out

    def _handle_nonfinite(
        self, raw: np.ndarray, matrix: np.ndarray, t: np.ndarray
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
            f"(episode step {int(t[i])})"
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


def _has_numba() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True
