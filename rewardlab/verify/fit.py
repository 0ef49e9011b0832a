"""'Is my shaping potential-based?' — fit ``F(s,a,s') ≈ γ·Φ(s') − Φ(s)`` by least squares."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from rewardlab.checks import check_gamma
from rewardlab.errors import InvalidParameterError

__all__ = ["PotentialFit", "fit_potential"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PotentialFit:
    """Result of :func:`fit_potential`.

    Attributes:
        potential_based: the verdict: every sample fits ``γΦ(s') − Φ(s)`` within the tolerance and
            ``F`` does not depend on the action.
        potential: tabular Φ of shape ``(n_states,)`` (NaN for states never seen), else ``None``.
        weights: feature weights ``w``, ``Φ(x) = features(x) @ w`` (feature mode), else ``None``.
        residual_rms: root mean square of ``fitted − F``.
        residual_max: largest ``|fitted − F|``.
        relative_residual: ``residual_rms / rms(F)`` (0 when F is identically 0).
        tolerance: the bound ``atol + rtol·max|F|`` that ``residual_max`` was compared with.
        action_dependent: some ``(s, s')`` pair (same termination flag) got different ``F`` for
            different actions — impossible for a potential-based shaping.
        action_examples: up to 5 such pairs: ``{"sample", "state", "next_state", "values"}``.
        worst: the worst-fitting samples, largest residual first.
        n_samples: number of samples fitted.
        gamma: the discount used.
    """

    potential_based: bool
    potential: FloatArray | None
    weights: FloatArray | None
    residual_rms: float
    residual_max: float
    relative_residual: float
    tolerance: float
    action_dependent: bool
    action_examples: list[dict[str, Any]]
    worst: list[dict[str, Any]]
    n_samples: int
    gamma: float
    features: Callable[[Any], Any] | None = field(default=None, repr=False)

    @property
    def verdict(self) -> str:
        """One line saying yes or no, and why."""
        if self.potential_based:
            return (
                f"potential-based: F = γΦ(s') − Φ(s) fits all {self.n_samples} samples "
                f"(max residual {self.residual_max:.3g} ≤ {self.tolerance:.3g})"
            )
        if self.action_dependent:
            ex = self.action_examples[0]
            return (
                f"not potential-based: F depends on the action (at s={ex['state']}, "
                f"s'={ex['next_state']}: {ex['values']}); a potential-based F is a function of "
                "(s, s') only"
            )
        return (
            f"not potential-based: max residual {self.residual_max:.3g} > tolerance "
            f"{self.tolerance:.3g} (relative rms residual {self.relative_residual:.3g})"
        )

    def predict(self, obs: Any) -> FloatArray:
        """Φ of a batch: state indices (tabular) or observations (feature mode)."""
        if self.potential is not None:
            return np.asarray(self.potential[np.asarray(obs, dtype=np.int64)])
        assert self.weights is not None and self.features is not None
        return np.asarray(self.features(np.asarray(obs)) @ self.weights, dtype=np.float64)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serializable summary (NaN potentials become ``None``)."""

        def clean(a: FloatArray | None) -> list[float | None] | None:
            if a is None:
                return None
            return [float(x) if np.isfinite(x) else None for x in a]

        return {
            "potential_based": self.potential_based,
            "verdict": self.verdict,
            "potential": clean(self.potential),
            "weights": clean(self.weights),
            "residual_rms": self.residual_rms,
            "residual_max": self.residual_max,
            "relative_residual": self.relative_residual,
            "tolerance": self.tolerance,
            "action_dependent": self.action_dependent,
            "action_examples": self.action_examples,
            "worst": self.worst,
            "n_samples": self.n_samples,
            "gamma": self.gamma,
        }


def _default_features(obs: Any) -> FloatArray:
    x = np.asarray(obs, dtype=np.float64).reshape(len(obs), -1)
    return np.concatenate([x, np.ones((x.shape[0], 1))], axis=1)


def _item(x: Any) -> Any:
    arr = np.asarray(x)
    return arr.item() if arr.ndim == 0 else arr.tolist()


def fit_potential(
    states: ArrayLike,
    next_states: ArrayLike,
    shaping: ArrayLike,
    *,
    gamma: float,
    actions: ArrayLike | None = None,
    terminated: ArrayLike | None = None,
    n_states: int | None = None,
    features: Callable[[Any], Any] | None = None,
    atol: float = 1e-8,
    rtol: float = 1e-5,
    n_worst: int = 10,
) -> PotentialFit:
    """Fit Φ to sampled shaping values by least squares and say whether F is potential-based.

    Model (Ng et al. 1999): ``F_i = γ·(1 − terminated_i)·Φ(s'_i) − Φ(s_i)`` — on termination the
    next state's potential is 0, as rewardlab's shaping wrappers compute it. Solved as
    ``min_Φ ‖M Φ − F‖₂`` with ``M`` the sparse ``N × S`` design (tabular, LSMR, minimum-norm) or
    ``N × d`` over features ``φ(x)`` with ``Φ(x) = φ(x)·w`` (dense ``lstsq``). The verdict is yes
    iff ``max_i |residual_i| ≤ atol + rtol·max|F|`` and F does not depend on the action: a
    potential-based F takes one value per ``(s, s', terminated)``.

    Args:
        states, next_states: integer state indices ``(N,)`` (tabular), or observation batches
            ``(N, ...)`` (feature mode, also used when ``features`` is given).
        shaping: the sampled ``F(s, a, s')``, ``(N,)``; e.g. the shaping term's value from
            ``info["reward_terms"]`` while stepping an env wrapped with rewardlab.
        gamma: the discount the shaping was built for.
        actions: the sampled actions ``(N, ...)``; enables the action-dependence check.
        terminated: termination flags ``(N,)`` (default all False). Truncation is not
            termination: a truncated step keeps ``Φ(s')``.
        n_states: size of the returned tabular potential (default ``max(index) + 1``).
        features: ``φ(obs_batch) -> (N, d)``; default the flattened observation plus a constant.
        atol, rtol: the tolerance of the verdict.
        n_worst: how many worst-fitting samples to report.

    Note:
        Only differences are identified from ``(s, s')`` pairs when ``γ = 1`` (Φ + c gives the same
        F): the minimum-norm solution has zero mean over each connected set of states. With
        ``γ < 1`` a path without a cycle or termination also leaves one degree of freedom.

    Example:
        >>> import numpy as np
        >>> phi = np.array([0.0, -1.0, -2.0])
        >>> s = np.array([0, 1, 2, 1, 0]); s2 = np.array([1, 2, 1, 0, 0])
        >>> fit = fit_potential(s, s2, 0.9 * phi[s2] - phi[s], gamma=0.9)
        >>> fit.potential_based, np.round(fit.potential, 6).tolist()
        (True, [0.0, -1.0, -2.0])
    """
    g = check_gamma(gamma, "fit_potential")
    f = np.asarray(shaping, dtype=np.float64).reshape(-1)
    n = f.size
    s_arr, s2_arr = np.asarray(states), np.asarray(next_states)
    if n == 0 or len(s_arr) != n or len(s2_arr) != n:
        raise InvalidParameterError(
            f"fit_potential: states, next_states and shaping need the same number N >= 1 of "
            f"samples, got {len(s_arr)}, {len(s2_arr)} and {n}."
        )
    if not np.all(np.isfinite(f)):
        i = int(np.flatnonzero(~np.isfinite(f))[0])
        raise InvalidParameterError(f"fit_potential: shaping[{i}] = {float(f[i])!r} is not finite.")
    term = np.zeros(n, bool) if terminated is None else np.asarray(terminated, bool).reshape(-1)
    if term.size != n:
        raise InvalidParameterError(
            f"fit_potential: terminated must have N = {n} flags, got {term.size}."
        )
    carry = g * (~term)
    tabular = features is None and np.issubdtype(s_arr.dtype, np.integer) and s_arr.ndim == 1
    potential: FloatArray | None = None
    weights: FloatArray | None = None
    if tabular:
        si, s2i = s_arr.astype(np.int64), s2_arr.astype(np.int64)
        if si.min() < 0 or s2i.min() < 0:
            raise InvalidParameterError("fit_potential: state indices must be >= 0.")
        size = int(max(si.max(), s2i.max())) + 1 if n_states is None else int(n_states)
        if max(si.max(), s2i.max()) >= size:
            raise InvalidParameterError(
                f"fit_potential: a state index {int(max(si.max(), s2i.max()))} is >= "
                f"n_states={size}."
            )
        used = np.zeros(size, bool)
        used[si] = True
        used[s2i[~term]] = True
        cols = np.flatnonzero(used)
        where = np.full(size, -1, np.int64)
        where[cols] = np.arange(cols.size)
        rows = np.concatenate([np.arange(n), np.arange(n)])
        cc = np.concatenate([where[si], where[s2i]])
        vals = np.concatenate([-np.ones(n), carry])
        keep = cc >= 0
        design = sp.csr_matrix((vals[keep], (rows[keep], cc[keep])), shape=(n, cols.size))
        sol = spla.lsmr(
            design, f, atol=1e-15, btol=1e-15, conlim=1e12, maxiter=50 * cols.size + 100
        )
        x = np.asarray(sol[0])
        fitted = np.asarray(design @ x)
        potential = np.full(size, np.nan)
        potential[cols] = x
    else:
        feat = features or _default_features
        phi_s = np.asarray(feat(s_arr), dtype=np.float64)
        phi_s2 = np.asarray(feat(s2_arr), dtype=np.float64)
        if phi_s.ndim != 2 or phi_s.shape[0] != n or phi_s2.shape != phi_s.shape:
            raise InvalidParameterError(
                f"fit_potential: features must map a batch of N = {n} observations to an (N, d) "
                f"array, got shapes {phi_s.shape} and {phi_s2.shape}."
            )
        design_d = carry[:, None] * phi_s2 - phi_s
        w_fit = np.asarray(np.linalg.lstsq(design_d, f, rcond=None)[0], dtype=np.float64)
        fitted = design_d @ w_fit
        weights = w_fit
    resid = fitted - f
    r_abs = np.abs(resid)
    tol = float(atol + rtol * np.max(np.abs(f)))
    rms_f = float(np.sqrt(np.mean(f * f)))
    rms_r = float(np.sqrt(np.mean(resid * resid)))
    dep, examples = _action_dependence(s_arr, s2_arr, term, actions, f, tol)
    order = np.argsort(-r_abs, kind="stable")[: max(0, int(n_worst))]
    worst = [
        {
            "sample": int(i),
            "state": _item(s_arr[i]),
            "action": None if actions is None else _item(np.asarray(actions)[i]),
            "next_state": _item(s2_arr[i]),
            "terminated": bool(term[i]),
            "shaping": float(f[i]),
            "fitted": float(fitted[i]),
            "residual": float(resid[i]),
        }
        for i in order
    ]
    ok = bool(r_abs.max() <= tol) and not dep
    return PotentialFit(
        potential_based=ok,
        potential=potential,
        weights=weights,
        residual_rms=rms_r,
        residual_max=float(r_abs.max()),
        relative_residual=rms_r / rms_f if rms_f > 0 else 0.0,
        tolerance=tol,
        action_dependent=dep,
        action_examples=examples,
        worst=worst,
        n_samples=n,
        gamma=g,
        features=None if tabular else (features or _default_features),
    )


def _action_dependence(
    s: np.ndarray,
    s2: np.ndarray,
    term: np.ndarray,
    actions: ArrayLike | None,
    f: FloatArray,
    tol: float,
) -> tuple[bool, list[dict[str, Any]]]:
    """Does F differ between actions for the same (s, s', terminated)?"""
    if actions is None:
        return False, []
    n = f.size
    act = np.asarray(actions).reshape(n, -1)
    key_cols = [
        np.asarray(s, dtype=np.float64).reshape(n, -1),
        np.asarray(s2, dtype=np.float64).reshape(n, -1),
        term.reshape(n, 1).astype(np.float64),
    ]
    _, group = np.unique(np.concatenate(key_cols, axis=1), axis=0, return_inverse=True)
    group = group.reshape(-1)
    _, act_id = np.unique(act, axis=0, return_inverse=True)
    act_id = act_id.reshape(-1)
    n_act = int(act_id.max()) + 1
    pair = group * n_act + act_id
    upair, inv = np.unique(pair, return_inverse=True)
    means = np.bincount(inv, weights=f) / np.bincount(inv)
    pgroup = upair // n_act
    lo = np.full(int(group.max()) + 1, np.inf)
    hi = np.full(int(group.max()) + 1, -np.inf)
    np.minimum.at(lo, pgroup, means)
    np.maximum.at(hi, pgroup, means)
    spread = hi - lo
    bad = np.flatnonzero(spread > tol)
    if bad.size == 0:
        return False, []
    examples = []
    for gi in bad[np.argsort(-spread[bad])][:5]:
        members = np.flatnonzero(group == gi)
        first = int(members[0])
        values: dict[str, float] = {}
        for i in members:
            values.setdefault(str(_item(np.asarray(actions)[i])), float(f[i]))
        examples.append(
            {
                "sample": first,
                "state": _item(np.asarray(s)[first]),
                "next_state": _item(np.asarray(s2)[first]),
                "values": values,
            }
        )
    return True, examples
