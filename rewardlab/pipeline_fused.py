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
from typing import TYPE_CHECKING, Any

import numpy as np

from rewardlab.normalize import ReturnScaling
from rewardlab.normalize.validate import raise_nonfinite_stats
from rewardlab.reward import evaluate_term, report_term_failure
from rewardlab.shaping.potential_shaping import PotentialCache, PotentialShaping
from rewardlab.terms.auxiliary import ActionCost
from rewardlab.terms.task import EnvReward
from rewardlab.transition import Transition

if TYPE_CHECKING:
    from rewardlab.normalize import Normalizer
    from rewardlab.transition import InfoView

#: ``(name, term, its potential cache or None)`` for each term, in the reward's order
Plan = Sequence[tuple[str, Any, PotentialCache | None]]
#: ``(raw, matrix, t) -> (raw, matrix)``: the pipeline's non-finite policy (raises or replaces)
NonFinitePolicy = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]

__all__ = ["FusedStep"]

_MODES = {"gymnasium": 1, "sb3": 2, "episodic": 3}
_INT64 = np.dtype(np.int64)


def fusable(norm: Normalizer | None) -> bool:
    """Whether the fused kernel can run a pipeline with the normalizer ``norm``."""
    if norm is None:
        return True
    return type(norm) is ReturnScaling and norm.state_dict()["accumulator_dtype"] == "float64"


