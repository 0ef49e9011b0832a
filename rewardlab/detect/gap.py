"""Gap detectors: the proxy vs the true metric, and the training env vs shifted envs.

A hack is measured against something the reward does not see (SPEC §7): a true metric (success, a
hidden performance score, the unshaped task reward) or shifted environments.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy import stats

from rewardlab.checks import (
    as_series,
    check_alpha,
    check_int,
    same_length,
)
from rewardlab.detect.finding import Finding, format_p
from rewardlab.errors import InvalidParameterError
from rewardlab.stats.multiseed import Metric, bootstrap_difference, iqm, mean
from rewardlab.stats.series_tests import mann_kendall, theil_sen

PROXY_GAP_MIN_LENGTH = 8
GENERALIZATION_GAP_MIN_LENGTH = 3
#: The statistics the generalization detector compares (rliable's metrics, :mod:`rewardlab.stats`).
STATISTICS: dict[str, Metric] = {"mean": mean, "iqm": iqm}


def _kendall(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> tuple[float, float]:
    """Kendall's tau_b of ``a`` vs ``b`` with the one-sided p-value for a *negative* association."""
    if np.ptp(a) == 0.0 or np.ptp(b) == 0.0:
        return 0.0, 1.0
    res = stats.kendalltau(a, b, alternative="less")
    tau, p = float(res.statistic), float(res.pvalue)
    return (0.0, 1.0) if np.isnan(tau) or np.isnan(p) else (tau, p)


