"""EPIC distance between reward functions (Gleave, Dennis, Legg, Russell & Leike, ICLR 2021).

EPIC ("Equivalent-Policy Invariant Comparison") first canonicalizes each reward, removing
potential shaping::

    C(R)(s, a, s') = R(s, a, s') + γ·E[R(s', A, S')] − E[R(s, A, S')] − γ·E[R(S, A, S')]

with ``S, S' ~ D_S`` and ``A ~ D_A`` independent, then takes the Pearson distance of the
canonical rewards over a coverage distribution ``D`` of transitions::

    D_EPIC(R1, R2) = sqrt((1 − ρ(C(R1), C(R2))) / 2),  ρ = Pearson correlation under D.

It is a pseudometric in [0, 1]: 0 exactly when ``R2 = λ·R1 + γΦ(s') − Φ(s) + c`` with λ > 0 (then
every MDP has the same optimal policies for both), 1 for a reward and its negation.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rewardlab.checks import check_gamma
from rewardlab.errors import InvalidParameterError

__all__ = ["EpicEstimate", "canonicalize", "epic_distance", "pearson_distance"]

FloatArray = NDArray[np.float64]
RewardFn = Callable[[Any, Any, Any], Any]
_CHUNK_EVALS = 2**15
Sampler = Callable[[int, np.random.Generator], Any]


@dataclass(frozen=True)
class EpicEstimate:
    """A sample-based EPIC distance with a bootstrap confidence interval.

    Attributes:
        distance: the point estimate.
        ci: ``(low, high)`` percentile bootstrap interval at level ``confidence``.
        confidence: the interval's level, e.g. 0.95.
        n_samples: coverage transitions used for the Pearson correlation.
        n_mean_samples: samples ``(A, S')`` per expectation in the canonicalization.
    """

    distance: float
    ci: tuple[float, float]
    confidence: float
    n_samples: int
    n_mean_samples: int

    def __float__(self) -> float:
        return self.distance


def _dist(x: ArrayLike | None, n: int, name: str) -> FloatArray:
    if x is None:
        return np.full(n, 1.0 / n)
    d = np.asarray(x, dtype=np.float64)
    if d.shape != (n,) or not np.all(np.isfinite(d)) or np.any(d < 0) or d.sum() <= 0:
        raise InvalidParameterError(
            f"epic_distance: {name} must be a non-negative (n,) = ({n},) array with a positive "
            f"sum, got shape {d.shape}."
        )
    return d / d.sum()


def _as_table(reward: ArrayLike, name: str) -> FloatArray:
    r = np.asarray(reward, dtype=np.float64)
    if r.ndim == 2:
        r = np.broadcast_to(r[:, :, None], (*r.shape, r.shape[0]))
    if r.ndim != 3 or r.shape[0] != r.shape[2]:
        raise InvalidParameterError(
            f"epic_distance: {name} must be a tabular reward R(s, a, s') of shape (S, A, S) or "
            f"r(s, a) of shape (S, A), got shape {np.shape(reward)}. For continuous rewards pass "
            "a vectorized callable with state_sampler and action_sampler."
        )
    if not np.all(np.isfinite(r)):
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(r))[0])
        raise InvalidParameterError(
            f"epic_distance: {name}{idx} = {float(r[idx])!r} is not finite."
        )
    return r


def canonicalize(
    reward: ArrayLike,
    gamma: float,
    *,
    state_dist: ArrayLike | None = None,
    action_dist: ArrayLike | None = None,
) -> FloatArray:
    """EPIC's canonically shaped reward of a tabular ``R(s, a, s')`` (Gleave et al. 2021, Def. 4.1).

    ``C(R)(s,a,s') = R(s,a,s') + γ·m(s') − m(s) − γ·M`` with ``m(x) = E_{A~D_A, S'~D_S}[R(x,A,S')]``
    and ``M = E_{S~D_S}[m(S)]``; ``D_S``, ``D_A`` default to uniform. ``C(R + γΦ(s') − Φ(s)) =
    C(R)`` for every Φ, and ``C`` is linear.

    Example:
        >>> import numpy as np
        >>> phi = np.array([0.0, 1.0])
        >>> pure_shaping = 0.9 * phi[None, None, :] - phi[:, None, None]  # one action
        >>> bool(np.abs(canonicalize(pure_shaping, 0.9)).max() < 1e-12)
        True
        >>> arrive = np.zeros((2, 1, 2)); arrive[:, :, 1] = 1.0   # +1 for arriving in state 1
        >>> canonicalize(arrive, 0.9)[:, 0, :].tolist()            # = 1[s' = 1] − 1/2
        [[-0.5, 0.5], [-0.5, 0.5]]
    """
    g = check_gamma(gamma, "canonicalize")
    r = _as_table(reward, "reward")
    n_s, n_a = r.shape[0], r.shape[1]
    ds = _dist(state_dist, n_s, "state_dist")
    da = _dist(action_dist, n_a, "action_dist")
    m = np.einsum("xas,a,s->x", r, da, ds)
    total = float(ds @ m)
    return np.asarray(r + g * m[None, None, :] - m[:, None, None] - g * total)


def pearson_distance(x: ArrayLike, y: ArrayLike, weights: ArrayLike | None = None) -> float:
    """``sqrt((1 − ρ)/2)`` with ρ the (weighted) Pearson correlation of ``x`` and ``y``.

    Two constant inputs are at distance 0; a constant and a non-constant input raise, because
    their correlation is undefined (EPIC: a reward that canonicalizes to a constant is equivalent
    to the zero reward, which induces no preference at all).

    Example:
        >>> pearson_distance([1.0, 2.0, 3.0], [-2.0, -4.0, -6.0])
        1.0
    """
    xa = np.asarray(x, dtype=np.float64).ravel()
    ya = np.asarray(y, dtype=np.float64).ravel()
    if xa.shape != ya.shape:
        raise InvalidParameterError(
            f"pearson_distance: x and y need the same size, got {xa.size} and {ya.size}."
        )
    w = np.full(xa.size, 1.0 / xa.size) if weights is None else np.asarray(weights, float).ravel()
    if w.shape != xa.shape or np.any(w < 0) or not w.sum() > 0:
        raise InvalidParameterError(
            f"pearson_distance: weights must be non-negative with a positive sum and size "
            f"{xa.size}, got size {w.size}."
        )
    w = w / w.sum()
    xc = xa - w @ xa
    yc = ya - w @ ya
    vx, vy = float(w @ (xc * xc)), float(w @ (yc * yc))
    scale = max(float(np.max(np.abs(xa))) if xa.size else 0.0, 1e-300)
    scale_y = max(float(np.max(np.abs(ya))) if ya.size else 0.0, 1e-300)
    zero_x = vx <= (1e-12 * scale) ** 2
    zero_y = vy <= (1e-12 * scale_y) ** 2
    if zero_x and zero_y:
        return 0.0
    if zero_x or zero_y:
        which = "first" if zero_x else "second"
        raise InvalidParameterError(
            f"pearson_distance: the {which} input is constant over the coverage (variance "
            f"{vx if zero_x else vy:.3g}), so the correlation is undefined. In EPIC this means the "
            "reward is a potential shaping of a constant, equivalent to the zero reward; compare "
            "rewards that express a preference, or widen the coverage distribution."
        )
    # sqrt((1 − ρ)/2) = ‖x̂ − ŷ‖/2 for standardized x̂, ŷ: no cancellation when ρ ≈ 1
    diff = xc / math.sqrt(vx) - yc / math.sqrt(vy)
    return min(1.0, math.sqrt(max(0.0, float(w @ (diff * diff)))) / 2.0)


@overload
def epic_distance(
    r1: ArrayLike,
    r2: ArrayLike,
    gamma: float,
    *,
    coverage: ArrayLike | None = None,
    state_dist: ArrayLike | None = None,
    action_dist: ArrayLike | None = None,
) -> float: ...


@overload
def epic_distance(
    r1: RewardFn,
    r2: RewardFn,
    gamma: float,
    *,
    state_sampler: Sampler,
    action_sampler: Sampler,
    transitions: tuple[Any, Any, Any] | None = None,
    n_samples: int = 4096,
    n_mean_samples: int = 4096,
    n_bootstrap: int = 1000,
    confidence: float = 0.95,
    seed: int | np.random.Generator = 0,
    chunk_size: int | None = None,
) -> EpicEstimate: ...


def epic_distance(
    r1: Any,
    r2: Any,
    gamma: float,
    *,
    coverage: ArrayLike | None = None,
    state_dist: ArrayLike | None = None,
    action_dist: ArrayLike | None = None,
    state_sampler: Sampler | None = None,
    action_sampler: Sampler | None = None,
    transitions: tuple[Any, Any, Any] | None = None,
    n_samples: int = 4096,
    n_mean_samples: int = 4096,
    n_bootstrap: int = 1000,
    confidence: float = 0.95,
    seed: int | np.random.Generator = 0,
    chunk_size: int | None = None,
) -> float | EpicEstimate:
    """EPIC pseudometric ``sqrt((1 − ρ(C(R1), C(R2)))/2)`` (Gleave et al. 2021); see the module doc.

    **Tabular (exact)**: ``r1``, ``r2`` are ``(S, A, S)`` arrays ``R(s, a, s')`` (or ``(S, A)``).
    ``coverage`` is the distribution ``D`` of the Pearson correlation: ``None`` (uniform over all
    ``(s, a, s')``), ``(S, A, S)`` weights, or ``(S,)`` state weights ``w`` meaning
    ``D = w ⊗ D_A ⊗ w``. ``state_dist`` / ``action_dist`` are the canonicalization distributions
    ``D_S`` / ``D_A`` (default uniform). Returns a float.

    **Sample-based**: ``r1``, ``r2`` are vectorized callables ``R(s, a, s') -> (n,)`` over batches
    with a leading dimension. ``state_sampler(n, rng)`` draws ``D_S``, ``action_sampler(n, rng)``
    draws ``D_A``. Coverage transitions are ``transitions=(s, a, s')`` (e.g. from rollouts) or,
    by default, ``n_samples`` draws of ``S ~ D_S, A ~ D_A, S' ~ D_S``. Each expectation
    ``E[R(x, A, S')]`` is the mean over the same ``n_mean_samples`` draws of ``(A, S')``; the
    constant ``γ·E[R(S, A, S')]`` is dropped (a constant does not change ρ). Returns an
    :class:`EpicEstimate` with a percentile bootstrap interval that resamples both the coverage
    transitions and the mean samples (in 16 groups). Cost: ``2·n_samples·n_mean_samples``
    evaluations of each reward, in chunks of ``chunk_size`` coverage states.

    Example:
        >>> import numpy as np
        >>> rng = np.random.default_rng(0)
        >>> r = rng.normal(size=(4, 2, 4)); phi = rng.normal(size=4)
        >>> shaped = 2.0 * r + 0.9 * phi[None, None, :] - phi[:, None, None]
        >>> round(epic_distance(r, shaped, gamma=0.9), 9), round(epic_distance(r, -r, 0.9), 9)
        (0.0, 1.0)
    """
    g = check_gamma(gamma, "epic_distance")
    if callable(r1) or callable(r2):
        if not (callable(r1) and callable(r2)):
            raise InvalidParameterError(
                "epic_distance: pass two tabular arrays or two vectorized callables, got "
                f"{type(r1).__name__} and {type(r2).__name__}."
            )
        if state_sampler is None or action_sampler is None:
            raise InvalidParameterError(
                "epic_distance: callable rewards need state_sampler(n, rng) and "
                "action_sampler(n, rng) for the canonicalization distributions D_S and D_A."
            )
        return _epic_sampled(
            r1,
            r2,
            g,
            state_sampler,
            action_sampler,
            transitions,
            n_samples,
            n_mean_samples,
            n_bootstrap,
            confidence,
            seed,
            chunk_size,
        )
    t1, t2 = _as_table(r1, "r1"), _as_table(r2, "r2")
    if t1.shape != t2.shape:
        raise InvalidParameterError(
            f"epic_distance: r1 and r2 must have the same shape, got {t1.shape} and {t2.shape}."
        )
    n_s, n_a = t1.shape[0], t1.shape[1]
    c1 = canonicalize(t1, g, state_dist=state_dist, action_dist=action_dist)
    c2 = canonicalize(t2, g, state_dist=state_dist, action_dist=action_dist)
    weights: FloatArray | None
    if coverage is None:
        weights = None
    else:
        cov = np.asarray(coverage, dtype=np.float64)
        if cov.shape == (n_s,):
            da = _dist(action_dist, n_a, "action_dist")
            ws = _dist(cov, n_s, "coverage")
            weights = np.einsum("s,a,t->sat", ws, da, ws)
        elif cov.shape == t1.shape:
            if not np.all(np.isfinite(cov)) or np.any(cov < 0) or not cov.sum() > 0:
                raise InvalidParameterError(
                    "epic_distance: coverage weights must be finite, non-negative, with a "
                    "positive sum."
                )
            weights = cov
        else:
            raise InvalidParameterError(
                f"epic_distance: coverage must be None, (S,) = ({n_s},) state weights or "
                f"(S, A, S) = {t1.shape} transition weights, got shape {cov.shape}."
            )
    return pearson_distance(c1, c2, weights)


def _evaluate(fn: RewardFn, s: Any, a: Any, s2: Any, n: int, name: str) -> FloatArray:
    out = np.asarray(fn(s, a, s2), dtype=np.float64)
    if out.shape != (n,):
        out = out.reshape(-1) if out.size == n else out
        if out.shape != (n,):
            raise InvalidParameterError(
                f"epic_distance: reward {name} returned shape {np.shape(out)} for a batch of {n}; "
                "it must be vectorized and return one value per transition."
            )
    return out


def _epic_sampled(
    r1: RewardFn,
    r2: RewardFn,
    gamma: float,
    state_sampler: Sampler,
    action_sampler: Sampler,
    transitions: tuple[Any, Any, Any] | None,
    n_samples: int,
    n_mean_samples: int,
    n_bootstrap: int,
    confidence: float,
    seed: int | np.random.Generator,
    chunk_size: int | None,
) -> EpicEstimate:
    for name, v in (("n_samples", n_samples), ("n_mean_samples", n_mean_samples)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 2:
            raise InvalidParameterError(
                f"epic_distance: {name} must be an integer >= 2, got {v!r}."
            )
    if not 0.0 < confidence < 1.0:
        raise InvalidParameterError(
            f"epic_distance: confidence must be in (0, 1), got {confidence!r}."
        )
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    if transitions is None:
        s = np.asarray(state_sampler(n_samples, rng))
        a = np.asarray(action_sampler(n_samples, rng))
        s2 = np.asarray(state_sampler(n_samples, rng))
    else:
        s, a, s2 = (np.asarray(x) for x in transitions)
        if not (len(s) == len(a) == len(s2)) or len(s) < 2:
            raise InvalidParameterError(
                "epic_distance: transitions must be (s, a, s') batches of one length >= 2, got "
                f"lengths {len(s)}, {len(a)}, {len(s2)}."
            )
    n = len(s)
    m = int(n_mean_samples)
    mean_a = np.asarray(action_sampler(m, rng))
    mean_s = np.asarray(state_sampler(m, rng))
    base1 = _evaluate(r1, s, a, s2, n, "r1")
    base2 = _evaluate(r2, s, a, s2, n, "r2")
    firsts = np.concatenate([s, s2], axis=0)  # E[R(x, A, S')] is needed for x = s and x = s'
    n_groups = min(16, m)
    bounds = np.linspace(0, m, n_groups + 1).astype(np.int64)
    g1 = np.empty((2 * n, n_groups))
    g2 = np.empty((2 * n, n_groups))
    # chunks of ~2^15 evaluations keep the batches in cache; the tiled mean samples are reused
    per = chunk_size or max(1, _CHUNK_EVALS // m)
    us_all = np.tile(mean_a, (min(per, 2 * n),) + (1,) * (mean_a.ndim - 1))
    ys_all = np.tile(mean_s, (min(per, 2 * n),) + (1,) * (mean_s.ndim - 1))
    for lo in range(0, 2 * n, per):
        hi = min(2 * n, lo + per)
        c = hi - lo
        xs = np.repeat(firsts[lo:hi], m, axis=0)
        us, ys = us_all[: c * m], ys_all[: c * m]
        v1 = _evaluate(r1, xs, us, ys, c * m, "r1").reshape(c, m)
        v2 = _evaluate(r2, xs, us, ys, c * m, "r2").reshape(c, m)
        g1[lo:hi] = np.add.reduceat(v1, bounds[:-1], axis=1)
        g2[lo:hi] = np.add.reduceat(v2, bounds[:-1], axis=1)
    sizes = np.diff(bounds).astype(np.float64)

    def canon(base: FloatArray, groups: FloatArray, w: FloatArray) -> FloatArray:
        means = groups @ w / float(sizes @ w)
        return base + gamma * means[n:] - means[:n]

    ones = np.ones(n_groups)
    point = pearson_distance(canon(base1, g1, ones), canon(base2, g2, ones))
    boots = _bootstrap(base1, base2, g1, g2, sizes, gamma, max(0, int(n_bootstrap)), rng, n_groups)
    if boots.size and np.isfinite(boots).any():
        alpha = (1.0 - confidence) / 2.0
        lo_q, hi_q = np.nanquantile(boots, [alpha, 1.0 - alpha])
        ci = (float(lo_q), float(hi_q))
    else:
        ci = (point, point)
    return EpicEstimate(point, ci, float(confidence), n, m)


def _bootstrap(
    base1: FloatArray,
    base2: FloatArray,
    g1: FloatArray,
    g2: FloatArray,
    sizes: FloatArray,
    gamma: float,
    n_boot: int,
    rng: np.random.Generator,
    n_groups: int,
    batch: int = 64,
) -> FloatArray:
    """Distances for resampled coverage rows and mean-sample groups, vectorized in batches."""
    n = base1.size
    out = np.empty(n_boot)
    for lo in range(0, n_boot, batch):
        b = min(batch, n_boot - lo)
        w = rng.multinomial(n_groups, np.full(n_groups, 1.0 / n_groups), size=b).T.astype(float)
        idx = rng.integers(0, n, size=(n, b))
        cols = np.arange(b)[None, :]
        canon = []
        for base, groups in ((base1, g1), (base2, g2)):
            means = groups @ w / (sizes @ w)[None, :]  # (2n, b)
            c = base[:, None] + gamma * means[n:] - means[:n]
            canon.append(c[idx, cols])
        x, y = canon
        x = x - x.mean(axis=0)
        y = y - y.mean(axis=0)
        vx = (x * x).mean(axis=0)
        vy = (y * y).mean(axis=0)
        ok = (vx > 0) & (vy > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            diff = x / np.sqrt(vx) - y / np.sqrt(vy)
            dist = np.minimum(1.0, np.sqrt((diff * diff).mean(axis=0)) / 2.0)
        out[lo : lo + b] = np.where(ok, dist, np.nan)
    return out
