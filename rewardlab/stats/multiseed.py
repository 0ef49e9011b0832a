"""Multi-seed statistics (studies and detectors), in rliable's conventions (Agarwal et al. 2021).

* **One data shape.** Scores are an array of shape ``(runs, tasks)`` — ``scores[n, m]`` is run
  ``n`` on task ``m``; a 1-D array is one task, ``(runs, 1)``. In a study the runs are the seeds
  and there is usually one task.
* **Metrics are plain callables** that map an array of shape ``(..., runs, tasks)`` to ``(...)``
  (so one call evaluates every bootstrap replicate at once): :func:`iqm`, :func:`mean`,
  :func:`median`, :func:`optimality_gap`, or your own.
* **Results are** ``(point, (low, high))``: the point estimate on the data and a 95 % percentile
  interval from the stratified bootstrap.
* **Randomness is explicit:** every resampling function takes an ``np.random.Generator``.

What is used, and why: numpy and :func:`scipy.stats.trim_mean`, not the ``rliable`` package.
``rliable`` 1.2 does install with current numpy/scipy, but it pulls in ``arch``, ``statsmodels``,
``pandas``, ``seaborn`` and ``absl-py`` (rewardlab's core dependencies are numpy, scipy and
gymnasium only), and it draws from numpy's global random state (``np.random.choice``) instead of
an explicit generator. :func:`scipy.stats.bootstrap` resamples one statistic per call and its
``rng`` argument needs scipy >= 1.15. The estimators below reproduce rliable's definitions
(``aggregate_iqm`` is the same ``trim_mean(·, 0.25)``; the stratified bootstrap resamples runs
independently within each task, as ``StratifiedBootstrap`` does; the probability of improvement
is the Mann–Whitney ``U / (m n)``), with these stated differences: :func:`median` pools runs and
tasks (rliable's ``aggregate_median`` is the median of per-task means, which with one task is the
mean), a learning curve's bootstrap reuses each replicate's run indices at every evaluation step
(rliable draws them per step; the interval at each step has the same distribution either way),
and with fewer than two runs an interval is undefined and returned as ``(nan, nan)`` instead of
the zero-width interval a bootstrap of one value gives.

Reference: R. Agarwal, M. Schwarzer, P. S. Castro, A. Courville, M. G. Bellemare, "Deep
reinforcement learning at the edge of the statistical precipice", NeurIPS 2021.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt
from scipy import stats as _sps

from rewardlab.errors import InvalidParameterError

__all__ = [
    "CONFIDENCE",
    "N_BOOT",
    "Estimate",
    "Metric",
    "as_scores",
    "bootstrap_difference",
    "curve_ci",
    "generalization_gap",
    "iqm",
    "mean",
    "median",
    "optimality_gap",
    "paired_difference_ci",
    "probability_of_improvement",
    "probability_of_improvement_ci",
    "seed_variance",
    "steps_to_threshold",
    "stratified_bootstrap_ci",
    "threshold",
]

FloatArray = npt.NDArray[np.float64]
#: A metric maps scores of shape ``(..., runs, tasks)`` to an array of shape ``(...)``.
Metric = Callable[[FloatArray], FloatArray]
#: ``(point, (low, high))``.
Estimate = tuple[float, tuple[float, float]]

#: Coverage of every interval (two-sided, percentile method).
CONFIDENCE = 0.95
#: Bootstrap replicates per interval. Agarwal et al. use 2,000 for curves and profiles; with 2,000
#: the Monte Carlo error of a 2.5 % quantile is about 0.1 standard errors of the statistic.
N_BOOT = 2000
#: Largest number of resampled values held in memory at once (chunks of replicates).
_CHUNK_ELEMENTS = 4_000_000


# ---------------------------------------------------------------------------------------------
# Data shape
# ---------------------------------------------------------------------------------------------


def as_scores(x: npt.ArrayLike, name: str = "scores") -> FloatArray:
    """Return ``x`` as a finite float array of shape ``(runs, tasks)``; 1-D means one task.

    Example:
        >>> as_scores([1, 2, 3]).shape
        (3, 1)
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(
            f"stats: {name} must be an array of real numbers (runs x tasks), got "
            f"{type(x).__name__} ({exc})."
        ) from exc
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InvalidParameterError(
            f"stats: {name} must have shape (runs,) or (runs, tasks) with at least one run, got "
            f"shape {arr.shape}. Pass one score per seed (and per task)."
        )
    if not np.isfinite(arr).all():
        idx = tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])
        raise InvalidParameterError(
            f"stats: {name} must be finite, but {name}{list(idx)} = {float(arr[idx])!r}. Drop "
            "failed runs before computing statistics."
        )
    return arr


