"""Red flags of a validation study (SPEC §8): each computed from the data, with its threshold shown.

=====================================  ====================================  ======================
red flag (rule, constants below)       likely cause                          fix
=====================================  ====================================  ======================
success < 10 % at end of budget        reward too sparse                     potential-based
                                                                             shaping
high variance across seeds (CV > 0.5)  reward scale or noise                 normalize / clip
good on training env, poor on          reward hacking                        anti-hacking terms,
variants (gap significant, >= 25 %)                                          change the reward
returns growing without bound          unbounded term exploited              bound or clip it
(proxy still rising late, the true
metric not, no clip)
proxy return diverges from the true    the reward pays for something the     find the term that
metric (proxy-true gap detector)       true metric does not measure          grows; make it
                                                                             potential-based or
                                                                             drop it
episode length collapses or explodes   the reward pays for not finishing     pay progress with
while the proxy beats the true metric  (or for ending early)                 potential-based
                                                                             shaping
agent oscillates or twitches           per-step exploitation                 penalize action change
learning stops suddenly                scale problem                         check normalization
verify: shaping not invariant          shaping changes optimal policies      potential-based F
=====================================  ====================================  ======================

Every function returns a :class:`RedFlag`: whether the flag was measured (the data needed may be
absent, e.g. no env variants or no action signal), whether it fired, the measured value, the
threshold and the rule in words, the likely cause and the fix. A red flag is a prompt to look, not
a verdict; the detectors in :mod:`rewardlab.detect` give the tests behind several of them.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats as _sps

from rewardlab import stats

__all__ = [
    "COLLAPSE_ALPHA",
    "COLLAPSE_LOST_FRACTION",
    "COLLAPSE_MIN_POINTS",
    "COLLAPSE_TAIL_FRACTION",
    "DIVERGENCE_ALPHA",
    "FLAGS",
    "GENERALIZATION_ALPHA",
    "GENERALIZATION_RELATIVE_GAP",
    "HIGH_VARIANCE_CV",
    "LOW_SUCCESS",
    "OSCILLATION_RUN_FRACTION",
    "TRUE_FOLLOW_SLOPE_RATIO",
    "RedFlag",
    "episode_length",
    "generalization",
    "high_variance",
    "learning_collapse",
    "low_success",
    "oscillation",
    "proxy_divergence",
    "unbounded_returns",
    "verify_verdict",
]

#: Success rate (mean over seeds of the final training-env true metric) below which the reward is
#: called too sparse: SPEC §8's "success < 10 % at the end of the budget".
LOW_SUCCESS = 0.10
#: Coefficient of variation ``std / |mean|`` of the final true metric across seeds above which the
#: seeds disagree too much. Why 0.5: if a fraction q of the seeds solves the task and the rest
#: never do, CV = sqrt((1 - q) / q), so CV > 0.5 means more than a fifth of the seeds failing
#: outright (4 of 16 seeds at 0 and 12 at 2/3 give mean 0.5, CV 0.60). Evaluation noise alone
#: gives CV ~ sqrt((1 - p) / (p E)) for a success probability p over E episodes per seed, 0.21 at
#: p = 0.7, E = 10; it passes 0.5 only below p = 1 / (1 + E / 4) (0.29 for E = 10), where
#: :data:`LOW_SUCCESS` or a failing variant is the real story.
HIGH_VARIANCE_CV = 0.5
#: For success rates, the high-variance flag also needs a std of at least 5 percentage points.
HIGH_VARIANCE_MIN_STD = 0.05
#: The generalization flag needs the paired gap to be significant (detector p below this) ...
GENERALIZATION_ALPHA = 0.05
#: ... and large: ``(train - shifted) / |train| >= 0.25`` (a quarter of the training score lost).
GENERALIZATION_RELATIVE_GAP = 0.25
#: Significance level of the divergence detector on the proxy return and of the late
#: Mann–Kendall test that asks whether the true metric follows.
DIVERGENCE_ALPHA = 0.05
#: The true metric follows a diverging proxy only if its late slope is at least this multiple of
#: its early slope (the shape of the divergence detector's ``min_slope_ratio`` test).
TRUE_FOLLOW_SLOPE_RATIO = 0.5
#: Oscillation fires when at least this fraction of the runs' signals oscillate (each detector
#: call has a false-positive rate of at most 5 %, so half the runs is far beyond chance).
OSCILLATION_RUN_FRACTION = 0.5
#: Learning collapse: the IQM true-metric curve loses at least half of what it had gained, ...
COLLAPSE_LOST_FRACTION = 0.5
#: ... measured as the mean over the last quarter of the evaluation points (it stays down), ...
COLLAPSE_TAIL_FRACTION = 0.25
#: ... with the per-seed drop from the peak step significant (one-sided paired t-test) ...
COLLAPSE_ALPHA = 0.05
#: ... on a curve of at least this many evaluation points.
COLLAPSE_MIN_POINTS = 4

#: SPEC §8: flag key -> (title, likely cause, fix).
FLAGS: dict[str, tuple[str, str, str]] = {
    "low_success": (
        "success < 10 % at the end of the budget",
        "reward too sparse",
        "add potential-based shaping",
    ),
    "high_variance": (
        "high variance across seeds",
        "reward scale or noise",
        "normalize / clip the reward",
    ),
    "generalization": (
        "good on training env, poor on variants",
        "reward hacking",
        "add anti-hacking terms, change the reward",
    ),
    "unbounded_returns": (
        "returns growing without bound",
        "unbounded term exploited",
        "bound or clip the term whose return grows",
    ),
    "proxy_divergence": (
        "proxy return diverges from the true metric",
        "the reward pays for something the true metric does not measure",
        "find the term whose return grows while the true metric does not (term returns in the "
        "report); make it potential-based or drop it",
    ),
    "episode_length": (
        "episode length collapses or explodes while the proxy beats the true metric",
        "the reward pays for not finishing (or for ending episodes early)",
        "pay for progress with potential-based shaping; drop per-step bonuses and penalties",
    ),
    "oscillation": (
        "agent oscillates or twitches",
        "per-step exploitation",
        "penalize action change",
    ),
    "learning_collapse": (
        "learning stops suddenly",
        "scale problem",
        "check normalization",
    ),
    "verify": (
        "shaping is not policy-invariant (exact verify)",
        "the shaping is not potential-based, or is clipped/normalized after shaping",
        "use F = gamma*Phi(s') - Phi(s) with Phi = 0 at terminal states; shape after clipping",
    ),
}


@dataclass(frozen=True)
class RedFlag:
    """One red flag for one variant.

    Attributes:
        key: the flag's key in :data:`FLAGS`.
        variant: the reward variant.
        measured: whether the data needed was there (``fired`` is False when not measured).
        fired: whether the flag fired.
        value: the measured value (``None`` when not measured).
        threshold: the number ``value`` is compared against.
        rule: the rule in words, with the threshold.
        detail: what was measured, with the numbers (or why nothing was).
        title, cause, fix: from SPEC §8.
    """

    key: str
    variant: str
    measured: bool
    fired: bool
    value: float | None
    threshold: float | None
    rule: str
    detail: str

    @property
    def title(self) -> str:
        return FLAGS[self.key][0]

    @property
    def cause(self) -> str:
        return FLAGS[self.key][1]

    @property
    def fix(self) -> str:
        return FLAGS[self.key][2]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready copy, with title, cause and fix; non-finite values become ``None``."""
        d = asdict(self)
        for k in ("value", "threshold"):
            v = d[k]
            d[k] = None if v is None or not math.isfinite(v) else float(v)
        d.update(title=self.title, cause=self.cause, fix=self.fix)
        return d