class FusedStep:
    """The per-term plan and buffers of the fused step, built once at ``bind``."""

    def __init__(
        self,
        plan: Plan,
        weights: Sequence[float],
        normalizer: Normalizer | None,
        clip: tuple[float, float] | None,
        num_envs: int,
    ) -> None:
        from rewardlab import pipeline_numba as kernel

        self._kernel: Any = kernel.fused_step
        n = num_envs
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
                costs.append(-term.scale * term.costs)
            else:
                kinds.append(kernel.GIVEN)
                slots.append(0)
                self._generic.append((k, name, term))
        k_terms = len(kinds)
        self._k_terms = k_terms
        self._kinds = np.array(kinds, dtype=np.int64)
        # the same plan with the tables evaluated on a Transition (actions of another dtype)
        self._kinds_no_table = np.where(
            self._kinds == kernel.ACTION_TABLE, kernel.GIVEN, self._kinds
        ).astype(np.int64)
        self._slots = np.array(slots, dtype=np.int64)
        self._weights = np.array(weights, dtype=np.float64)
        n_shaping = len(self._shaping)
        self._gammas = np.array([term.gamma for _, term, _ in self._shaping], dtype=np.float64)
        # The caches' potentials and validity flags live in (S, N) blocks the kernel reads and
        # updates; each cache's arrays are rows of them. The NumPy paths update ``ok`` in place
        # and rebind ``values``, so a cache whose values were rebound is copied back first.
        self._phi = np.zeros((n_shaping, n))
        self._ok = np.zeros((n_shaping, n), dtype=bool)
        self._phi_rows = []
        for s, (_, _, cache) in enumerate(self._shaping):
            self._ok[s] = cache.ok
            cache.ok = self._ok[s]
            self._phi[s] = cache.values
            cache.values = self._phi[s]
            self._phi_rows.append(cache.values)
        self._row_shape = (max(n_shaping, 1), n)
        width = max([c.size for c in costs], default=1)
        self._table = np.zeros((max(len(costs), 1), width))
        self._table_len = np.zeros(max(len(costs), 1), dtype=np.int64)
        for j, c in enumerate(costs):
            self._table[j, : c.size] = c
            self._table_len[j] = c.size
        self._no_action = np.zeros(1, dtype=np.int64)
        self._no_g = np.zeros(1)
        self._names = [name for name, _, _ in plan]
        self._all_true = np.ones(n, dtype=bool)
        # out: K term rows, the total, the reward, 2 scratch rows, then K rows of episode sums
        self._out_shape = (2 * k_terms + 4, n)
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
        self._iplan = np.array(
            [mode, norm_clip, 0, *slots, *self._table_len.tolist()], dtype=np.int64
        )
        self._fplan = np.array(
            [*norm_fixed, 0.0, 0.0, *self._weights.tolist(), *self._gammas.tolist()],
            dtype=np.float64,
        )
        assert self._iplan.size == kernel.IPLAN_FIXED + k_terms + self._table_len.size
        assert self._fplan.size == kernel.FPLAN_FIXED + k_terms + n_shaping
        # the kernel's trailing arguments, the same objects every step
        self._plan_args = (self._phi, self._ok, self._table, self._iplan, self._fplan)
        self.set_clip(clip)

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
        args = (obs, action, next_obs, env_reward, terminated, truncated, infos, t, prev_action)
        out = np.empty(self._out_shape)
        kinds = self._kinds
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
                kinds = self._kinds_no_table
                tr = self._transition(*args, ok_rows, all_valid)
                for k, name, cost in self._tables:
                    out[k] = evaluate_term(name, cost, tr)
        if self._generic:
            if tr is None:
                tr = self._transition(*args, ok_rows, all_valid)
            for k, name, term in self._generic:
                out[k] = evaluate_term(name, term, tr)
        # Φ(s_{t+1}) for every env, and Φ(s_t) where the cache lacks it (after a reset)
        phi = self._phi
        phi_next = phi_eval = phi
        if self._shaping:
            phis, evals = [], []
            evaluated = False  # whether any Φ(s_t) was evaluated (else the caches hold all)
            for s, (name, shaping, cache) in enumerate(self._shaping):
                try:
                    if cache.values is not self._phi_rows[s]:  # a NumPy path rebound it
                        phi[s] = cache.values
                        cache.values = self._phi_rows[s]
                    if not cache.all_ok and np.count_nonzero(~cache.ok & ok_rows):
                        evals.append(shaping.evaluate(obs, t, t.shape[0]))
                        evaluated = True
                    else:
                        evals.append(cache.values)
                    phis.append(shaping.evaluate_next(next_obs, t, ok_rows, all_valid))
                except Exception as err:  # costs nothing while no potential raises
                    if tr is None:
                        tr = self._transition(*args, ok_rows, all_valid)
                    failure = report_term_failure(name, shaping, tr, err)
                    if failure is err:
                        raise
                    raise failure from err
            # phi_eval is read only where a cache lacks Φ(s_t); when none was evaluated, every
            # row of evals is the cache's own row of phi, so phi itself serves
            if len(phis) == 1:
                phi_next = phis[0].reshape(self._row_shape)
                phi_eval = evals[0].reshape(self._row_shape) if evaluated else phi
            else:
                phi_next = np.stack(phis)
                phi_eval = np.stack(evals) if evaluated else phi
        norm = self._norm
        if norm is not None:
            g, mean, var, count, frozen = norm.kernel_state(t.shape[0])
        else:
            g, mean, var, count, frozen = self._no_g, 0.0, 1.0, 1.0, False
        done = np.empty(self._n_shape, dtype=bool)
        call = (
            out, kinds, env_reward, phi_eval, phi_next, act, terminated, truncated, ok_rows, t,
            sums, done, g, mean, var, count, frozen,
        )  # fmt: skip
        status, n_done, where, mean, var, count = self._kernel(*call, False, *self._plan_args)
        if status:
            status, n_done, mean, var, count = self._recover(
                status, where, (mean, var, count), out, call, tr, args, ok_rows, t, on_nonfinite
            )
        if norm is not None:
            norm.commit_stats(mean, var, count)
        if n_done:
            for _, _, cache in self._shaping:
                cache.all_ok = False
        elif self._shaping:
            for _, _, cache in self._shaping:
                cache.all_ok = True
        k_terms = self._k_terms
        names = self._names
        episode = dict(zip(names, out[k_terms + 4 :], strict=True)) if n_done else {}
        return out[k_terms + 1], out[k_terms], dict(zip(names, out, strict=False)), done, episode

    def _recover(
        self,
        status: int,
        where: int,
        stats: tuple[float, float, float],
        out: np.ndarray,
        call: tuple[Any, ...],
        tr: Transition | None,
        args: tuple[Any, Any, Any, np.ndarray, np.ndarray, np.ndarray, InfoView, np.ndarray, Any],
        ok_rows: np.ndarray,
        t: np.ndarray,
        on_nonfinite: NonFinitePolicy,
    ) -> tuple[int, int, float, float, float]:
        """Handle a kernel status: raise the NumPy path's error, or rerun on replaced values."""
        from rewardlab import pipeline_numba as kernel

        k_terms = self._k_terms
        n_done = 0
        mean, var, count = stats
        if status == kernel.NONFINITE:  # the policy raises, or replaces the values by 0
            raw, matrix = on_nonfinite(out[k_terms], out[:k_terms], t)
            out[:k_terms] = matrix
            out[k_terms] = raw
            status, n_done, where, mean, var, count = self._kernel(*call, True, *self._plan_args)
        if status == kernel.BAD_ACTION:  # the checked evaluation raises the error naming it
            _, name, term = self._tables[int(self._slots[where])]
            if tr is None:
                tr = self._transition(*args, ok_rows, ok_rows is self._all_true)
            evaluate_term(name, term, tr)
            raise AssertionError(f"ActionCost took the action the fused step refused: {term!r}")
        if status == kernel.STATS_OVERFLOW:
            raise_nonfinite_stats(mean, var, "ReturnScaling.normalize")
        return status, n_done, mean, var, count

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