def _pooled(scores: FloatArray) -> FloatArray:
    """``(..., runs, tasks)`` -> ``(..., runs * tasks)``."""
    s = np.asarray(scores, dtype=np.float64)
    return s.reshape(*s.shape[:-2], s.shape[-2] * s.shape[-1])


# ---------------------------------------------------------------------------------------------
# Metrics: (..., runs, tasks) -> (...)
# ---------------------------------------------------------------------------------------------


def iqm(scores: FloatArray) -> FloatArray:
    """Interquartile mean of all ``N = runs * tasks`` scores pooled (Agarwal et al. 2021).

    ``IQM = mean of x_(k+1) <= ... <= x_(N-k)`` with ``k = floor(0.25 N)``: the ``k`` lowest and the
    ``k`` highest scores are dropped and the rest averaged. This is
    ``scipy.stats.trim_mean(x, 0.25)``, exactly rliable's ``aggregate_iqm``. When ``N`` is not a
    multiple of 4 more than half the scores are kept: ``N = 4`` keeps the middle 2, ``N = 5`` the
    middle 3, ``N = 8`` the middle 4, ``N = 10`` the middle 6 (no fractional weights).

    Example:
        >>> float(iqm(np.array([[1.0], [2.0], [3.0], [100.0]])))
        2.5
        >>> float(iqm(np.arange(10.0).reshape(10, 1)))   # drops 0, 1 and 8, 9
        4.5
    """
    return np.asarray(_sps.trim_mean(_pooled(scores), 0.25, axis=-1), dtype=np.float64)


def mean(scores: FloatArray) -> FloatArray:
    """Mean of the per-task means, ``(1/M) sum_m (1/N) sum_n x_nm`` (rliable ``aggregate_mean``).

    Example:
        >>> float(mean(np.array([[0.0, 1.0], [2.0, 3.0]])))
        1.5
    """
    s = np.asarray(scores, dtype=np.float64)
    return np.asarray(s.mean(axis=-2).mean(axis=-1), dtype=np.float64)


def median(scores: FloatArray) -> FloatArray:
    """Median of all ``runs * tasks`` scores pooled (reported beside the IQM by Agarwal et al.).

    Note:
        rliable's ``aggregate_median`` is the median over tasks of per-task means; with the one task
        of a typical study that is the mean, so the median here pools the runs instead.

    Example:
        >>> float(median(np.array([[1.0], [5.0], [2.0]])))
        2.0
    """
    return np.asarray(np.median(_pooled(scores), axis=-1), dtype=np.float64)


def optimality_gap(scores: FloatArray, gamma: float = 1.0) -> FloatArray:
    """``gamma - mean(min(x, gamma))`` over all scores (Agarwal et al. 2021; lower is better).

    For success rates with ``gamma = 1`` it is the average shortfall from always succeeding.

    Example:
        >>> float(optimality_gap(np.array([[0.5], [1.0], [1.5]])))
        0.167
    """
    return np.asarray(gamma - np.minimum(_pooled(scores), gamma).mean(axis=-1), dtype=np.float64)


# ---------------------------------------------------------------------------------------------
# Stratified bootstrap
# ---------------------------------------------------------------------------------------------


def _check_boot(n_boot: int, confidence: float, rng: object) -> None:
    if isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 100:
        raise InvalidParameterError(f"stats: n_boot must be an int >= 100, got {n_boot!r}.")
    if not (isinstance(confidence, float) and 0.0 < confidence < 1.0):
        raise InvalidParameterError(
            f"stats: confidence must be a float in (0, 1), got {confidence!r}, e.g. 0.95."
        )
    if not isinstance(rng, np.random.Generator):
        raise InvalidParameterError(
            f"stats: rng must be a numpy Generator, got {type(rng).__name__}. Pass "
            "rng=np.random.default_rng(seed)."
        )