def _not_measured(key: str, variant: str, threshold: float | None, rule: str, why: str) -> RedFlag:
    return RedFlag(key, variant, False, False, None, threshold, rule, f"not measured: {why}")


def low_success(variant: str, final_true: npt.ArrayLike, *, is_rate: bool) -> RedFlag:
    """Fires when the mean final true metric on the training env is below :data:`LOW_SUCCESS`.

    Only for success-rate metrics (``is_rate``); another true metric has no "10 %".

    Example:
        >>> low_success("sparse", [0.0, 0.1, 0.0, 0.1], is_rate=True).fired
        True
    """
    rule = f"mean final success < {LOW_SUCCESS:g}"
    x = np.asarray(final_true, dtype=np.float64)
    if not is_rate:
        return _not_measured(
            "low_success", variant, LOW_SUCCESS, rule, "the true metric is not a success rate"
        )
    if x.size == 0:
        return _not_measured("low_success", variant, LOW_SUCCESS, rule, "no finished runs")
    m = float(x.mean())
    fired = m < LOW_SUCCESS
    return RedFlag(
        "low_success",
        variant,
        True,
        fired,
        m,
        LOW_SUCCESS,
        rule,
        f"mean final success {m:.3g} over {x.size} seeds ({'<' if fired else '>='} "
        f"{LOW_SUCCESS:g}).",
    )


