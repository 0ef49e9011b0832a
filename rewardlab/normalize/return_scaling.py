"""Return scaling: divide rewards by the running std of a discounted return; no mean subtracted.

Pure core: :func:`advance_returns` (one step of the per-env accumulator) and :func:`scale_rewards`
(divide and clip), with :func:`rewardlab.normalize.running_stats.update` for the statistics.
:class:`ReturnScaling` is the thin stateful shell a reward pipeline calls once per env step.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np

from rewardlab.checks import check_gamma, check_positive
from rewardlab.errors import InvalidParameterError, TermShapeError
from rewardlab.normalize.base import StatsNormalizer
from rewardlab.normalize.running_stats import (
    INITIAL_COUNT,
    RunningStats,
    batch_moments,
    combine_moments,
)
from rewardlab.normalize.validate import (
    Clip,
    check_state_keys,
    parse_clip,
    raise_nonfinite_stats,
    step_arrays,
)

__all__ = ["SEMANTICS", "ReturnScaling", "advance_return", "advance_returns", "scale_rewards"]

Semantics = Literal["episodic", "gymnasium", "sb3"]

#: The accepted ``semantics`` values, and what each reproduces.
SEMANTICS: dict[str, str] = {
    "episodic": "G reset to 0 after every terminated or truncated step (default)",
    "gymnasium": "gymnasium.wrappers.NormalizeReward and its vector twin",
    "sb3": "stable_baselines3 VecNormalize(norm_obs=False), clipped to ±10 by default",
}

_DTYPES: dict[str, type[np.floating[Any]]] = {"float64": np.float64, "float32": np.float32}
_SB3_CLIP = 10.0
_STATE_KEYS = (
    "type",
    "semantics",
    "gamma",
    "epsilon",
    "clip",
    "accumulator_dtype",
    "stats",
    "accumulator",
)


def advance_returns(
    returns: np.ndarray,
    reward: np.ndarray,
    terminated: np.ndarray,
    truncated: np.ndarray,
    gamma: float,
    semantics: Semantics,
) -> tuple[np.ndarray, np.ndarray]:
    """One step of the per-env discounted return accumulator ``G``; returns ``(seen, carried)``.

    ``seen`` is the value the statistics are updated with, ``carried`` the value kept for the
    next step (both in ``returns.dtype``)::

        gymnasium:       seen = γ·(1 − terminated)·G + r       carried = seen
        sb3, episodic:   seen = γ·G + r                        carried = 0 where terminated or
                                                                         truncated, else seen

    Example:
        >>> g = np.array([2.0, 2.0])
        >>> r, term, trunc = np.array([1.0, 1.0]), np.array([True, False]), np.array([False, True])
        >>> advance_returns(g, r, term, trunc, 0.5, "gymnasium")
        (array([1., 2.]), array([1., 2.]))
        >>> advance_returns(g, r, term, trunc, 0.5, "episodic")
        (array([2., 2.]), array([0., 0.]))
    """
    if semantics == "gymnasium":
        # The exact expression of gymnasium's wrappers: in the vector wrapper, a float32
        # accumulator times gamma stays float32, times (1 - terminated) (int) becomes float64, and
        # the sum is rounded back to float32 on assignment.
        seen = (returns * gamma * (1 - terminated) + reward).astype(returns.dtype, copy=False)
        return seen, seen
    seen = (returns * gamma + reward).astype(returns.dtype, copy=False)
    done = terminated | truncated
    if not np.count_nonzero(done):
        return seen, seen  # nothing to zero: no copy
    carried = seen.copy()
    np.copyto(carried, 0, where=done)  # cheaper than boolean-mask assignment
    return seen, carried


def advance_return(
    g: float, r: float, terminated: bool, truncated: bool, gamma: float, gymnasium: bool
) -> tuple[float, float]:
    """:func:`advance_returns` for one env on floats (``gymnasium`` False: sb3 and episodic).

    The scalar loop shape of the same formulas, the same operations in the same order: plain
    Python that numba also compiles (the reward pipeline's fused kernel calls it per env).

    Example:
        >>> advance_return(2.0, 1.0, True, False, 0.5, True)
        (1.0, 1.0)
        >>> advance_return(2.0, 1.0, False, True, 0.5, False)
        (2.0, 0.0)
    """
    if gymnasium:
        seen = g * gamma * (1 - terminated) + r
        return seen, seen
    seen = g * gamma + r
    return seen, (0.0 if (terminated or truncated) else seen)


def scale_rewards(reward: np.ndarray, scale: float, clip: Clip) -> np.ndarray:
    """``clip(r / scale, low, high)``, or ``r / scale`` when ``clip`` is None.

    Example:
        >>> scale_rewards(np.array([1.0, -30.0]), 2.0, (-10.0, 10.0))
        array([  0.5, -10. ])
    """
    out = reward / scale
    if clip is not None:
        np.clip(out, clip[0], clip[1], out=out)
    return out


class ReturnScaling(StatsNormalizer):
    r"""Divide each reward by the running std of a per-env discounted return ``G``.

    ``r̃_t = clip(r_t / √(σ²_t + ε))``, where ``σ²_t`` is the running population variance (Chan et
    al., 1979; :mod:`~rewardlab.normalize.running_stats`, starting from mean 0, variance 1,
    count 1e-4) of every value ``G`` has taken so far, updated *before* ``r_t`` is divided. Per
    step, for each env (:func:`advance_returns`)::

        gymnasium:  G ← γ·(1 − terminated)·G + r;  update σ²;  r̃ = r/√(σ²+ε)
        sb3:        G ← γ·G + r;  update σ²;  r̃ = clip(r/√(σ²+ε), −10, 10);
                    then G ← 0 if terminated or truncated
        episodic:   G ← γ·G + r;  update σ²;  r̃ = r/√(σ²+ε);
                    then G ← 0 if terminated or truncated

    The statistics of a step's envs enter as one batch (batch mean and variance by ``np.mean`` /
    ``np.var``), as in the reference wrappers. Reward scaling of this kind is from OpenAI Baselines'
    ``VecNormalize``; Engstrom et al. (2020, "Implementation Matters in Deep Policy Gradients")
    measured its effect on PPO.

    Args:
        gamma: the discount of the accumulator, in [0, 1]; normally the learner's discount.
        semantics: ``"episodic"`` (default), ``"gymnasium"`` or ``"sb3"``; see the notes.
        epsilon: ``ε > 0`` under the square root.
        clip: ``"auto"`` (±10 for ``"sb3"``, none otherwise), ``None`` (never clip), a bound
            ``c > 0`` for ``[−c, c]``, or a pair ``(low, high)``.
        accumulator_dtype: ``"float64"`` (default) or ``"float32"``; Gymnasium's *vector*
            ``NormalizeReward`` keeps ``G`` in float32, so pass ``"float32"`` to match it bit for
            bit (its single-env wrapper uses float64).

    Note:
        It divides by the std of a discounted return accumulator; it does not subtract a mean
        (a shift of every reward is a per-step bonus that can change the optimal policy in an
        episodic task, see :class:`~rewardlab.normalize.RewardZScore`). A positive rescaling
        leaves the optimal policy unchanged only while the scale is constant; it drifts while the
        statistics update, so freeze it for evaluation.

    Note:
        ``"gymnasium"`` reproduces ``gymnasium.wrappers.NormalizeReward`` (N = 1) and
        ``gymnasium.wrappers.vector.NormalizeReward`` with ``NEXT_STEP`` autoreset: ``G`` is reset
        on the terminating step itself, before adding ``r``, so the final reward is kept and
        carried into the next episode's return, and truncation never resets it. The vector
        wrapper skips the autoreset step after a done (``G`` untouched, not in the batch, the
        reward still divided); pass ``valid=False`` there to reproduce it. Its ``SAME_STEP`` mode
        (``G`` zeroed after a done step) is not reproduced. Gymnasium's single-env wrapper does
        not reset ``G`` on ``env.reset()``; its vector wrapper and SB3 do
        (:meth:`reset_returns`).

    Note:
        ``"sb3"`` reproduces the reward part of ``VecNormalize(norm_obs=False)``: SB3 VecEnvs have
        no autoreset steps, so ``valid`` is ignored (an ordinary step). Frozen, it matches
        ``training=False``: the statistics *and* ``G`` stop (``G`` is still zeroed at a done);
        ``"gymnasium"`` and ``"episodic"`` keep ``G`` running while frozen, as Gymnasium's
        ``update_running_mean=False`` does. SB3 returns float32; this returns float64.

    Note:
        ``"episodic"`` is SB3's accumulator for Gymnasium's episode boundaries: the final reward
        is included in the return it ends, then ``G`` restarts at both termination and truncation.
        Steps with ``valid=False`` (Gymnasium ``NEXT_STEP`` autoreset steps: no transition) are
        skipped entirely: ``G`` and the statistics are untouched and the output is 0.

    Example:
        >>> import numpy as np
        >>> rs = ReturnScaling(gamma=0.9)
        >>> no, yes = np.array([False]), np.array([True])
        >>> rs.normalize(np.array([1.0]), no, no)
        array([70.71421321])
        >>> rs.normalize(np.array([1.0]), yes, no)
        array([2.22142705])
        >>> float(rs.unnormalize(rs.normalize(np.array([2.0]), no, no))[0])
        2.0
        >>> rs.state_dict()["accumulator"], rs.subtracts_mean
        ([2.0], False)
    """

    subtracts_mean: ClassVar[bool] = False

    def __init__(
        self,
        gamma: float = 0.99,
        semantics: Semantics = "episodic",
        epsilon: float = 1e-8,
        clip: float | tuple[float, float] | Literal["auto"] | None = "auto",
        accumulator_dtype: Literal["float64", "float32"] = "float64",
    ) -> None:
        where = "ReturnScaling"
        self._gamma = check_gamma(gamma, where)
        if not isinstance(semantics, str) or semantics not in SEMANTICS:
            valid = "; ".join(f"{k!r}: {v}" for k, v in SEMANTICS.items())
            raise InvalidParameterError(
                f"{where}: unknown semantics {semantics!r}. Valid semantics are {valid}."
            )
        self._semantics: Semantics = semantics
        self._epsilon = check_positive(epsilon, "epsilon", where)
        if isinstance(clip, str):
            if clip != "auto":
                raise InvalidParameterError(
                    f"{where}: clip must be 'auto', None, a bound c > 0 or a pair (low, high), "
                    f"got {clip!r}. Example: clip=10.0."
                )
            clip = _SB3_CLIP if semantics == "sb3" else None
        self._clip = parse_clip(clip, where)
        if accumulator_dtype not in _DTYPES:
            raise InvalidParameterError(
                f"{where}: accumulator_dtype must be 'float64' or 'float32', got "
                f"{accumulator_dtype!r}. Use 'float32' only to match gymnasium's vector wrapper."
            )
        self._dtype_name = accumulator_dtype
        self._dtype = _DTYPES[accumulator_dtype]
        self._scalar_ok = accumulator_dtype == "float64"
        self._frozen = False
        self._g: np.ndarray | None = None
        self._set_stats(0.0, 1.0, INITIAL_COUNT)

    # --- configuration, read by the linter ---------------------------------------------------
    @property
    def gamma(self) -> float:
        """The accumulator's discount γ."""
        return self._gamma

    @property
    def semantics(self) -> Semantics:
        """``"episodic"``, ``"gymnasium"`` or ``"sb3"``."""
        return self._semantics

    # --- state ---------------------------------------------------------------------------------
    @property
    def num_envs(self) -> int | None:
        """N, fixed by the first :meth:`normalize` call (None before it)."""
        return None if self._g is None else int(self._g.shape[0])

    @property
    def accumulator(self) -> np.ndarray | None:
        """A float64 copy of the per-env accumulator ``G`` (None before the first call)."""
        return None if self._g is None else self._g.astype(np.float64)

    def _commit_batch(self, x: np.ndarray) -> None:
        b_mean, b_m2 = batch_moments(x)
        mean, var, count = combine_moments(
            self._mean, self._var, self._count, b_mean, b_m2, x.shape[0]
        )
        self._commit(mean, var, count)

    # --- the hot path --------------------------------------------------------------------------
    def normalize(
        self,
        reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        valid: np.ndarray | None = None,
    ) -> np.ndarray:
        """One env step for all N envs: update ``G`` and the statistics, return the scaled rewards.

        Args:
            reward: shape (N,), float (integer dtypes are cast losslessly).
            terminated: shape (N,), bool.
            truncated: shape (N,), bool.
            valid: shape (N,), bool, or None (all valid). False marks a Gymnasium ``NEXT_STEP``
                autoreset step; see the class notes for how each semantics treats it.

        Returns:
            shape (N,) float64.

        Raises:
            NonFiniteRewardError: a reward is NaN/inf (names the env), or the statistics overflow.
            TermShapeError: N differs from the first call's, or the arrays' shapes disagree.
            InvalidParameterError: a dtype is wrong (flags must be bool).
        """
        r, term, trunc, ok = step_arrays(
            reward, terminated, truncated, valid, "ReturnScaling.normalize"
        )
        return self.step(r, term, trunc, ok)

    def step(
        self,
        reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        valid: np.ndarray | None = None,
    ) -> np.ndarray:
        """:meth:`normalize` without input validation, for callers that guarantee float64 ``(N,)``
        finite rewards and bool ``(N,)`` flags (rewardlab's reward pipeline)."""
        r, term, trunc, ok = reward, terminated, truncated, valid
        n = r.shape[0]
        g = self.accumulator_buffer(n)
        if n == 1 and self._scalar_ok:
            one_ok = True if ok is None else bool(ok[0])
            return np.array([self._step_one(g, float(r[0]), bool(term[0]), bool(trunc[0]), one_ok)])
        return self._normalize_many(g, r, term, trunc, ok)

    def accumulator_buffer(self, n: int) -> np.ndarray:
        """The live per-env accumulator ``G`` (allocated as zeros on first use), not a copy.

        The reward pipeline's fused kernel advances it in place with this class's formulas
        (:func:`advance_return`); anyone else reads :attr:`accumulator`.

        Raises:
            TermShapeError: the accumulator was allocated for another number of envs.
        """
        g = self._g
        if g is None:
            g = self._g = np.zeros(n, dtype=self._dtype)
        elif g.shape[0] != n:
            raise TermShapeError(
                f"ReturnScaling.normalize: got rewards for {n} envs, but this normalizer "
                f"allocated its per-env return accumulators for {g.shape[0]} envs on its first "
                "call. Use one ReturnScaling per vector env, or load_state_dict() a state saved "
                f"with {n} accumulators."
            )
        return g

    def kernel_state(self, n: int) -> tuple[np.ndarray, float, float, float, bool]:
        """``(G, μ, σ², count, frozen)`` in one call, for the reward pipeline's fused kernel: the
        live accumulator (:meth:`accumulator_buffer`), the statistics and the freeze flag."""
        return self.accumulator_buffer(n), self._mean, self._var, self._count, self._frozen

    def step_one(
        self, reward: float, terminated: bool, truncated: bool, valid: bool = True
    ) -> float:
        """:meth:`step` for a single env on Python scalars (the reward pipeline's single-env path).

        The same operations in the same order as the batched path, on Python floats, so the
        numbers are identical (tested); the caller guarantees a finite ``reward``.
        """
        g = self._g
        if g is None:
            g = self._g = np.zeros(1, dtype=self._dtype)
        if g.shape[0] != 1 or not self._scalar_ok:
            ok = None if valid else np.zeros(1, dtype=bool)
            out = self.step(np.array([reward]), np.array([terminated]), np.array([truncated]), ok)
            return float(out[0])
        return self._step_one(g, reward, terminated, truncated, valid)

    def _step_one(self, g: np.ndarray, r: float, term: bool, trunc: bool, ok: bool) -> float:
        # Scalar twin of _normalize_many for N == 1 (float64): the same operations in the same
        # order on Python floats, so the numbers are identical (tested) at a fraction of the cost.
        sem = self._semantics
        if sem == "sb3" and self._frozen:  # SB3 training=False: G is not advanced, only zeroed
            g[0] = 0.0 if (term or trunc) else float(g[0])
        elif ok or sem == "sb3":
            gym = sem == "gymnasium"
            seen, carried = advance_return(g.item(), r, term, trunc, self._gamma, gym)
            if not self._frozen:
                # the batch of one sample: mean seen, variance 0 (as np.mean / np.var give
                # exactly); _commit inlined, this is the single-env hot path
                mean, var, count = combine_moments(self._mean, self._var, self._count, seen, 0.0, 1)
                if not (math.isfinite(mean) and math.isfinite(var)):
                    raise_nonfinite_stats(mean, var, "ReturnScaling.normalize")
                self._set_stats(mean, var, count)
            g[0] = carried
        elif sem == "episodic":
            return 0.0
        out = r / self._scale
        clip = self._clip
        if clip is not None:
            out = min(max(out, clip[0]), clip[1])
        return out

    def _normalize_many(
        self,
        g: np.ndarray,
        r: np.ndarray,
        term: np.ndarray,
        trunc: np.ndarray,
        ok: np.ndarray | None,
    ) -> np.ndarray:
        sem = self._semantics
        if sem == "sb3":
            if self._frozen:  # SB3 training=False: G is not advanced, only zeroed at a done
                carried = g.copy()
                carried[term | trunc] = 0
            else:
                seen, carried = advance_returns(g, r, term, trunc, self._gamma, sem)
                self._commit_batch(seen)
            self._g = carried
            return scale_rewards(r, self._scale, self._clip)
        n_ok = r.shape[0] if ok is None else np.count_nonzero(ok)  # 4x cheaper than ok.all()
        if n_ok == r.shape[0]:
            seen, carried = advance_returns(g, r, term, trunc, self._gamma, sem)
            if not self._frozen:
                self._commit_batch(seen)
            self._g = carried
            return scale_rewards(r, self._scale, self._clip)
        assert ok is not None
        skipped = ~ok
        if n_ok:
            # The accumulator is elementwise, so it is advanced for every env and kept only where
            # ok; the statistics take the valid envs' values alone.
            seen, carried = advance_returns(g, r, term, trunc, self._gamma, sem)
            if not self._frozen:
                self._commit_batch(seen[ok])
            np.copyto(carried, g, where=skipped)  # carried is a fresh array
            self._g = carried
        out = scale_rewards(r, self._scale, self._clip)
        if sem == "episodic":
            np.copyto(out, 0.0, where=skipped)
        return out

    # --- helpers around the hot path -----------------------------------------------------------
    def unnormalize(self, normalized: np.ndarray) -> np.ndarray:
        """``r̃ · √(σ² + ε)`` with the current statistics: the raw reward, unless it was clipped.

        Example:
            >>> ReturnScaling(epsilon=3.0).unnormalize(np.array([1.0, -0.5]))
            array([ 2., -1.])
        """
        return np.asarray(normalized, dtype=np.float64) * self._scale

    def reset_returns(self, mask: np.ndarray | None = None) -> None:
        """Zero ``G`` for all envs (or where ``mask``), as on an explicit ``env.reset()``.

        Gymnasium's vector ``NormalizeReward.reset`` and SB3's ``VecNormalize.reset`` do this;
        Gymnasium's single-env wrapper does not. Before the first call there is nothing to reset.
        """
        if self._g is None:
            return
        if mask is None:
            self._g = np.zeros_like(self._g)
            return
        m = np.asarray(mask)
        if m.dtype != np.bool_ or m.shape != self._g.shape:
            raise TermShapeError(
                f"ReturnScaling.reset_returns: mask must be a bool array of shape "
                f"{self._g.shape}, got dtype {m.dtype} shape {m.shape}."
            )
        g = self._g.copy()
        g[m] = 0
        self._g = g

    def merge_stats(self, other: ReturnScaling | RunningStats) -> None:
        """Combine another worker's statistics into these (Chan et al., see ``merge``).

        ``other`` must use the same semantics and gamma (its returns have another scale
        otherwise). Accumulators are per env and per worker, so they are not merged.

        Example:
            >>> a, b = ReturnScaling(), ReturnScaling()
            >>> f = np.array([False])
            >>> _ = a.normalize(np.array([1.0]), f, f); _ = b.normalize(np.array([3.0]), f, f)
            >>> a.merge_stats(b)
            >>> a.stats.count
            2.0002
        """
        if isinstance(other, ReturnScaling):
            for name in ("semantics", "gamma"):
                mine, theirs = getattr(self, name), getattr(other, name)
                if mine != theirs:
                    raise InvalidParameterError(
                        f"ReturnScaling.merge_stats: the other normalizer has {name}={theirs!r} "
                        f"but this one has {name}={mine!r}; only statistics of the same "
                        "accumulator can be merged. Merge normalizers built with the same "
                        "arguments."
                    )
        self._merge(other)

    def state_dict(self) -> dict[str, Any]:
        """Plain data (str, float, list, None) to save beside a checkpoint.

        Keys: ``type``, ``semantics``, ``gamma``, ``epsilon``, ``clip`` (None or ``[low, high]``),
        ``accumulator_dtype``, ``stats`` (``{"mean", "var", "count"}``) and ``accumulator``
        (None or one float per env). The frozen flag is a mode of use, not state, and is not
        included.
        """
        return {
            "type": "ReturnScaling",
            "semantics": self._semantics,
            "gamma": self._gamma,
            "epsilon": self._epsilon,
            "clip": None if self._clip is None else list(self._clip),
            "accumulator_dtype": self._dtype_name,
            "stats": self.stats.to_dict(),
            "accumulator": None if self._g is None else self._g.tolist(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output; the configuration must equal this object's.

        Raises:
            InvalidParameterError: a key is missing or unknown, the configuration (semantics,
                gamma, epsilon, clip, accumulator dtype) differs, or a value is invalid.
        """
        where = "ReturnScaling.load_state_dict"
        check_state_keys(state, _STATE_KEYS, where)
        if state["type"] != "ReturnScaling":
            raise InvalidParameterError(
                f"{where}: the state is of type {state['type']!r}, not 'ReturnScaling'. Load it "
                "into the normalizer class that saved it."
            )
        mine = self.state_dict()
        for key in ("semantics", "gamma", "epsilon", "clip", "accumulator_dtype"):
            if state[key] != mine[key]:
                raise InvalidParameterError(
                    f"{where}: the state was saved with {key}={state[key]!r} but this "
                    f"ReturnScaling has {key}={mine[key]!r}. Construct it with the saved "
                    "arguments (statistics of one configuration do not fit another)."
                )
        stats = RunningStats.from_dict(state["stats"], where=f"{where}: stats")
        acc = state["accumulator"]
        g = None if acc is None else _accumulator(acc, self._dtype, where)
        self._set_stats(stats.mean, stats.var, stats.count)
        self._g = g

    def __repr__(self) -> str:
        return (
            f"ReturnScaling(gamma={self._gamma!r}, semantics={self._semantics!r}, "
            f"epsilon={self._epsilon!r}, clip={self._clip!r})"
        )


def _accumulator(acc: object, dtype: type[np.floating[Any]], where: str) -> np.ndarray:
    if not isinstance(acc, list) or not acc:
        raise InvalidParameterError(
            f"{where}: accumulator must be None or a non-empty list of floats (one per env), got "
            f"{acc!r}."
        )
    for i, v in enumerate(acc):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InvalidParameterError(
                f"{where}: accumulator[{i}] must be a finite float, got {v!r}."
            )
    g = np.array(acc, dtype=dtype)
    if not np.array_equal(g.astype(np.float64), np.array(acc, dtype=np.float64)):
        raise InvalidParameterError(
            f"{where}: accumulator values are not representable in {np.dtype(dtype).name} "
            "without rounding; the state was not saved by a normalizer with this dtype."
        )
    return g