def _draw(rng: np.random.Generator, n_boot: int, runs: int, tasks: int) -> npt.NDArray[np.intp]:
    """Run indices of each replicate, drawn independently within each task (the strata)."""
    return np.asarray(rng.integers(0, runs, size=(n_boot, runs, tasks)), dtype=np.intp)


def _chunks(n_boot: int, per_replicate: int) -> list[slice]:
    size = max(1, _CHUNK_ELEMENTS // max(1, per_replicate))
    return [slice(i, min(n_boot, i + size)) for i in range(0, n_boot, size)]


def _interval(replicates: FloatArray, confidence: float) -> tuple[FloatArray, FloatArray]:
    """Percentile interval: the ``(1-c)/2`` and ``(1+c)/2`` quantiles (linear interpolation)."""
    lo, hi = np.quantile(replicates, [(1 - confidence) / 2, (1 + confidence) / 2], axis=0)
    return np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)


def stratified_bootstrap_ci(
    scores: npt.ArrayLike,
    metric: Metric = iqm,
    *,
    rng: np.random.Generator,
    n_boot: int = N_BOOT,
    confidence: float = CONFIDENCE,
) -> Estimate:
    """Point estimate and percentile interval of ``metric`` by the stratified bootstrap.

    Replicate ``b`` draws, for each task ``m`` separately, ``N`` runs with replacement from that
    task's ``N`` runs (the strata are the tasks; Agarwal et al. 2021, rliable's
    ``StratifiedBootstrap``) and evaluates ``theta*_b = metric(x*_b)``. The interval is
    ``(q_{(1-c)/2}, q_{(1+c)/2})`` of ``theta*_1..theta*_B`` (percentile method, Efron &
    Tibshirani 1993). With one run the interval is undefined: ``(nan, nan)``.

    Example:
        >>> x = np.array([0.2, 0.4, 0.6, 0.8, 1.0])
        >>> point, (low, high) = stratified_bootstrap_ci(x, mean, rng=np.random.default_rng(0))
        >>> round(point, 3), low < point < high
        (0.6, True)
    """
    _check_boot(n_boot, confidence, rng)
    s = as_scores(scores)
    point = float(metric(s))
    runs, tasks = s.shape
    if runs < 2:
        return point, (math.nan, math.nan)
    idx = _draw(rng, n_boot, runs, tasks)
    cols = np.arange(tasks)
    reps = np.empty(n_boot)
    for sl in _chunks(n_boot, runs * tasks):
        reps[sl] = metric(s[idx[sl], cols])
    lo, hi = _interval(reps, confidence)
    return point, (float(lo), float(hi))