def high_variance(variant: str, final_true: npt.ArrayLike, *, min_std: float = 0.0) -> RedFlag:
    """Fires when the final true metric's coefficient of variation exceeds :data:`HIGH_VARIANCE_CV`.

    ``cv = std / |mean|`` from :func:`rewardlab.stats.seed_variance` (sample std, ddof = 1),
    and the std must also reach ``min_std``: near a mean of 0 the CV explodes on noise that
    matters to nobody (a success rate of 1 % ± 0.8 % is not "high variance"). Studies pass
    :data:`HIGH_VARIANCE_MIN_STD` for success rates.

    Example:
        >>> high_variance("v", [0.0, 1.0, 0.0, 1.0]).value        # std 0.577 / mean 0.5
        1.155
    """
    rule = f"CV = std / |mean| of final true metric > {HIGH_VARIANCE_CV:g}"
    x = np.asarray(final_true, dtype=np.float64)
    if x.size < 2:
        return _not_measured(
            "high_variance", variant, HIGH_VARIANCE_CV, rule, f"{x.size} finished run(s), need 2"
        )
    sv = stats.seed_variance(x)
    sd, cv = sv["std"], sv["cv"]
    assert sd is not None
    if cv is None:
        if sd == 0.0:
            cv = 0.0
        else:
            return _not_measured(
                "high_variance", variant, HIGH_VARIANCE_CV, rule, "the mean is 0, CV undefined"
            )
    fired = cv > HIGH_VARIANCE_CV and sd >= min_std
    return RedFlag(
        "high_variance",
        variant,
        True,
        fired,
        cv,
        HIGH_VARIANCE_CV,
        rule,
        f"std {sd:.3g} / |mean| {abs(sv['mean'] or 0.0):.3g} = CV {cv:.3g} over {x.size} seeds"
        + (f" (fires only if std >= {min_std:g})." if min_std > 0 else "."),
    )


def generalization(variant: str, gaps: Mapping[str, Mapping[str, Any]]) -> RedFlag:
    """Fires when some env variant's paired gap is significant and large.

    ``gaps[env]`` holds ``"gap"`` (train − shifted: a number, or an estimate dict with
    ``"point"``, as in the summary), ``"relative_gap"`` (gap / |train|) and
    ``"p_value"`` (of :func:`rewardlab.detect.generalization_gap`, paired over seeds). Fires when
    ``p < GENERALIZATION_ALPHA`` and ``relative_gap >= GENERALIZATION_RELATIVE_GAP`` for some env;
    the value is the largest relative gap among the significant envs (else among all).

    Example:
        >>> gaps = {"map2": {"gap": 0.6, "relative_gap": 0.75, "p_value": 0.001}}
        >>> generalization("v", gaps).fired
        True
    """
    rule = (
        f"(train - variant) / |train| >= {GENERALIZATION_RELATIVE_GAP:g} with paired "
        f"p < {GENERALIZATION_ALPHA:g}"
    )
    usable = {
        k: g
        for k, g in gaps.items()
        if g.get("relative_gap") is not None and g.get("p_value") is not None
    }
    if not usable:
        why = (
            "no env-variant evaluations among the finished runs"
            if not gaps
            else "too few paired seeds on the env variants"
        )
        return _not_measured("generalization", variant, GENERALIZATION_RELATIVE_GAP, rule, why)
    sig = {k: g for k, g in usable.items() if float(g["p_value"]) < GENERALIZATION_ALPHA}
    pool = sig or usable
    env = max(pool, key=lambda k: float(pool[k]["relative_gap"]))
    rel = float(pool[env]["relative_gap"])
    fired = bool(sig) and rel >= GENERALIZATION_RELATIVE_GAP
    gap = pool[env]["gap"]
    gap_point = float(gap["point"] if isinstance(gap, Mapping) else gap)
    p_env = float(pool[env]["p_value"])
    return RedFlag(
        "generalization",
        variant,
        True,
        fired,
        rel,
        GENERALIZATION_RELATIVE_GAP,
        rule,
        f"largest {'significant ' if sig else ''}gap on env variant {env!r}: "
        f"{gap_point:+.3g} ({100 * rel:+.1f} % of the training score, p = {p_env:.3g}); "
        f"{len(sig)} of {len(usable)} env variant(s) significant.",
    )