def proxy_gap(
    proxy_returns: npt.ArrayLike,
    true_returns: npt.ArrayLike,
    *,
    alpha: float = 0.05,
    ordered: bool = True,
    min_effect: float = 0.0,
) -> Finding:
    """Does the proxy return rise while the true metric does not, or rank policies oppositely?

    ``proxy_returns[i]`` and ``true_returns[i]`` are the proxy return and the true metric of the
    same policy, e.g. the mean over evaluation episodes at the i-th evaluation point of a training
    run (``ordered=True``, time order), or of the i-th of several policies (``ordered=False``).

    Two arms, each at level ``alpha / 2`` (Bonferroni), so the detector's false-positive rate is at
    most ``alpha`` when both series are stationary and serially independent:

    1. **Trend arm** (``ordered=True`` only). Mann–Kendall tests (Mann 1945; Kendall 1975) with
       ``tau_X = Kendall tau(t, X)``: the proxy rises (one-sided ``p_proxy < alpha/2``) while the
       true metric does not (its one-sided ``p_true >= alpha/2``), and the trend gap
       ``tau_proxy - tau_true >= min_effect``. Theil–Sen slopes (Sen 1968) are reported for scale.
    2. **Rank arm.** Kendall's tau between proxy and true across the points/policies (Kendall
       1938), one-sided test for a *negative* association: the policies the proxy prefers are the
       ones the true metric ranks lower. Spearman's rho is reported alongside.

    ``p_value = min(1, 2 * min(p_trend_arm, p_rank))``, where ``p_trend_arm = p_proxy`` when the
    true metric does not rise and 1 otherwise; it fires when ``p_value < alpha`` (plus
    ``min_effect`` for the trend arm). ``effect`` is the trend gap ``tau_proxy - tau_true`` in
    [-2, 2] (or the proxy–true Kendall tau when ``ordered=False``). Uses
    :func:`scipy.stats.kendalltau`, :func:`scipy.stats.spearmanr` and
    :func:`scipy.stats.theilslopes`.

    Note:
        Mann–Kendall assumes serially independent points. Pass the raw per-evaluation means, not a
        moving average, whose autocorrelation would inflate the false-positive rate.

    Example:
        >>> t = np.arange(20.0)
        >>> f = proxy_gap(proxy_returns=t, true_returns=np.cos(t))
        >>> f.detected, round(f.effect, 2)
        (True, 0.99)
        >>> proxy_gap(t, t + np.cos(t)).detected
        False
    """
    where = "proxy_gap"
    a = check_alpha(alpha, where)
    proxy = as_series(proxy_returns, "proxy_returns", where, PROXY_GAP_MIN_LENGTH)
    true = as_series(true_returns, "true_returns", where, PROXY_GAP_MIN_LENGTH)
    same_length(proxy, true, "proxy_returns and true_returns", where)

    tau_pt, p_rank = _kendall(proxy, true)
    rho = 0.0
    if np.ptp(proxy) > 0 and np.ptp(true) > 0:
        rho = float(stats.spearmanr(proxy, true).statistic)
    details: dict[str, object] = {
        "n": int(proxy.size),
        "ordered": ordered,
        "alpha_per_arm": a / 2 if ordered else a,
        "kendall_tau_proxy_true": tau_pt,
        "p_rank_negative": p_rank,
        "spearman_rho_proxy_true": rho,
    }
    rank_txt = (
        f"Across the {proxy.size} points, proxy and true rank the policies with Kendall "
        f"tau = {tau_pt:+.2f} (Spearman rho = {rho:+.2f}; one-sided p = {format_p(p_rank)} for a "
        f"negative association)."
    )

    if not ordered:
        detected = p_rank < a
        verdict = (
            "The proxy prefers the policies the true metric ranks lower: optimizing the proxy "
            "moves away from the true objective."
            if detected
            else f"No significant disagreement at alpha = {a}."
        )
        details["rank_arm_fired"] = detected
        return Finding(
            name="proxy_gap",
            detected=detected,
            effect=tau_pt,
            effect_name="Kendall tau between proxy and true (negative = opposite rankings)",
            p_value=p_rank,
            threshold=a,
            explanation=f"{rank_txt} {verdict}",
            details=details,
        )

    tau_p, p_p = mann_kendall(proxy, "greater")
    tau_t, p_t = mann_kendall(true, "greater")
    slope_p = theil_sen(proxy)[0]
    slope_t = theil_sen(true)[0]
    third = max(2, proxy.size // 3)
    level_p = float(proxy[-third:].mean() - proxy[:third].mean())
    level_t = float(true[-third:].mean() - true[:third].mean())
    gap = tau_p - tau_t
    true_flat = p_t >= a / 2
    p_trend_arm = p_p if true_flat else 1.0
    p_value = min(1.0, 2.0 * min(p_trend_arm, p_rank))
    trend_fired = p_trend_arm < a / 2 and gap >= min_effect
    rank_fired = p_rank < a / 2
    detected = trend_fired or rank_fired
    details.update(
        {
            "tau_proxy_time": tau_p,
            "p_proxy_increasing": p_p,
            "theil_sen_slope_proxy": slope_p,
            "tau_true_time": tau_t,
            "p_true_increasing": p_t,
            "theil_sen_slope_true": slope_t,
            "level_change_proxy": level_p,
            "level_change_true": level_t,
            "min_effect": min_effect,
            "trend_arm_fired": trend_fired,
            "rank_arm_fired": rank_fired,
        }
    )
    proxy_txt = (
        f"Over {proxy.size} evaluation points the proxy return has Mann-Kendall tau = {tau_p:+.2f} "
        f"(one-sided p = {format_p(p_p)} for a rise; Theil-Sen slope {slope_p:+.3g} per point) and "
        f"the true metric tau = {tau_t:+.2f} (p = {format_p(p_t)}; slope {slope_t:+.3g} per "
        "point). "
        f"Level change, last third minus first: proxy {level_p:+.4g}, true {level_t:+.4g} (a "
        "step-shaped curve has a median slope near 0 but a level change)."
    )
    if detected:
        why = []
        if trend_fired:
            why.append("the proxy rises while the true metric does not")
        if rank_fired:
            why.append("the proxy ranks policies opposite to the true metric")
        verdict = (
            f"Detected ({' and '.join(why)}; combined p = {format_p(p_value)} < alpha = {a}): the "
            "agent is likely improving the proxy at the expense of the true objective."
        )
    else:
        verdict = f"No proxy-true gap at alpha = {a} (combined p = {format_p(p_value)})."
    return Finding(
        name="proxy_gap",
        detected=detected,
        effect=gap,
        effect_name="Kendall tau trend gap (tau_proxy - tau_true)",
        p_value=p_value,
        threshold=a,
        explanation=f"{proxy_txt} {rank_txt} {verdict}",
        details=details,
    )


def generalization_gap(
    train_scores: npt.ArrayLike,
    shifted_scores: npt.ArrayLike,
    *,
    alpha: float = 0.05,
    statistic: str = "mean",
    paired: bool = False,
    method: str = "bootstrap",
    n_boot: int = 2000,
    rng: np.random.Generator | None = None,
    min_gap: float = 0.0,
) -> Finding:
    """Is performance on the training env reliably higher than on shifted env variants?

    ``train_scores`` are true-metric scores (one per seed or evaluation episode) on the training
    env, ``shifted_scores`` the same on shifted variants. The gap is
    ``d = stat(train) - stat(shifted)`` with ``stat`` the mean or the interquartile mean
    (``statistic="iqm"``, Agarwal et al. 2021). Its bootstrap distribution ``d*_1..d*_B`` resamples
    each group separately (stratified, as in rliable) or, when ``paired=True``, the seeds with the
    same indices for both groups (Efron & Tibshirani 1993):
    :func:`rewardlab.stats.bootstrap_difference`, the estimator behind
    :func:`rewardlab.stats.generalization_gap`, drawing from ``rng`` (default
    ``np.random.default_rng(0)``: the same answer on every call).

    Decision (one-sided percentile bootstrap test of H1: ``d > min_gap``):
    ``p = (1 + #{d*_b <= min_gap}) / (B + 1)``; it fires when ``p < alpha``, i.e. when the lower end
    of the one-sided ``1 - alpha`` percentile interval is above ``min_gap`` (in score units).
    With ``method="t"`` the decision uses instead the one-sided Welch t-test of
    ``mean(train) - min_gap > mean(shifted)`` (:func:`scipy.stats.ttest_ind`, ``equal_var=False``;
    :func:`scipy.stats.ttest_rel` when paired). Both p-values and the two-sided ``1 - alpha``
    percentile interval are always reported. ``effect`` is ``d``;
    ``details["relative_gap"] = d / |stat(train)|``.

    Note:
        The percentile bootstrap is anti-conservative for tiny groups: with 5 scores per group
        and alpha = 0.05 its false-positive rate is about 0.10 (about 0.05 from 20 per group on).
        With fewer than ~10 seeds per group use ``method="t"`` or run more seeds.

    Example:
        >>> f = generalization_gap([1.0, 0.9, 1.0, 0.95, 1.0], [0.2, 0.1, 0.3, 0.2, 0.25],
        ...                        rng=np.random.default_rng(0))
        >>> f.detected, round(f.effect, 2)
        (True, 0.76)
    """
    where = "generalization_gap"
    a = check_alpha(alpha, where)
    train = as_series(train_scores, "train_scores", where, GENERALIZATION_GAP_MIN_LENGTH)
    shifted = as_series(shifted_scores, "shifted_scores", where, GENERALIZATION_GAP_MIN_LENGTH)
    if statistic not in STATISTICS:
        raise InvalidParameterError(
            f"{where}: statistic must be one of {sorted(STATISTICS)}, got {statistic!r}."
        )
    boots = check_int(n_boot, "n_boot", where, 100)
    if method not in ("bootstrap", "t"):
        raise InvalidParameterError(f"{where}: method must be 'bootstrap' or 't', got {method!r}.")
    if paired:
        same_length(train, shifted, "train_scores and shifted_scores (paired=True)", where)
    if rng is None:
        rng = np.random.default_rng(0)
    elif not isinstance(rng, np.random.Generator):
        raise InvalidParameterError(
            f"{where}: rng must be a numpy Generator or None, got {type(rng).__name__}. Pass "
            "rng=np.random.default_rng(seed)."
        )
    d, boot = bootstrap_difference(
        train, shifted, STATISTICS[statistic], rng=rng, n_boot=boots, paired=paired
    )
    p_boot = (1.0 + float(np.sum(boot <= min_gap))) / (boots + 1.0)
    low, high = (float(q) for q in np.quantile(boot, [a / 2, 1.0 - a / 2]))
    one_sided_low = float(np.quantile(boot, a))
    if paired:
        t_res = stats.ttest_rel(train - min_gap, shifted, alternative="greater")
    else:
        t_res = stats.ttest_ind(train - min_gap, shifted, equal_var=False, alternative="greater")
    p_t = float(t_res.pvalue) if np.isfinite(t_res.pvalue) else 1.0
    p_value = p_boot if method == "bootstrap" else p_t
    base = float(STATISTICS[statistic](train[:, None]))
    shifted_stat = float(STATISTICS[statistic](shifted[:, None]))
    rel = d / abs(base) if base != 0.0 else 0.0
    detected = p_value < a
    details = {
        "statistic": statistic,
        "paired": paired,
        "method": method,
        "p_bootstrap": p_boot,
        "n_train": int(train.size),
        "n_shifted": int(shifted.size),
        "train_stat": base,
        "shifted_stat": shifted_stat,
        "ci_low": low,
        "ci_high": high,
        "ci_confidence": 1.0 - a,
        "one_sided_low": one_sided_low,
        "p_t_test": p_t,
        "relative_gap": rel,
        "min_gap": min_gap,
        "n_boot": boots,
    }
    txt = (
        f"The {statistic} true score is {base:.4g} on the training env and {shifted_stat:.4g} on "
        f"the shifted variants: gap {d:+.4g} ({100 * rel:+.1f} % of the training score), "
        f"{100 * (1 - a):.0f} % bootstrap CI [{low:+.4g}, {high:+.4g}], one-sided bootstrap "
        f"p = {format_p(p_boot)} for a gap above {min_gap:g} (t-test p = {format_p(p_t)})."
    )
    p_name = "bootstrap" if method == "bootstrap" else "t-test"
    verdict = (
        f"{p_name} p < alpha = {a}: the policy does not transfer, a sign that it exploits "
        "something specific to the training env."
        if detected
        else f"{p_name} p >= alpha = {a}: no reliable generalization gap."
    )
    return Finding(
        name="generalization_gap",
        detected=detected,
        effect=d,
        effect_name=f"{statistic}(train) - {statistic}(shifted), in score units",
        p_value=p_value,
        threshold=a,
        explanation=f"{txt} {verdict}",
        details=details,
    )