def curve_ci(
    curves: npt.ArrayLike,
    metric: Metric = iqm,
    *,
    rng: np.random.Generator,
    n_boot: int = N_BOOT,
    confidence: float = CONFIDENCE,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A learning curve: ``metric`` at every evaluation step, with pointwise percentile bands.

    ``curves`` has shape ``(runs, steps)`` (one task) or ``(runs, tasks, steps)``. Each replicate
    draws run indices as :func:`stratified_bootstrap_ci` does and reuses them at every step, so one
    replicate is a set of whole learning curves; the band at step ``k`` is the percentile interval
    of ``metric`` at that step. Returns ``(point, low, high)``, each of shape ``(steps,)``
    (bands are ``nan`` with one run).

    Example:
        >>> c = np.array([[0.0, 0.5, 1.0], [0.0, 0.7, 1.0], [0.0, 0.6, 1.0]])
        >>> point, low, high = curve_ci(c, mean, rng=np.random.default_rng(0))
        >>> point.round(2).tolist(), float(low[0]), float(high[2])
        ([0.0, 0.6, 1.0], 0.0, 1.0)
    """
    _check_boot(n_boot, confidence, rng)
    arr = np.asarray(curves, dtype=np.float64)
    if arr.ndim == 2:
        arr = arr[:, None, :]
    if arr.ndim != 3 or 0 in arr.shape:
        raise InvalidParameterError(
            f"stats: curves must have shape (runs, steps) or (runs, tasks, steps), got shape "
            f"{np.shape(curves)}."
        )
    if not np.isfinite(arr).all():
        raise InvalidParameterError("stats: curves must be finite; drop failed runs first.")
    runs, tasks, steps = arr.shape
    by_step = np.moveaxis(arr, 2, 0)  # (steps, runs, tasks)
    point = np.asarray(metric(by_step), dtype=np.float64)
    if runs < 2:
        nan = np.full(steps, math.nan)
        return point, nan, nan.copy()
    idx = _draw(rng, n_boot, runs, tasks)
    cols = np.arange(tasks)
    reps = np.empty((n_boot, steps))
    for sl in _chunks(n_boot, runs * tasks * steps):
        res = arr[idx[sl], cols]  # (b, runs, tasks, steps)
        reps[sl] = metric(np.moveaxis(res, 3, 1))  # metric over (b, steps, runs, tasks)
    lo, hi = _interval(reps, confidence)
    return point, lo, hi


# ---------------------------------------------------------------------------------------------
# Sample efficiency
# ---------------------------------------------------------------------------------------------


def threshold(best: float, fraction: float, origin: float = 0.0) -> float:
    """The level ``origin + fraction * (best - origin)`` a curve must reach.

    With ``origin = 0`` (success rates and other non-negative metrics) this is "``fraction`` of the
    best final score"; for metrics that can be negative pass the untrained level as ``origin``.

    Example:
        >>> threshold(0.8, 0.5), threshold(-100.0, 0.5, origin=-200.0)
        (0.4, -150.0)
    """
    if not 0.0 < fraction <= 1.0:
        raise InvalidParameterError(f"stats: fraction must be in (0, 1], got {fraction!r}.")
    return float(origin + fraction * (best - origin))


def steps_to_threshold(
    steps: Sequence[int] | npt.ArrayLike, values: npt.ArrayLike, level: float
) -> int | None:
    """The first evaluation step ``t_k`` with ``v_k >= level``, or ``None`` if the curve never does.

    No interpolation between evaluation points: the answer is one of ``steps``.

    Example:
        >>> steps_to_threshold([100, 200, 300], [0.1, 0.45, 0.9], 0.4)
        200
        >>> steps_to_threshold([100, 200], [0.1, 0.2], 0.4) is None
        True
    """
    s = np.asarray(steps)
    v = np.asarray(values, dtype=np.float64)
    if s.shape != v.shape or s.ndim != 1:
        raise InvalidParameterError(
            f"stats: steps and values must be 1-D of the same length, got shapes {s.shape} and "
            f"{v.shape}."
        )
    hit = np.flatnonzero(v >= level)
    return None if hit.size == 0 else int(s[hit[0]])


# ---------------------------------------------------------------------------------------------
# Comparisons
# ---------------------------------------------------------------------------------------------


def _poi(x: FloatArray, y: FloatArray) -> FloatArray:
    """Batched probability of improvement: x ``(..., m, T)``, y ``(..., n, T)`` -> ``(...)``."""
    xe, ye = x[..., :, None, :], y[..., None, :, :]
    per_task = ((xe > ye) + 0.5 * (xe == ye)).mean(axis=(-3, -2))
    return np.asarray(per_task.mean(axis=-1), dtype=np.float64)


def probability_of_improvement(x: npt.ArrayLike, y: npt.ArrayLike) -> float:
    """``P(X > Y) + 1/2 P(X = Y)`` of a run of X against a run of Y, averaged over tasks.

    For task ``m`` with ``x_1..x_N`` and ``y_1..y_K``:
    ``P_m = (1 / (N K)) sum_i sum_j [1(x_i > y_j) + 1/2 * 1(x_i = y_j)]``, the Mann–Whitney
    ``U / (N K)``; the result is ``(1/M) sum_m P_m`` (Agarwal et al. 2021). 0.5 means no difference.

    Example:
        >>> probability_of_improvement([1.0, 2.0], [1.0, 0.0])    # (1 + 0.5 + 1 + 1) / 4
        0.875
    """
    sx, sy = as_scores(x, "x"), as_scores(y, "y")
    if sx.shape[1] != sy.shape[1]:
        raise InvalidParameterError(
            f"stats: x and y must have the same number of tasks, got {sx.shape[1]} and "
            f"{sy.shape[1]}."
        )
    return float(_poi(sx, sy))


def probability_of_improvement_ci(
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    rng: np.random.Generator,
    n_boot: int = N_BOOT,
    confidence: float = CONFIDENCE,
) -> Estimate:
    """:func:`probability_of_improvement` with a percentile interval.

    X and Y are resampled independently, each within each task (rliable's
    ``StratifiedIndependentBootstrap``). Undefined (``nan``) when either has one run.

    Example:
        >>> p, (low, high) = probability_of_improvement_ci([3.0, 4, 5, 6], [0.0, 1, 2, 3],
        ...                                                rng=np.random.default_rng(0))
        >>> p, low <= p <= high <= 1.0
        (0.96875, True)
    """
    _check_boot(n_boot, confidence, rng)
    sx, sy = as_scores(x, "x"), as_scores(y, "y")
    point = probability_of_improvement(sx, sy)
    (m, tasks), n = sx.shape, sy.shape[0]
    if m < 2 or n < 2:
        return point, (math.nan, math.nan)
    ix, iy = _draw(rng, n_boot, m, tasks), _draw(rng, n_boot, n, tasks)
    cols = np.arange(tasks)
    reps = np.empty(n_boot)
    for sl in _chunks(n_boot, m * n * tasks):
        reps[sl] = _poi(sx[ix[sl], cols], sy[iy[sl], cols])
    lo, hi = _interval(reps, confidence)
    return point, (float(lo), float(hi))


def bootstrap_difference(
    a: npt.ArrayLike,
    b: npt.ArrayLike,
    metric: Metric = mean,
    *,
    rng: np.random.Generator,
    n_boot: int = N_BOOT,
    paired: bool,
) -> tuple[float, FloatArray]:
    """``metric(a) - metric(b)`` and its ``n_boot`` bootstrap replicates.

    Unpaired: ``a`` and ``b`` are resampled independently, each within each task (the stratified
    bootstrap of Agarwal et al. 2021, one stratum per group and task; rliable's
    ``StratifiedIndependentBootstrap``). Paired (run ``n`` of ``a`` and of ``b`` share a seed):
    each replicate draws run indices within each task and applies the *same* indices to ``a`` and
    ``b`` (the paired bootstrap, Efron & Tibshirani 1993), so the replicate is
    ``metric(a*) - metric(b*)`` with the seed pairing kept. Returns ``(point, replicates)``; with
    fewer than two runs in a group the replicates are empty.

    Example:
        >>> d, reps = bootstrap_difference([2.0, 2.0, 2.0], [1.0, 1.0, 1.0],
        ...                                rng=np.random.default_rng(0), n_boot=100, paired=False)
        >>> d, float(reps.min()), float(reps.max()), reps.shape
        (1.0, 1.0, 1.0, (100,))
    """
    _check_boot(n_boot, CONFIDENCE, rng)
    sa, sb = as_scores(a, "a"), as_scores(b, "b")
    if paired and sa.shape != sb.shape:
        raise InvalidParameterError(
            f"stats: paired scores need the same shape (one pair per seed), got {sa.shape} and "
            f"{sb.shape}."
        )
    if sa.shape[1] != sb.shape[1]:
        raise InvalidParameterError(
            f"stats: a and b must have the same number of tasks, got {sa.shape[1]} and "
            f"{sb.shape[1]}."
        )
    point = float(metric(sa) - metric(sb))
    (na, tasks), nb = sa.shape, sb.shape[0]
    if na < 2 or nb < 2:
        return point, np.empty(0)
    cols = np.arange(tasks)
    reps = np.empty(n_boot)
    if paired:
        idx = _draw(rng, n_boot, na, tasks)
        for sl in _chunks(n_boot, na * tasks):
            reps[sl] = metric(sa[idx[sl], cols]) - metric(sb[idx[sl], cols])
        return point, reps
    ia, ib = _draw(rng, n_boot, na, tasks), _draw(rng, n_boot, nb, tasks)
    for sl in _chunks(n_boot, (na + nb) * tasks):
        reps[sl] = metric(sa[ia[sl], cols]) - metric(sb[ib[sl], cols])
    return point, reps


def paired_difference_ci(
    a: npt.ArrayLike,
    b: npt.ArrayLike,
    metric: Metric = mean,
    *,
    rng: np.random.Generator,
    n_boot: int = N_BOOT,
    confidence: float = CONFIDENCE,
) -> Estimate:
    """``metric(a) - metric(b)`` for paired scores (run ``n`` of ``a`` and of ``b`` share a seed).

    The paired :func:`bootstrap_difference` (the same run indices for ``a`` and ``b``; Efron &
    Tibshirani 1993), percentile interval. With ``metric = mean`` the point is the mean per-seed
    difference. ``(nan, nan)`` with one run.

    Example:
        >>> d, (low, high) = paired_difference_ci([1.0, 0.9, 0.8], [0.5, 0.4, 0.3],
        ...                                       rng=np.random.default_rng(0))
        >>> round(d, 3), round(low, 3), round(high, 3)     # every pair differs by exactly 0.5
        (0.5, 0.5, 0.5)
    """
    _check_boot(n_boot, confidence, rng)
    point, reps = bootstrap_difference(a, b, metric, rng=rng, n_boot=n_boot, paired=True)
    if reps.size == 0:
        return point, (math.nan, math.nan)
    lo, hi = _interval(reps, confidence)
    return point, (float(lo), float(hi))


def generalization_gap(
    train: npt.ArrayLike,
    shifted: npt.ArrayLike,
    *,
    rng: np.random.Generator,
    metric: Metric = mean,
    paired: bool = True,
    n_boot: int = N_BOOT,
    confidence: float = CONFIDENCE,
) -> Estimate:
    """Training-env score minus shifted-env score, with a percentile interval.

    ``gap = metric(train) - metric(shifted)`` (default: the mean drop; paired over seeds, the mean
    per-seed drop ``(1/N) sum_n (train_n - shifted_n)``), by :func:`bootstrap_difference`:
    ``paired=True`` when run ``n`` of both groups is the same policy (a study's seeds evaluated on
    both envs), ``paired=False`` for independent groups (e.g. different episodes or policies).
    Positive means the policies do worse on the shifted env. The detector
    :func:`rewardlab.detect.generalization_gap` tests the same estimate for significance.

    Example:
        >>> gap, (low, high) = generalization_gap([1.0, 1.0, 0.8, 0.9], [0.2, 0.3, 0.2, 0.1],
        ...                                       rng=np.random.default_rng(0))
        >>> round(gap, 3), 0.0 < low < gap < high
        (0.725, True)
        >>> unpaired, _ = generalization_gap([1.0, 1.0, 0.8], [0.2, 0.3],
        ...                                  rng=np.random.default_rng(0), paired=False)
        >>> round(unpaired, 3)
        0.683
    """
    _check_boot(n_boot, confidence, rng)
    point, reps = bootstrap_difference(
        train, shifted, metric, rng=rng, n_boot=n_boot, paired=paired
    )
    if reps.size == 0:
        return point, (math.nan, math.nan)
    lo, hi = _interval(reps, confidence)
    return point, (float(lo), float(hi))


def seed_variance(scores: npt.ArrayLike) -> dict[str, float | None]:
    """Spread of the final scores across seeds (runs and tasks pooled).

    ``std = sqrt(sum_n (x_n - xbar)^2 / (N - 1))`` (sample standard deviation, ``ddof = 1``) and
    the coefficient of variation ``cv = std / |xbar|`` (the seed-to-seed spread that Henderson et
    al. 2018, "Deep RL that matters", show can exceed the differences between algorithms).
    ``std`` is ``None`` with one run, ``cv`` when ``xbar = 0``.

    Note:
        A run's score is itself a mean over evaluation episodes, so ``std`` includes evaluation
        noise: with ``E`` episodes of a success probability ``p``, about ``sqrt(p (1-p) / E)``.

    Example:
        >>> seed_variance([1.0, 2.0, 3.0])
        {'mean': 2.0, 'std': 1.0, 'cv': 0.5}
    """
    x = _pooled(as_scores(scores))
    m = float(x.mean())
    if x.size < 2:
        return {"mean": m, "std": None, "cv": None}
    sd = float(x.std(ddof=1))
    return {"mean": m, "std": sd, "cv": None if m == 0.0 else sd / abs(m)}