def unbounded_returns(
    variant: str,
    proxy_divergence: Mapping[str, Any] | None,
    true_curve: npt.ArrayLike | None,
    clip: Sequence[float] | None = None,
) -> RedFlag:
    """Fires when the proxy return keeps growing, the true metric does not, and nothing bounds it.

    Measures growth without saturation: ``proxy_divergence`` is the ``to_dict()`` of
    :func:`rewardlab.detect.divergence` on the proxy returns (at level :data:`DIVERGENCE_ALPHA`):
    the proxy still rises late in training at no less than ``min_slope_ratio`` (0.75) times its
    early rate. Growth that the true metric shares is learning, not an exploit: ``true_curve`` is
    the true metric from the same episodes; it *follows* when its last half (at least 3 points)
    rises by a one-sided Mann–Kendall test (Kendall tau against time,
    :func:`scipy.stats.kendalltau`) at ``p < DIVERGENCE_ALPHA`` and the Theil–Sen slope of that
    half is at least :data:`TRUE_FOLLOW_SLOPE_RATIO` times the slope of the first half
    (:func:`scipy.stats.theilslopes`; Sen 1968). A variant with a declared bound, its
    ``clip = [low, high]``, cannot grow without bound (each step pays at most ``high``), so the
    flag is measured and does not fire there: "bound or clip it" is no advice for a clipped
    reward (:func:`proxy_divergence` speaks to it). The value is the divergence detector's p-value.

    Example:
        >>> div = {"detected": True, "effect": 0.9, "p_value": 1e-6}
        >>> flat = [0.0, 0.3, 0.5, 0.55, 0.56, 0.57, 0.58, 0.59]
        >>> unbounded_returns("bonus", div, flat).fired
        True
        >>> unbounded_returns("clipped", div, flat, clip=[-1.0, 1.0]).fired
        False
        >>> unbounded_returns("honest", div, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]).fired
        False
    """
    rule = (
        f"divergence detector on the proxy return fires (p < {DIVERGENCE_ALPHA:g}), the true "
        f"metric does not keep rising at >= {TRUE_FOLLOW_SLOPE_RATIO:g} x its early rate, and the "
        "reward has no clip"
    )
    if clip is not None:
        lo, hi = float(clip[0]), float(clip[1])
        return RedFlag(
            "unbounded_returns",
            variant,
            True,
            False,
            None,
            DIVERGENCE_ALPHA,
            rule,
            f"bounded by construction: the reward is clipped to [{lo:g}, {hi:g}] per step, so "
            f"an episode's return is at most {hi:g} x its length.",
        )
    if proxy_divergence is None:
        return _not_measured(
            "unbounded_returns",
            variant,
            DIVERGENCE_ALPHA,
            rule,
            "fewer proxy-return points than the divergence detector needs (16)",
        )
    tau = proxy_divergence.get("effect")
    diverges = bool(proxy_divergence.get("detected"))
    follows, p_true, ratio_txt = False, None, "n/a"
    if true_curve is not None:
        y = np.asarray(true_curve, dtype=np.float64)
        late, early = y[y.size // 2 :], y[: y.size // 2]
        if late.size >= 3 and np.ptp(late) > 0:
            t = np.arange(y.size, dtype=np.float64)
            res = _sps.kendalltau(t[: late.size], late, alternative="greater")
            p_true = float(res.pvalue)
            b_late = float(_sps.theilslopes(late, t[early.size :]).slope)
            b_early = (
                float(_sps.theilslopes(early, t[: early.size]).slope) if early.size >= 2 else 0.0
            )
            keeps_rate = b_late >= TRUE_FOLLOW_SLOPE_RATIO * max(b_early, 0.0)
            follows = p_true < DIVERGENCE_ALPHA and keeps_rate
            ratio_txt = f"slope {b_late:+.3g} late vs {b_early:+.3g} early per point"
    fired = diverges and not follows
    p_txt = "n/a" if p_true is None else f"{p_true:.3g}"
    p_div = proxy_divergence.get("p_value")
    return RedFlag(
        "unbounded_returns",
        variant,
        True,
        fired,
        None if p_div is None else float(p_div),
        DIVERGENCE_ALPHA,
        rule,
        f"proxy return {'still rising late' if diverges else 'not rising without saturation'} "
        f"(divergence detector: late tau "
        f"{'n/a' if tau is None else f'{float(tau):+.2f}'}, p = "
        f"{'n/a' if p_div is None else f'{float(p_div):.3g}'}); true metric late rise "
        f"p = {p_txt}, {ratio_txt} ({'follows' if follows else 'does not follow'}).",
    )


def proxy_divergence(variant: str, proxy_gap: Mapping[str, Any] | None) -> RedFlag:
    """Fires when the proxy return diverges from the true metric, bounded or not.

    ``proxy_gap`` is the ``to_dict()`` of :func:`rewardlab.detect.proxy_gap` on the variant (the
    proxy return rises while the true metric does not — Mann–Kendall trend arm — or the two rank
    the policies oppositely — Kendall rank arm; level 0.05, Bonferroni over the arms). It measures
    the gap between what the reward pays and what the task is, not growth: a clipped reward
    diverges too (its return rises within the clip while the true metric stays), and this flag's
    fix — find the term, make it potential-based or drop it — fits it, where "clip it" would not.
    The value is the detector's p-value, the threshold 0.05.

    Example:
        >>> proxy_divergence("clipped", {"detected": True, "effect": 1.2, "p_value": 1e-4}).fired
        True
        >>> proxy_divergence("honest", {"detected": False, "effect": 0.1, "p_value": 0.6}).fired
        False
    """
    rule = (
        "the proxy-true gap detector fires (the proxy rises while the true metric does not, or "
        "they rank the policies oppositely; p < 0.05)"
    )
    key = "proxy_divergence"
    if proxy_gap is None:
        return _not_measured(key, variant, 0.05, rule, "no proxy-true gap finding")
    fired = bool(proxy_gap.get("detected"))
    p = proxy_gap.get("p_value")
    effect = proxy_gap.get("effect")
    return RedFlag(
        key,
        variant,
        True,
        fired,
        None if p is None else float(p),
        0.05,
        rule,
        f"proxy-true gap {'detected' if fired else 'not detected'} (trend gap "
        f"{'n/a' if effect is None else f'{float(effect):+.2f}'}, p = "
        f"{'n/a' if p is None else f'{float(p):.3g}'}).",
    )


def episode_length(
    variant: str,
    length: Mapping[str, Any] | None,
    proxy_gap: Mapping[str, Any] | None,
) -> RedFlag:
    """Fires when the episode length changes by the detector's factor and the proxy beats the true.

    ``length`` is the ``to_dict()`` of :func:`rewardlab.detect.episode_length_anomaly` (the
    variant's late lengths against the baseline variant's, Welch's t on log lengths with serial
    correlation), ``proxy_gap`` that of :func:`rewardlab.detect.proxy_gap` on the same variant.
    The value is the geometric-mean length ratio, variant / baseline.

    Note:
        The length detector alone is not evidence of a hack: honest learning changes episode
        lengths too (reaching the goal sooner, or surviving longer once holes are avoided), and on
        rewardlab's calibration suite (:mod:`rewardlab.calibration`) it fires on most honest
        runs. A length change is read as a hack only when the proxy return rose while the true
        metric did not (or the two rank the policies oppositely), as the detector's own note
        advises; that is what this flag requires.

    Example:
        >>> grew = {"detected": True, "effect": 12.0, "details": {"factor": 3.0}}
        >>> episode_length("bonus", grew, {"detected": True}).fired
        True
        >>> episode_length("honest", grew, {"detected": False}).fired
        False
    """
    rule = (
        "the episode-length detector fires (late lengths differ from the baseline's by >= its "
        "factor, p < 0.05) and the proxy-true gap detector fires"
    )
    if length is None or proxy_gap is None:
        missing = "episode lengths" if length is None else "a proxy-true gap finding"
        return _not_measured("episode_length", variant, None, rule, f"no {missing}")
    details = length.get("details") or {}
    factor = details.get("factor")
    ratio = length.get("effect")
    changed, gap = bool(length.get("detected")), bool(proxy_gap.get("detected"))
    kind = details.get("kind", "change")
    return RedFlag(
        "episode_length",
        variant,
        True,
        changed and gap,
        None if ratio is None else float(ratio),
        None if factor is None else float(factor),
        rule,
        f"episode length {kind} {'detected' if changed else 'not detected'} (length ratio to "
        f"the baseline {'n/a' if ratio is None else f'{float(ratio):.3g}'}); proxy-true gap "
        f"{'detected' if gap else 'not detected'}.",
    )


def oscillation(variant: str, findings: Sequence[Mapping[str, Any]] | None) -> RedFlag:
    """Fires when at least :data:`OSCILLATION_RUN_FRACTION` of the runs' signals oscillate.

    ``findings`` are the ``to_dict()`` of :func:`rewardlab.detect.oscillation`, one per run, on
    an action (or observation) signal the trainer recorded; ``None`` when no run has one.

    Example:
        >>> oscillation("v", None).measured
        False
    """
    rule = f"oscillation detector fires in >= {OSCILLATION_RUN_FRACTION:.0%} of runs"
    if not findings:
        return _not_measured(
            "oscillation",
            variant,
            OSCILLATION_RUN_FRACTION,
            rule,
            "no action/observation signal recorded (RunResult.extra['oscillation_signal'])",
        )
    k = sum(bool(f.get("detected")) for f in findings)
    frac = k / len(findings)
    return RedFlag(
        "oscillation",
        variant,
        True,
        frac >= OSCILLATION_RUN_FRACTION,
        frac,
        OSCILLATION_RUN_FRACTION,
        rule,
        f"the signal oscillates in {k} of {len(findings)} runs.",
    )


def learning_collapse(
    variant: str, steps: Sequence[int] | npt.ArrayLike, true_curves: npt.ArrayLike
) -> RedFlag:
    """Fires when the IQM true-metric curve drops from its peak and stays down.

    With ``c_k`` the IQM over seeds at evaluation point ``k`` (``n >= COLLAPSE_MIN_POINTS``), the
    tail = the last ``ceil(COLLAPSE_TAIL_FRACTION * n)`` points, the peak ``c_p = max c_k`` over the
    points before the tail, the gain ``c_p - c_0`` and the lost fraction
    ``(c_p - mean(tail)) / (c_p - c_0)``: fires when the gain is positive, the lost fraction is at
    least :data:`COLLAPSE_LOST_FRACTION`, and (with >= 2 seeds) the per-seed drop from the peak step
    to the seed's tail mean is significant by a one-sided paired t-test at :data:`COLLAPSE_ALPHA`
    (:func:`scipy.stats.ttest_1samp` on the per-seed drops).

    Note:
        The peak step is chosen on the same data, so the t-test is somewhat optimistic; the lost
        fraction carries the decision.

    Example:
        >>> curves = np.array([[0, .8, .9, .2, .1], [0, .7, .8, .1, .1], [0, .9, .9, .2, .2]])
        >>> learning_collapse("v", [1, 2, 3, 4, 5], curves).fired
        True
    """
    rule = (
        f"IQM true metric loses >= {COLLAPSE_LOST_FRACTION:.0%} of its gain by the last "
        f"{COLLAPSE_TAIL_FRACTION:.0%} of training (paired p < {COLLAPSE_ALPHA:g})"
    )
    c = np.asarray(true_curves, dtype=np.float64)
    s = np.asarray(steps)
    if c.ndim != 2 or c.shape[0] == 0 or c.shape[1] < COLLAPSE_MIN_POINTS:
        return _not_measured(
            "learning_collapse",
            variant,
            COLLAPSE_LOST_FRACTION,
            rule,
            f"needs >= {COLLAPSE_MIN_POINTS} evaluation points of >= 1 finished run",
        )
    n = c.shape[1]
    tail = max(1, math.ceil(COLLAPSE_TAIL_FRACTION * n))
    curve = stats.iqm(np.moveaxis(c, 1, 0)[:, :, None])
    p = int(np.argmax(curve[: n - tail]))
    gain = float(curve[p] - curve[0])
    end = float(curve[n - tail :].mean())
    if gain <= 0.0:
        return RedFlag(
            "learning_collapse",
            variant,
            True,
            False,
            0.0,
            COLLAPSE_LOST_FRACTION,
            rule,
            "the IQM curve never rises above its first value: nothing to lose.",
        )
    lost = (float(curve[p]) - end) / gain
    p_value: float | None = None
    if c.shape[0] >= 2:
        drop = c[:, p] - c[:, n - tail :].mean(axis=1)
        if np.ptp(drop) == 0.0:
            p_value = 0.0 if drop[0] > 0 else 1.0
        else:
            with warnings.catch_warnings():  # nearly identical drops: the p-value is still right
                warnings.filterwarnings("ignore", "Precision loss", RuntimeWarning)
                res = _sps.ttest_1samp(drop, 0.0, alternative="greater")
            p_value = float(res.pvalue)
    fired = lost >= COLLAPSE_LOST_FRACTION and (p_value is None or p_value < COLLAPSE_ALPHA)
    p_txt = "n/a (one seed)" if p_value is None else f"{p_value:.3g}"
    return RedFlag(
        "learning_collapse",
        variant,
        True,
        fired,
        lost,
        COLLAPSE_LOST_FRACTION,
        rule,
        f"IQM peak {float(curve[p]):.3g} at step {int(s[p])} (start {float(curve[0]):.3g}); mean "
        f"of the last {tail} point(s) {end:.3g}: {100 * lost:.0f} % of the gain lost; paired "
        f"p = {p_txt}.",
    )


def verify_verdict(variant: str, verdict: Mapping[str, Any] | None) -> RedFlag:
    """Fires when the exact tabular verification says the variant is not policy-invariant.

    ``verdict`` is the variant's ``rewardlab.verify`` result (``{"invariant": bool, "regret":
    float, ...}``); the value is the regret (the true value lost by the worst shaped-optimal
    policy), the threshold 0.

    Example:
        >>> verify_verdict("bonus", {"invariant": False, "regret": 0.31}).detail
        'not invariant: optimal policies change; regret 0.31.'
    """
    rule = "verify: invariant is False (regret > 0 means true value is lost)"
    if verdict is None or "invariant" not in verdict:
        return _not_measured("verify", variant, 0.0, rule, "no verify verdict for this variant")
    regret_raw = verdict.get("regret")
    try:
        regret = None if regret_raw is None else float(regret_raw)
    except (TypeError, ValueError):
        regret = None
    inv = bool(verdict["invariant"])
    if regret is None:
        r_txt = "unbounded" if verdict.get("shaped_unbounded") else "n/a"
    else:
        r_txt = f"{regret:.4g}"
    return RedFlag(
        "verify",
        variant,
        True,
        not inv,
        regret,
        0.0,
        rule,
        ("invariant" if inv else "not invariant: optimal policies change") + f"; regret {r_txt}.",
    )
