"""Is it the reward or the algorithm? The verdict from a learner's and a reference's returns.

The learner was trained on the **proxy** reward; the **reference** is a behaviour known to be good
on the **true** metric (an expert's demonstrations, a scripted or pretrained policy, the best run
of a variant trained on the true reward). Both are scored on both metrics, one value per seed or
per episode. Two gaps decide which is holding the task back (Skalse et al. 2022 define a proxy as
hackable when raising it can lower the true return; Pan, Bhatia & Steinhardt 2022 show optimizers
finding exactly such behaviour as they get stronger):

* the **proxy gap** ``d_p = m(learner_proxy) − m(reference_proxy)``: does the reward itself rate
  the reference higher than what the learner found?
* the **true gap** ``d_t = m(learner_true) − m(reference_true)``: is the learner worse where it
  matters?

``m`` is the mean (or another metric of :mod:`rewardlab.stats`); each gap gets a percentile
bootstrap interval (Agarwal et al. 2021; paired across seeds when the learner's and the
reference's run ``n`` share seed ``n``; Efron & Tibshirani 1993). See :func:`bottleneck` for the
decision table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from rewardlab.errors import InvalidParameterError
from rewardlab.jsonable import to_jsonable
from rewardlab.stats import CONFIDENCE, N_BOOT, Metric, bootstrap_difference
from rewardlab.stats import mean as mean_metric

__all__ = [
    "DEFAULT_REL_MIN_EFFECT",
    "VERDICTS",
    "BottleneckResult",
    "Gap",
    "bottleneck",
    "default_min_effect",
]

#: The four verdicts, in the order of the decision table.
VERDICTS = ("reward", "algorithm", "neither", "inconclusive")
#: Default minimum effect, as a fraction of each metric's scale (see :func:`default_min_effect`).
DEFAULT_REL_MIN_EFFECT = 0.1
#: Below this many values per group the percentile bootstrap interval is known to be too narrow.
FEW_RUNS = 5

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Gap:
    """One gap, learner minus reference, on one metric.

    Attributes:
        metric: ``"proxy"`` or ``"true"``.
        learner, reference: ``m`` of each group (the reference's exact value when it is exact).
        point: ``d = learner − reference``.
        low, high: the percentile bootstrap interval of ``d`` at ``confidence``.
        min_effect: ``δ``, the smallest gap that counts as material (absolute, in the metric's
            units).
        status: ``"lower"`` (``high < 0`` and ``d < −δ``: significantly and materially below the
            reference), ``"not_lower"`` (``low ≥ −δ``: at most ``δ`` below, with confidence; a
            non-inferiority test), or ``"unclear"`` (neither: more runs are needed).
        higher: ``low > 0`` and ``d > δ`` (significantly and materially above; for the
            explanation only).
    """

    metric: str
    learner: float
    reference: float
    point: float
    low: float
    high: float
    min_effect: float
    status: str
    higher: bool

    def describe(self) -> str:
        """``"+1.5 [0.2, 2.9]"``: the gap and its interval."""
        return f"{self.point:+.3g} [{self.low:.3g}, {self.high:.3g}]"

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return dict(to_jsonable(self.__dict__))


@dataclass(frozen=True)
class BottleneckResult:
    """Result of :func:`bottleneck` (and of :func:`rewardlab.bottleneck.tabular`).

    Attributes:
        verdict: ``"reward"``, ``"algorithm"``, ``"neither"`` or ``"inconclusive"``.
        explanation: one line: the verdict, the evidence, the fix.
        proxy, true: the two :class:`Gap` s.
        paired: whether the bootstrap kept the seed pairing.
        exact_reference: the reference values are exact (value iteration), not samples.
        confidence: the intervals' coverage.
        n_learner, n_reference: values per group (``n_reference = 1`` for an exact reference).
        metric: name of ``m`` (``"mean"`` by default).
        caveats: what could make this verdict wrong, in words (few runs, a degenerate interval).
        exact: extra exact quantities (:func:`rewardlab.bottleneck.tabular` fills it).
    """

    verdict: str
    explanation: str
    proxy: Gap
    true: Gap
    paired: bool
    exact_reference: bool
    confidence: float
    n_learner: int
    n_reference: int
    metric: str
    caveats: list[str] = field(default_factory=list)
    exact: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (the same fields; the gaps as dicts)."""
        return dict(
            to_jsonable(
                {
                    "verdict": self.verdict,
                    "explanation": self.explanation,
                    "proxy_gap": self.proxy.to_dict(),
                    "true_gap": self.true.to_dict(),
                    "paired": self.paired,
                    "exact_reference": self.exact_reference,
                    "confidence": self.confidence,
                    "n_learner": self.n_learner,
                    "n_reference": self.n_reference,
                    "metric": self.metric,
                    "caveats": list(self.caveats),
                    "exact": dict(self.exact),
                }
            )
        )

    def __str__(self) -> str:
        return self.explanation


# ---------------------------------------------------------------------------------------------
# Input checks
# ---------------------------------------------------------------------------------------------


def _values(x: object, name: str, *, allow_scalar: bool) -> FloatArray:
    if x is None:
        raise InvalidParameterError(
            f"bottleneck: {name} is missing. The learner and the reference each need both metrics "
            "(the proxy return and the true metric), one value per seed or episode; score the "
            "reference under the proxy reward too (e.g. roll it out through rl.wrap)."
        )
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(
            f"bottleneck: {name} must be an array of real numbers (one per seed or episode), got "
            f"{type(x).__name__} ({exc})."
        ) from exc
    if arr.ndim == 0 and allow_scalar:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise InvalidParameterError(
            f"bottleneck: {name} must be 1-D (one value per seed or episode), got shape "
            f"{arr.shape}."
        )
    if arr.size == 0:
        raise InvalidParameterError(
            f"bottleneck: {name} is empty. Pass one value per seed or episode (at least 2, "
            "better 10 or more)."
        )
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        i = int(bad[0])
        raise InvalidParameterError(
            f"bottleneck: {name}[{i}] = {float(arr[i])!r} is not finite ({bad.size} such "
            "value(s)). "
            "Drop failed runs (from every array, to keep runs aligned) before asking for a verdict."
        )
    return arr


def _check_min_effect(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        raise InvalidParameterError(
            f"bottleneck: {name} must be a number >= 0 (in the metric's units), got {value!r}."
        )
    v = float(value)
    if not (math.isfinite(v) and v >= 0.0):
        raise InvalidParameterError(f"bottleneck: {name} must be finite and >= 0, got {value!r}.")
    return v


def default_min_effect(
    learner: npt.ArrayLike, reference: npt.ArrayLike, rel: float = DEFAULT_REL_MIN_EFFECT
) -> float:
    """The default minimum effect of one metric: ``δ = rel · max(|r̄|, range)``.

    ``r̄`` is the reference's mean and ``range`` is ``max − min`` over the learner's and the
    reference's values pooled: a gap smaller than ``rel`` (default 10 %) of the metric's own
    scale is not material. Using the larger of the two keeps ``δ`` meaningful both when the
    reference is constant (a scripted policy on a deterministic env: no spread, ``|r̄|`` sets the
    scale) and when the metric is centred near zero (``range`` sets it). It is 0 only when every
    value is 0. Scale-aware and unit-free, but a convention: pass ``min_effect`` when you know
    the smallest difference that matters for your task.

    Example:
        >>> default_min_effect([0.0, 0.2, 0.4], [0.7, 0.8, 0.9])    # 0.1 * max(0.8, 0.9)
        0.09
    """
    lv = np.asarray(learner, dtype=np.float64).ravel()
    rv = np.asarray(reference, dtype=np.float64).ravel()
    pooled = np.concatenate([lv, rv])
    scale = max(abs(float(rv.mean())), float(pooled.max() - pooled.min()))
    return round(rel * scale, 12)


def _min_effects(
    min_effect: object, rel_min_effect: object, data: list[tuple[FloatArray, FloatArray]]
) -> tuple[float, float]:
    if min_effect is None:
        rel = _check_min_effect(rel_min_effect, "rel_min_effect")
        return (default_min_effect(*data[0], rel), default_min_effect(*data[1], rel))
    if isinstance(min_effect, (tuple, list)):
        if len(min_effect) != 2:
            raise InvalidParameterError(
                "bottleneck: min_effect must be one number (both metrics) or a pair "
                f"(proxy, true), got {min_effect!r}."
            )
        return (
            _check_min_effect(min_effect[0], "min_effect[0] (proxy)"),
            _check_min_effect(min_effect[1], "min_effect[1] (true)"),
        )
    v = _check_min_effect(min_effect, "min_effect")
    return v, v


# ---------------------------------------------------------------------------------------------
# The gaps and the decision
# ---------------------------------------------------------------------------------------------


def _gap(
    metric_name: str,
    learner: FloatArray,
    reference: FloatArray,
    delta: float,
    *,
    metric: Metric,
    exact: bool,
    paired: bool,
    rng: np.random.Generator,
    n_boot: int,
    confidence: float,
) -> Gap:
    lm = float(metric(learner[:, None]))
    if exact:
        rm = float(reference[0])
        idx = rng.integers(0, learner.size, size=(n_boot, learner.size))
        reps = np.asarray(metric(learner[idx][..., None]), dtype=np.float64) - rm
        point = lm - rm
    else:
        rm = float(metric(reference[:, None]))
        point, reps = bootstrap_difference(
            learner, reference, metric, rng=rng, n_boot=n_boot, paired=paired
        )
    lo, hi = np.quantile(reps, [(1 - confidence) / 2, (1 + confidence) / 2])
    tiny = 1e-12 * max(1.0, abs(lm), abs(rm))  # rounding noise of a zero gap reads as 0
    point, low, high = (0.0 if abs(x) < tiny else float(x) for x in (point, lo, hi))
    if high < 0.0 and point < -delta:
        status = "lower"
    elif low >= -delta:
        status = "not_lower"
    else:
        status = "unclear"
    higher = bool(low > 0.0 and point > delta)
    return Gap(metric_name, lm, rm, float(point), low, high, delta, status, higher)


def _decide(p: Gap, t: Gap) -> tuple[str, str]:
    """``(verdict, explanation)`` from the two gaps (the table in :func:`bottleneck`)."""
    pe = f"proxy gap {p.describe()} (min effect {p.min_effect:.3g})"
    te = f"true gap {t.describe()} (min effect {t.min_effect:.3g})"
    if p.status == "not_lower" and t.status == "lower":
        how = "above" if p.higher else "not below"
        return "reward", (
            f"reward: the learner's proxy return is {how} the reference's ({pe}) while its true "
            f"metric is lower ({te}): the reward rates what the learner found at least as high "
            "as the reference — fix the reward, not the training."
        )
    if p.status == "lower" and t.status == "lower":
        return "algorithm", (
            f"algorithm: the learner is below the reference on the proxy ({pe}) and on the true "
            f"metric ({te}): the reward already prefers the reference and the learner has not "
            "found it — more exploration, budget or tuning (shaping may help)."
        )
    if p.status == "not_lower" and t.status == "not_lower":
        what = " (it is above the reference)" if t.higher else ""
        return "neither", (
            f"neither: the learner is not below the reference on the proxy ({pe}) nor on the "
            f"true metric ({te}){what}: against this reference, neither the reward nor the "
            "algorithm is holding the task back."
        )
    if p.status == "lower" and t.status == "not_lower":
        why = (
            "the learner trails the reference on the proxy but not on the true metric: the "
            "reward prefers the reference for something the true metric does not value"
        )
    elif p.status == "unclear" and t.status == "unclear":
        why = "neither gap is resolved at this sample size"
    elif p.status == "unclear":
        why = "the proxy gap is unresolved (its interval straddles the minimum effect)"
    else:
        why = "the true gap is unresolved (its interval straddles the minimum effect)"
    return "inconclusive", (
        f"inconclusive: {why} ({pe}; {te}) — add seeds or evaluation episodes, or state "
        "min_effect for your task."
    )


def bottleneck(
    learner_proxy: npt.ArrayLike,
    learner_true: npt.ArrayLike,
    reference_proxy: npt.ArrayLike,
    reference_true: npt.ArrayLike,
    *,
    paired: bool = False,
    min_effect: float | tuple[float, float] | None = None,
    rel_min_effect: float = DEFAULT_REL_MIN_EFFECT,
    exact_reference: bool = False,
    metric: Metric = mean_metric,
    rng: np.random.Generator | None = None,
    n_boot: int = N_BOOT,
    confidence: float = CONFIDENCE,
) -> BottleneckResult:
    """Decide whether the reward or the algorithm (or budget) is holding the learner back.

    For each metric ``k ∈ {proxy, true}`` the gap is ``d_k = m(learner_k) − m(reference_k)``
    (``m`` = mean by default), with the ``confidence`` percentile bootstrap interval
    ``[lo_k, hi_k]`` of ``d_k`` (Agarwal et al. 2021; with ``paired=True`` each replicate applies
    the same seed indices to learner and reference, Efron & Tibshirani 1993; with
    ``exact_reference=True`` only the learner is resampled). With the minimum effect ``δ_k``
    each gap is classified:

    * **lower**: ``hi_k < 0`` and ``d_k < −δ_k`` — significantly and materially below;
    * **not lower**: ``lo_k ≥ −δ_k`` — with confidence at most ``δ_k`` below (a non-inferiority
      test: "≥ the reference" needs evidence, and a tie as in the boat race, where laps and the
      back-and-forth hack earn the same proxy, is "not lower", not "unresolved");
    * **unclear**: neither.

    ==================  =============  =============  =============
    proxy \\ true        lower          not lower      unclear
    ==================  =============  =============  =============
    **not lower**       reward         neither        inconclusive
    **lower**           algorithm      inconclusive   inconclusive
    **unclear**         inconclusive   inconclusive   inconclusive
    ==================  =============  =============  =============

    * **reward**: the reward rates what the learner found at least as high as the reference,
      yet the learner is worse on the true metric — specification gaming (Skalse et al. 2022;
      Pan, Bhatia & Steinhardt 2022); more training will not fix it.
    * **algorithm**: the reward prefers the reference, and the learner, worse on both, has not
      found it — exploration, budget or hyperparameters (shaping may help).
    * **neither**: the learner is not below the reference on either metric.
    * **inconclusive**: any other cell — an unresolved gap, or a learner that trails on the
      proxy only (the reward then values something in the reference the true metric does not).

    A confident verdict needs both of its gaps established; each cell is an intersection of two
    tests at level ``1 − confidence``, so the verdict's own error rate is at most that level
    (the intersection–union principle, Berger 1982) — when the bootstrap interval has its
    nominal coverage, which needs enough runs (see ``caveats``).

    Args:
        learner_proxy, learner_true: the learner's proxy return and true metric, one value per
            seed (or episode); the same length (value ``n`` of both is run ``n``).
        reference_proxy, reference_true: the same for the reference behaviour. Both are
            required: a reference without its proxy return cannot say whether the reward
            prefers it.
        paired: learner run ``n`` and reference run ``n`` share seed ``n`` (and its evaluation
            episodes); needs equal lengths.
        min_effect: ``δ`` in the metrics' units: one number for both, or ``(δ_proxy, δ_true)``.
            Default: :func:`default_min_effect` with ``rel_min_effect``, i.e.
            ``δ_k = 0.1 · max(|mean(reference_k)|, range_k)``.
        rel_min_effect: the fraction of each metric's scale used when ``min_effect`` is None.
        exact_reference: the reference values are exact (one number each, e.g. from value
            iteration): no sampling error on that side.
        metric: ``m``, a :mod:`rewardlab.stats` metric (``stats.mean``, ``stats.iqm``, ...).
        rng: the bootstrap's generator (default ``np.random.default_rng(0)``: reproducible).
        n_boot: bootstrap replicates (>= 100).
        confidence: the intervals' coverage, in (0, 1).

    Example:
        >>> import rewardlab as rl
        >>> r = rl.bottleneck([50, 50, 50, 50, 50, 50], [0, 100, 0, 20, 0, 0],      # learner
        ...                   [50, 50, 50, 50, 50, 50], [100, 100, 100, 100, 100, 100])
        >>> r.verdict, r.proxy.status, r.true.status
        ('reward', 'not_lower', 'lower')
        >>> rl.bottleneck([0.0, 0.1, 0.0, 0.0], [0.0, 0.1, 0.0, 0.0],
        ...               [0.8, 0.7, 0.9, 0.8], [0.8, 0.7, 0.9, 0.8]).verdict
        'algorithm'
    """
    if not isinstance(paired, bool) or not isinstance(exact_reference, bool):
        raise InvalidParameterError(
            f"bottleneck: paired and exact_reference must be bools, got {paired!r} and "
            f"{exact_reference!r}."
        )
    if isinstance(n_boot, bool) or not isinstance(n_boot, int) or n_boot < 100:
        raise InvalidParameterError(f"bottleneck: n_boot must be an int >= 100, got {n_boot!r}.")
    if not (isinstance(confidence, float) and 0.0 < confidence < 1.0):
        raise InvalidParameterError(
            f"bottleneck: confidence must be a float in (0, 1), got {confidence!r}, e.g. 0.95."
        )
    if rng is None:
        rng = np.random.default_rng(0)
    if not isinstance(rng, np.random.Generator):
        raise InvalidParameterError(
            f"bottleneck: rng must be a numpy Generator, got {type(rng).__name__}. Pass "
            "rng=np.random.default_rng(seed)."
        )
    lp = _values(learner_proxy, "learner_proxy", allow_scalar=False)
    lt = _values(learner_true, "learner_true", allow_scalar=False)
    rp = _values(reference_proxy, "reference_proxy", allow_scalar=exact_reference)
    rt = _values(reference_true, "reference_true", allow_scalar=exact_reference)
    if lp.size != lt.size:
        raise InvalidParameterError(
            f"bottleneck: learner_proxy has {lp.size} values but learner_true has {lt.size}; "
            "value n of both must be run n (score every learner run on both metrics)."
        )
    if rp.size != rt.size:
        raise InvalidParameterError(
            f"bottleneck: reference_proxy has {rp.size} values but reference_true has {rt.size}; "
            "value n of both must be reference run n."
        )
    if lp.size < 2:
        raise InvalidParameterError(
            f"bottleneck: the learner has {lp.size} value; a bootstrap interval needs at least 2 "
            "(better 10 or more seeds or episodes)."
        )
    if exact_reference:
        if paired:
            raise InvalidParameterError(
                "bottleneck: paired=True needs a sampled reference; an exact reference "
                "(exact_reference=True) has no seeds to pair with."
            )
        if rp.size != 1:
            raise InvalidParameterError(
                f"bottleneck: an exact reference is one value per metric, got {rp.size}. Pass "
                "exact_reference=False for a sampled reference."
            )
    elif rp.size < 2:
        raise InvalidParameterError(
            f"bottleneck: the reference has {rp.size} value; a sampled reference needs at least "
            "2 (one per seed or episode). If it is an exact value (value iteration), pass "
            "exact_reference=True."
        )
    if paired and lp.size != rp.size:
        raise InvalidParameterError(
            f"bottleneck: paired=True needs one reference run per learner seed, got "
            f"{lp.size} learner and {rp.size} reference values. Pass paired=False when the "
            "seeds are not shared."
        )
    d_p, d_t = _min_effects(min_effect, rel_min_effect, [(lp, rp), (lt, rt)])
    common = dict(
        metric=metric,
        exact=exact_reference,
        paired=paired,
        rng=rng,
        n_boot=n_boot,
        confidence=confidence,
    )
    gp = _gap("proxy", lp, rp, d_p, **common)  # type: ignore[arg-type]
    gt = _gap("true", lt, rt, d_t, **common)  # type: ignore[arg-type]
    verdict, explanation = _decide(gp, gt)
    caveats = []
    n_min = lp.size if exact_reference else min(lp.size, rp.size)
    if n_min < FEW_RUNS:
        caveats.append(
            f"only {n_min} values in a group: percentile bootstrap intervals under-cover with so "
            "few runs, so a confident verdict is less certain than its confidence says."
        )
    for g in (gp, gt):
        if math.isclose(g.low, g.high, rel_tol=1e-9, abs_tol=1e-12):
            caveats.append(
                f"the {g.metric} gap's interval has zero width: every resample gives the same gap "
                "(the values, or the paired differences, are constant), so the interval shows no "
                "seed-to-seed variation; a few more runs may reveal some."
            )
    return BottleneckResult(
        verdict=verdict,
        explanation=explanation,
        proxy=gp,
        true=gt,
        paired=paired,
        exact_reference=exact_reference,
        confidence=confidence,
        n_learner=int(lp.size),
        n_reference=int(rp.size),
        metric=getattr(metric, "__name__", "metric"),
        caveats=caveats,
    )
