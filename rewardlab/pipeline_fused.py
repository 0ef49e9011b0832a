"""The reward pipeline's fused batched step: one compiled kernel call per step.

:meth:`RewardPipeline.step <rewardlab.pipeline.RewardPipeline.step>` takes this path when numba
(extra ``fast``) is installed, the pipeline's ``engine`` is ``"auto"`` or ``"numba"``, and the
normalizer is None or a :class:`~rewardlab.ReturnScaling` with a float64 accumulator. Per step,
Python does only what needs Python: it evaluates the user's potentials (Φ of the new
observations, and of the current ones where the cache lacks them), any term the kernel does not
know (on a :class:`~rewardlab.transition.Transition`, as the NumPy path does), and packs the
outputs. :func:`rewardlab.pipeline_numba.fused_step` does the rest in one call, in the order of
the pipeline's module docstring (see there). Anything else — :class:`~rewardlab.RewardZScore`,
a user normalizer, a float32 accumulator, no numba — runs the NumPy path, with the same formulas
and the same state; the two paths agree to rounding (tested).

Where the kernel meets something it does not handle (a non-finite term value, an action outside
an ``ActionCost`` table, statistics that overflow) it changes nothing and returns a status: the
Python side then raises the NumPy path's error, or, for ``on_nonfinite="warn"``/``"zero"``,
replaces the values and runs the kernel's second half on them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from rewardlab.errors import EnvInterfaceError
from rewardlab.normalize import ReturnScaling
from rewardlab.normalize.validate import raise_nonfinite_stats
from rewardlab.reward import evaluate_term, report_term_failure
from rewardlab.shaping.potential_shaping import PotentialCache, PotentialShaping
from rewardlab.terms.auxiliary import ActionCost
from rewardlab.terms.task import EnvReward
from rewardlab.transition import InfoView, Transition

if TYPE_CHECKING:
    from rewardlab.normalize import Normalizer

#: the positional arguments of :meth:`FusedStep._transition` before ``valid``
TransitionArgs = tuple[Any, Any, Any, Any, Any, Any, InfoView, np.ndarray, Any]
#: ``(name, term, its potential cache or None)`` for each term, in the reward's order
Plan = Sequence[tuple[str, Any, PotentialCache | None]]
#: ``(raw, matrix, t) -> (raw, matrix)``: the pipeline's non-finite policy (raises or replaces)
NonFinitePolicy = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]

__all__ = ["FusedStep"]

_MODES = {"gymnasium": 1, "sb3": 2, "episodic": 3}
_INT64 = np.dtype(np.int64)
_FLOAT64 = np.dtype(np.float64)
_BOOL = np.dtype(np.bool_)
# the kernel's status codes, flag bits and output rows (rewardlab.pipeline_numba, which is
# imported only when a fused step is built: numba is an optional extra)
_NONFINITE, _BAD_ACTION, _STATS_OVERFLOW, _NEED_PHI = 1, 2, 3, 4
_TERMS_GIVEN, _TRACK_AUTORESET, _FROZEN = 1, 2, 4
_TOTAL, _REWARD, _ENV, _EPISODE = 0, 1, 4, 5

#: ``(reward, raw, terms, env, done, episode_terms)`` of one fused step; ``done`` is None and
#: ``episode_terms`` empty when no episode ended (see :meth:`FusedStep.step_vector`)
LeanOutput = tuple[
    np.ndarray, np.ndarray, dict[str, np.ndarray], np.ndarray, np.ndarray | None,
    dict[str, np.ndarray],
]  # fmt: skip


def fusable(norm: Normalizer | None) -> bool:
    """Whether the fused kernel can run a pipeline with the normalizer ``norm``."""
    if norm is None:
        return True
    return type(norm) is ReturnScaling and norm.state_dict()["accumulator_dtype"] == "float64"


class FusedStep:
    """The per-term plan and buffers of the fused step, built once at ``bind``.

    Two entries share the kernel and its plan: :meth:`step` (what
    :meth:`RewardPipeline.step <rewardlab.pipeline.RewardPipeline.step>` calls: any term, a
    ``valid`` mask) and :meth:`step_vector` (the vector wrapper's lean lane: the autoreset mask
    kept by the kernel, no :class:`~rewardlab.transition.Transition` unless a term fails).
    """

    def __init__(
        self,
        plan: Plan,
        weights: Sequence[float],
        normalizer: Normalizer | None,
        clip: tuple[float, float] | None,
        num_envs: int,
    ) -> None:
        from rewardlab import pipeline_numba as kernel

        assert (kernel.NONFINITE, kernel.BAD_ACTION, kernel.STATS_OVERFLOW) == (1, 2, 3)
        assert (kernel.NEED_PHI, kernel.TERMS_GIVEN, kernel.TRACK_AUTORESET) == (4, 1, 2)
        assert (kernel.FROZEN, kernel.TOTAL, kernel.REWARD) == (_FROZEN, _TOTAL, _REWARD)
        assert (kernel.ENV, kernel.EPISODE) == (_ENV, _EPISODE)
        self._kernel: Any = kernel.fused_step
        n = num_envs
        self._n = n
        kinds, slots = [], []
        self._shaping: list[tuple[str, PotentialShaping, PotentialCache]] = []
        self._generic: list[tuple[int, str, Any]] = []  # (row, name, term), on a Transition
        self._tables: list[tuple[int, str, ActionCost]] = []
        costs: list[np.ndarray] = []  # each table's −scale·costs[a], as ActionCost looks it up
        for k, (name, term, cache) in enumerate(plan):
            if cache is not None:
                assert isinstance(term, PotentialShaping)
                kinds.append(kernel.SHAPING)
                slots.append(len(self._shaping))
                self._shaping.append((name, term, cache))
            elif type(term) is EnvReward:
                kinds.append(kernel.ENV_REWARD)
                slots.append(0)
            elif type(term) is ActionCost and term.costs is not None:
                kinds.append(kernel.ACTION_TABLE)
                slots.append(len(self._tables))
                self._tables.append((k, name, term))
                costs.append(term.action_table())
            else:
                kinds.append(kernel.GIVEN)
                slots.append(0)
                self._generic.append((k, name, term))
        k_terms = len(kinds)
        self._k_terms = k_terms
        self._slots = np.array(slots, dtype=np.int64)
        n_shaping = len(self._shaping)
        gammas = [term.gamma for _, term, _ in self._shaping]
        # The caches' potentials and validity flags live in (S, N) blocks the kernel reads and
        # updates; each cache's arrays are rows of them. The NumPy paths update ``ok`` in place
        # and rebind ``values``, so a cache whose values were rebound is copied back first.
        # ``all_ok`` stays False: the kernel reads ``ok`` itself, and a NumPy path reading the
        # cache then checks ``ok`` too.
        self._phi = np.zeros((max(n_shaping, 1), n))
        self._ok = np.zeros((max(n_shaping, 1), n), dtype=bool)
        self._phi_rows = []
        for s, (_, _, cache) in enumerate(self._shaping):
            self._ok[s] = cache.ok
            cache.ok = self._ok[s]
            self._phi[s] = cache.values
            cache.values = self._phi[s]
            cache.all_ok = False
            self._phi_rows.append(cache.values)
        # the lean lane calls the state function of a lone shaping term itself (re-read every
        # step: the term's potential may be replaced): (the term, its cache, the row of _phi
        # the cache must hold for the kernel to read it)
        self._lone: tuple[PotentialShaping, PotentialCache, np.ndarray] | None = None
        if n_shaping == 1:
            self._lone = (self._shaping[0][1], self._shaping[0][2], self._phi_rows[0])
        width = max([c.size for c in costs], default=1)
        table = np.zeros((max(len(costs), 1), width))
        table_len = [c.size for c in costs]
        for j, c in enumerate(costs):
            table[j, : c.size] = c
        self._no_action = np.zeros(1, dtype=np.int64)
        self._no_g = np.zeros(1)
        self._no_phi = np.zeros(1)
        self._no_skip = np.zeros(n, dtype=bool)
        self._names = [name for name, _, _ in plan]
        self._all_true = np.ones(n, dtype=bool)
        # out: K term rows, total, reward, 2 scratch, env, then K rows of episode sums
        self._out_shape = (2 * k_terms + _EPISODE, n)
        self._n_shape = (n,)
        self._norm = normalizer if isinstance(normalizer, ReturnScaling) else None
        # the plan's constants, packed once into the kernel's iplan and fplan (see there)
        mode, norm_clip, norm_fixed = 0, 0, [1.0, 1.0, 0.0, 0.0]
        if self._norm is not None:
            bounds = self._norm.clip
            mode = _MODES[self._norm.semantics]
            norm_clip = int(bounds is not None)
            lo_hi = [float(bounds[0]), float(bounds[1])] if bounds is not None else [0.0, 0.0]
            norm_fixed = [self._norm.gamma, self._norm.epsilon, *lo_hi]
        head = [mode, norm_clip, 0, k_terms, n_shaping, len(costs), width]
        self._iplan = np.array([*head, *kinds, *slots, *table_len], dtype=np.int64)
        self._iplan_no_table = self._iplan.copy()  # the tables evaluated on a Transition
        given = np.where(np.array(kinds) == kernel.ACTION_TABLE, kernel.GIVEN, kinds)
        self._iplan_no_table[kernel.IPLAN_FIXED : kernel.IPLAN_FIXED + k_terms] = given
        self._fplan = np.array(
            [*norm_fixed, 0.0, 0.0, *weights, *gammas, *table.ravel().tolist()],
            dtype=np.float64,
        )
        assert self._iplan.size == kernel.IPLAN_FIXED + 2 * k_terms + len(costs)
        assert self._fplan.size == kernel.FPLAN_FIXED + k_terms + n_shaping + table.size
        self.set_clip(clip)

    @property
    def lean(self) -> bool:
        """Whether :meth:`step_vector` applies: every term has a kernel row (no Transition)."""
        return not self._generic

    def set_clip(self, clip: tuple[float, float] | None) -> None:
        """Use ``clip`` (checked bounds, or None) from the next step on."""
        self._iplan[2] = clip is not None
        self._fplan[4:6] = clip if clip is not None else (0.0, 0.0)

    def step(
        self,
        obs: Any,
        action: Any,
        next_obs: Any,
        env_reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        infos: InfoView,
        valid: np.ndarray | None,
        t: np.ndarray,
        sums: np.ndarray,
        prev_action: Any,
        on_nonfinite: NonFinitePolicy,
    ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], np.ndarray, dict[str, np.ndarray]]:
        """One step of every env: ``(reward, raw, terms, done, episode_terms)`` as the NumPy
        path's :class:`~rewardlab.pipeline.StepOutput` holds them. Advances the pipeline's
        episode steps ``t`` (int64 ``(N,)``) and term sums ``sums`` (``(K, N)``) in place, and
        the potential caches and the normalizer's state."""
        all_valid = valid is None
        ok_rows = self._all_true if valid is None else valid
        skip = self._no_skip if valid is None else ~valid
        args = (obs, action, next_obs, env_reward, terminated, truncated, infos, t, prev_action)
        out = np.empty(self._out_shape)
        iplan = self._iplan
        act = self._no_action
        tr = None
        if self._tables:
            if (
                type(action) is np.ndarray
                and action.dtype is _INT64
                and action.shape == self._n_shape
            ):
                act = action
            else:  # another dtype or shape: ActionCost.__call__ checks and converts it
                iplan = self._iplan_no_table
                tr = self._transition(*args, ok_rows, all_valid)
                for k, name, cost in self._tables:
                    out[k] = evaluate_term(name, cost, tr)
        if self._generic:
            if tr is None:
                tr = self._transition(*args, ok_rows, all_valid)
            for k, name, term in self._generic:
                out[k] = evaluate_term(name, term, tr)
        try:
            phi_next = self._potentials(next_obs, t, ok_rows, all_valid)
        except _PotentialFailure as err:  # costs nothing while no potential raises
            self._raise_failure(err.error, err.slot, tr, args, ok_rows, all_valid)
        done = np.empty(self._n_shape, dtype=bool)
        g, mean, var, count, flags = self._norm_state(0)
        status, n_done, where, mean, var, count = self._kernel(
            out, env_reward, phi_next, act, terminated, truncated, skip, done, t, sums, g, mean,
            var, count, flags, self._phi, self._ok, iplan, self._fplan,
        )  # fmt: skip
        if status:
            n_done, mean, var, count = self._resolve(
                status, where, (mean, var, count), flags, out, env_reward, phi_next, act,
                terminated, truncated, skip, done, t, sums, g, iplan, obs, tr, args, None,
                on_nonfinite,
            )  # fmt: skip
        norm = self._norm
        if norm is not None:
            norm.commit_stats(mean, var, count)
        k_terms = self._k_terms
        names = self._names
        episode = dict(zip(names, out[k_terms + _EPISODE :], strict=True)) if n_done else {}
        terms = dict(zip(names, out, strict=False))
        return out[k_terms + _REWARD], out[k_terms + _TOTAL], terms, done, episode

    def step_vector(
        self,
        obs: Any,
        action: Any,
        next_obs: Any,
        env_reward: Any,
        terminated: Any,
        truncated: Any,
        info: dict[str, Any],
        autoreset: np.ndarray | None,
        t: np.ndarray,
        sums: np.ndarray,
        on_nonfinite: NonFinitePolicy,
    ) -> LeanOutput | None:
        """The vector wrapper's step, when :attr:`lean`: ``(reward, raw, terms, env, done,
        episode_terms)``, or None (nothing done) for an action the kernel's tables cannot take
        (another dtype or shape: the caller runs :meth:`step`, which checks and converts it).

        ``autoreset`` is the wrapper's NEXT_STEP mask (True: this step of that env is a reset
        step, with no transition), kept in place by the kernel (it becomes ``terminated |
        truncated``), or None where every step is a transition. ``env_reward`` is taken in the
        float dtype the env returned (anything else is converted to float64), ``terminated``
        and ``truncated`` as bool arrays (converted where they are not), and their shapes are
        checked. The numbers, the state and the errors are those of :meth:`step`.
        """
        n_shape = self._n_shape
        act = self._no_action
        if self._tables:
            if type(action) is not np.ndarray or action.dtype is not _INT64:
                return None
            if action.shape != n_shape:
                return None
            act = action
        # the env's reward in any float dtype (the kernel copies it to float64)
        if type(env_reward) is not np.ndarray or env_reward.dtype.kind != "f":
            env_reward = np.asarray(env_reward, dtype=np.float64)
        if type(terminated) is not np.ndarray or terminated.dtype is not _BOOL:
            terminated = np.asarray(terminated, dtype=bool)
        if type(truncated) is not np.ndarray or truncated.dtype is not _BOOL:
            truncated = np.asarray(truncated, dtype=bool)
        if not (env_reward.shape == terminated.shape == truncated.shape == n_shape):
            raise _bad_shapes(env_reward, terminated, truncated, n_shape[0])
        skip, flags = (self._no_skip, 0) if autoreset is None else (autoreset, _TRACK_AUTORESET)
        try:
            lone = self._lone
            if lone is not None and lone[1].values is lone[2]:
                one, fn = lone[0], lone[0].state_function
            else:
                one, fn = None, None
            if one is not None and fn is not None:
                try:  # the one shaping term's Φ(s), called as is
                    phi_next = fn(next_obs)
                    if type(phi_next) is not np.ndarray or phi_next.dtype is not _FLOAT64:
                        phi_next = one.potential_values(phi_next, n_shape[0])
                    elif phi_next.shape != n_shape:
                        phi_next = one.potential_values(phi_next, n_shape[0])
                except Exception as err:
                    raise _PotentialFailure(0, err) from err
            elif not self._shaping:
                phi_next = self._no_phi
            else:  # several shaping terms, or a potential of t: evaluate_next builds t + 1
                valid = ~skip
                phi_next = self._potentials(next_obs, t, valid, bool(valid.all()))
            out = np.empty(self._out_shape)
            done = np.empty(n_shape, dtype=bool)
            g, mean, var, count, flags = self._norm_state(flags)
            status, n_done, where, mean, var, count = self._kernel(
                out, env_reward, phi_next, act, terminated, truncated, skip, done, t, sums, g,
                mean, var, count, flags, self._phi, self._ok, self._iplan, self._fplan,
            )  # fmt: skip
            if status:
                views = (obs, action, next_obs, env_reward, terminated, truncated, info)
                n_done, mean, var, count = self._resolve(
                    status, where, (mean, var, count), flags, out, env_reward, phi_next, act,
                    terminated, truncated, skip, done, t, sums, g, self._iplan, obs, None,
                    None, views, on_nonfinite,
                )  # fmt: skip
            if self._norm is not None:
                self._norm.commit_stats(mean, var, count)
        except Exception as err:
            if autoreset is not None:  # the env did step: its next step follows its flags
                np.logical_or(terminated, truncated, out=autoreset)
            if isinstance(err, _PotentialFailure):
                views = (obs, action, next_obs, env_reward, terminated, truncated, info)
                valid = ~skip
                args = self._vector_args(views, t)
                self._raise_failure(err.error, err.slot, None, args, valid, bool(valid.all()))
            raise
        k_terms = self._k_terms
        names = self._names
        terms = dict(zip(names, out, strict=False))
        if n_done:
            episode = dict(zip(names, out[k_terms + _EPISODE :], strict=True))
            return (
                out[k_terms + _REWARD],
                out[k_terms + _TOTAL],
                terms,
                out[k_terms + _ENV],
                done,
                episode,
            )
        return out[k_terms + _REWARD], out[k_terms + _TOTAL], terms, out[k_terms + _ENV], None, {}

    def _potentials(
        self, next_obs: Any, t: np.ndarray, valid: np.ndarray, all_valid: bool
    ) -> np.ndarray:
        """Φ(s_{t+1}) of every shaping term, flat ``(S·N,)`` (term ``s`` at ``s·N``)."""
        shaping = self._shaping
        if not shaping:
            return self._no_phi
        phis = []
        for s, (_, term, cache) in enumerate(shaping):
            if cache.values is not self._phi_rows[s]:  # a NumPy path rebound it
                self._phi[s] = cache.values
                cache.values = self._phi_rows[s]
            try:
                phis.append(term.evaluate_next(next_obs, t, valid, all_valid))
            except Exception as err:
                raise _PotentialFailure(s, err) from err
        return phis[0] if len(phis) == 1 else np.concatenate(phis)

    def _norm_state(self, flags: int) -> tuple[np.ndarray, float, float, float, int]:
        """The normalizer's ``(G, μ, σ², count)`` for the kernel, and ``flags`` with FROZEN."""
        norm = self._norm
        if norm is None:
            return self._no_g, 0.0, 1.0, 1.0, flags
        g, mean, var, count, frozen = norm.kernel_state(self._n)
        return g, mean, var, count, flags | _FROZEN if frozen else flags

    def _resolve(
        self,
        status: int,
        where: int,
        stats: tuple[float, float, float],
        flags: int,
        out: np.ndarray,
        env_reward: np.ndarray,
        phi_next: np.ndarray,
        act: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        skip: np.ndarray,
        done: np.ndarray,
        t: np.ndarray,
        sums: np.ndarray,
        g: np.ndarray,
        iplan: np.ndarray,
        obs: Any,
        tr: Transition | None,
        args: TransitionArgs | None,
        views: tuple[Any, ...] | None,
        on_nonfinite: NonFinitePolicy,
    ) -> tuple[int, float, float, float]:
        """Handle the kernel's status until it is OK; returns ``(n_done, mean, var, count)``.

        NEED_PHI fills the cache and calls again; NONFINITE applies the reward's policy (which
        raises, or replaces the values by 0) and calls again with the terms given; BAD_ACTION
        and STATS_OVERFLOW raise the NumPy path's errors. The lean lane passes ``views`` (its
        arguments) instead of ``args``: the Transition is built only for an error.
        """
        mean, var, count = stats
        n_done = 0
        while status:
            if args is None:
                assert views is not None
                args = self._vector_args(views, t)
            valid = ~skip
            if status == _NEED_PHI:  # Φ(s_t) where the cache lacks it (after a reset)
                self._fill_phi(where, obs, t, valid, tr, args)
            elif status == _NONFINITE:
                k_terms = self._k_terms
                raw, matrix = on_nonfinite(out[k_terms], out[:k_terms], t)
                out[:k_terms] = matrix
                out[k_terms] = raw
                flags |= _TERMS_GIVEN
            elif status == _BAD_ACTION:  # the checked evaluation raises the error naming it
                _, name, term = self._tables[int(self._slots[where])]
                evaluate_term(name, term, tr or self._transition(*args, valid, bool(valid.all())))
                raise AssertionError(f"ActionCost took the action the fused step refused: {term!r}")
            else:
                assert status == _STATS_OVERFLOW
                raise_nonfinite_stats(mean, var, "ReturnScaling.normalize")
            mean, var, count = stats
            status, n_done, where, mean, var, count = self._kernel(
                out, env_reward, phi_next, act, terminated, truncated, skip, done, t, sums, g,
                mean, var, count, flags, self._phi, self._ok, iplan, self._fplan,
            )  # fmt: skip
        return n_done, mean, var, count

    def _fill_phi(
        self,
        s: int,
        obs: Any,
        t: np.ndarray,
        valid: np.ndarray,
        tr: Transition | None,
        args: TransitionArgs,
    ) -> None:
        """Evaluate Φ(s_t) of shaping term ``s`` where its cache lacks it and the env steps."""
        term = self._shaping[s][1]
        need = ~self._ok[s] & valid
        try:
            values = term.evaluate(obs, t, self._n)
        except Exception as err:
            self._raise_failure(err, s, tr, args, valid, bool(valid.all()))
        np.copyto(self._phi[s], values, where=need)
        self._ok[s] |= need

    def _raise_failure(
        self,
        err: Exception,
        slot: int,
        tr: Transition | None,
        args: TransitionArgs,
        valid: np.ndarray,
        all_valid: bool,
    ) -> NoReturn:
        """Raise the rewardlab error naming shaping term ``slot``, whose potential raised ``err``
        (chained to it), as :func:`~rewardlab.reward.evaluate_term` does for any term."""
        name, term, _ = self._shaping[slot]
        if tr is None:
            tr = self._transition(*args, valid, all_valid)
        failure = report_term_failure(name, term, tr, err)
        if failure is err:
            raise err
        raise failure from err

    def _vector_args(self, views: tuple[Any, ...], t: np.ndarray) -> TransitionArgs:
        """The Transition's arguments of the lean lane (built only when a term fails)."""
        obs, action, next_obs, env_reward, terminated, truncated, info = views
        infos = InfoView(info, "vector", self._n)
        return (obs, action, next_obs, env_reward, terminated, truncated, infos, t, None)

    @staticmethod
    def _transition(
        obs: Any,
        action: Any,
        next_obs: Any,
        env_reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        infos: InfoView,
        t: np.ndarray,
        prev_action: Any,
        valid: np.ndarray,
        all_valid: bool,
    ) -> Transition:
        # t is copied: the kernel advances the pipeline's own array after the terms ran
        return Transition(
            obs,
            action,
            next_obs,
            env_reward,
            terminated,
            truncated,
            infos,
            t.copy(),
            prev_action,
            valid,
            all_valid=all_valid,
            any_terminated=bool(np.count_nonzero(terminated)),
        )


class _PotentialFailure(Exception):
    """A potential raised while Φ(s') was evaluated (carries the shaping slot)."""

    def __init__(self, slot: int, error: Exception) -> None:
        super().__init__(slot, error)
        self.slot = slot
        self.error = error


def _bad_shapes(
    env_reward: np.ndarray, terminated: np.ndarray, truncated: np.ndarray, n: int
) -> Exception:
    return EnvInterfaceError(
        f"the vector env returned rewards of shape {env_reward.shape}, terminated of shape "
        f"{terminated.shape} and truncated of shape {truncated.shape}; the pipeline is bound to "
        f"{n} envs, so each must have shape ({n},)."
    )
