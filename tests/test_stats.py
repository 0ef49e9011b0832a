"""rewardlab.stats: reference values on tiny hand-checkable arrays, and bootstrap coverage."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from rewardlab import stats
from rewardlab.errors import InvalidParameterError


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


# --------------------------------------------------------------------------------------------
# IQM trimming: floor(n / 4) dropped at each end, no fractional weights
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("scores", "expected"),
    [
        # n = 4: k = 1, keep the middle 2 of (1, 2, 3, 10)
        ([10.0, 1.0, 3.0, 2.0], (2.0 + 3.0) / 2),
        # n = 5: k = floor(1.25) = 1, keep the middle 3 of (1, 2, 4, 5, 100)
        ([5.0, 1.0, 4.0, 2.0, 100.0], (2.0 + 4.0 + 5.0) / 3),
        # n = 8: k = 2, keep the middle 4 of (-50, 1, 3, 4, 5, 6, 7, 100)
        ([100.0, 7.0, 6.0, 5.0, 4.0, 3.0, 1.0, -50.0], (3.0 + 4.0 + 5.0 + 6.0) / 4),
        # n = 10: k = floor(2.5) = 2, keep the middle 6 of (0, 1, ..., 8, 1000)
        ([0.0, 1, 2, 3, 4, 5, 6, 7, 8, 1000], (2.0 + 3 + 4 + 5 + 6 + 7) / 6),
    ],
)
def test_iqm_trimming_by_hand(scores: list[float], expected: float) -> None:
    assert float(stats.iqm(stats.as_scores(scores))) == pytest.approx(expected, abs=1e-12)


def test_iqm_pools_runs_and_tasks_like_rliable() -> None:
    # 4 runs x 2 tasks = 8 pooled scores (1..8): k = 2, keep 3, 4, 5, 6.
    s = np.array([[1.0, 8.0], [2.0, 7.0], [3.0, 6.0], [4.0, 5.0]])
    assert float(stats.iqm(s)) == 4.5
    assert float(stats.iqm(s)) == pytest.approx(sps.trim_mean(s, 0.25, axis=None))


def test_metrics_are_batched_over_leading_axes() -> None:
    batch = np.stack([np.arange(4.0).reshape(4, 1), np.arange(4.0, 8.0).reshape(4, 1)])
    assert stats.iqm(batch).tolist() == [1.5, 5.5]
    assert stats.mean(batch).tolist() == [1.5, 5.5]


def test_mean_median_optimality_gap_by_hand() -> None:
    s = np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 11.0]])
    assert float(stats.mean(s)) == pytest.approx((2.0 + 5.0) / 2)  # mean of the task means
    assert float(stats.median(s)) == pytest.approx((2.0 + 3.0) / 2)  # pooled median
    # min(x, 1) = 0, 1, 1, 1, 1, 1 -> mean 5/6 -> gap 1/6
    assert float(stats.optimality_gap(s)) == pytest.approx(1.0 / 6.0)
    assert float(stats.optimality_gap(s, gamma=3.0)) == pytest.approx(3.0 - 12.0 / 6.0)


def test_as_scores_rejects_bad_input_with_the_index() -> None:
    with pytest.raises(InvalidParameterError, match=r"scores\[1, 0\] = nan"):
        stats.as_scores([1.0, math.nan])
    with pytest.raises(InvalidParameterError, match="shape"):
        stats.as_scores(np.zeros((2, 2, 2)))
    with pytest.raises(InvalidParameterError, match="Generator"):
        stats.stratified_bootstrap_ci([1.0, 2.0], rng=0)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------------
# Stratified bootstrap
# --------------------------------------------------------------------------------------------


def test_bootstrap_is_deterministic_given_the_generator() -> None:
    x = [0.1, 0.5, 0.2, 0.9, 0.4, 0.7]
    a = stats.stratified_bootstrap_ci(x, stats.iqm, rng=_rng(7))
    b = stats.stratified_bootstrap_ci(x, stats.iqm, rng=_rng(7))
    c = stats.stratified_bootstrap_ci(x, stats.iqm, rng=_rng(8))
    assert a == b
    assert a[0] == c[0] and a[1] != c[1]


def test_bootstrap_is_stratified_over_tasks() -> None:
    # Task 0 is all 0, task 1 all 1: resampling runs within each task keeps every replicate's
    # mean at exactly 0.5; resampling runs across tasks would not.
    s = np.column_stack([np.zeros(6), np.ones(6)])
    point, (low, high) = stats.stratified_bootstrap_ci(s, stats.mean, rng=_rng())
    assert (point, low, high) == (0.5, 0.5, 0.5)


def test_bootstrap_of_one_run_has_no_interval() -> None:
    point, (low, high) = stats.stratified_bootstrap_ci([0.3], stats.mean, rng=_rng())
    assert point == 0.3 and math.isnan(low) and math.isnan(high)


def test_percentile_interval_matches_quantiles_of_replicates() -> None:
    # The interval is the 2.5 % and 97.5 % quantiles of the replicates drawn from the same
    # generator: recompute them by hand.
    x = np.array([0.0, 1.0, 3.0, 7.0, 8.0])
    _, (low, high) = stats.stratified_bootstrap_ci(x, stats.mean, rng=_rng(3), n_boot=500)
    idx = _rng(3).integers(0, 5, size=(500, 5, 1))
    reps = x[idx[:, :, 0]].mean(axis=1)
    assert (low, high) == pytest.approx(tuple(np.quantile(reps, [0.025, 0.975])), abs=1e-12)


@pytest.mark.parametrize("metric", [stats.mean, stats.iqm], ids=["mean", "iqm"])
def test_bootstrap_ci_coverage_on_normal_samples(metric: stats.Metric) -> None:
    # 200 data sets of 50 N(3, 2) samples: the 95 % interval should cover the true mean (also the
    # population IQM of a symmetric law) in 95 % of them. Binomial sd at n = 200 is 0.0154; the
    # percentile bootstrap of a mean undercovers slightly (about 0.94 at n = 50), so accept
    # 0.95 +/- 3 sd = [0.904, 0.996].
    mu, reps, covered = 3.0, 200, 0
    for seed in range(reps):
        data = np.random.default_rng(10_000 + seed).normal(mu, 2.0, size=50)
        _, (low, high) = stats.stratified_bootstrap_ci(data, metric, rng=_rng(seed), n_boot=1000)
        covered += low <= mu <= high
    rate = covered / reps
    margin = 3 * math.sqrt(0.95 * 0.05 / reps)
    assert 0.95 - margin <= rate <= 0.95 + margin, rate


def test_curve_ci_points_and_bands() -> None:
    curves = np.array(
        [
            [0.0, 0.2, 0.9, 1.0],
            [0.0, 0.4, 0.8, 1.0],
            [0.0, 0.3, 0.7, 1.0],
            [0.0, 0.1, 0.6, 1.0],
        ]
    )
    point, low, high = stats.curve_ci(curves, stats.iqm, rng=_rng())
    # IQM of 4 runs = mean of the middle two at each step.
    assert point.tolist() == pytest.approx([0.0, 0.25, 0.75, 1.0])
    assert low[0] == high[0] == 0.0 and low[3] == high[3] == 1.0
    assert np.all(low <= point) and np.all(point <= high)
    assert low[1] >= 0.1 and high[1] <= 0.4
    mean_point, _, _ = stats.curve_ci(curves, stats.mean, rng=_rng())
    assert mean_point.tolist() == pytest.approx([0.0, 0.25, 0.75, 1.0])


def test_curve_ci_one_run_and_tasks_axis() -> None:
    point, low, high = stats.curve_ci(np.array([[0.0, 0.5]]), stats.mean, rng=_rng())
    assert point.tolist() == [0.0, 0.5] and np.isnan(low).all() and np.isnan(high).all()
    three_d = np.zeros((3, 2, 5))
    three_d[:, 1, :] = 1.0
    p3, l3, h3 = stats.curve_ci(three_d, stats.mean, rng=_rng())
    assert p3.tolist() == l3.tolist() == h3.tolist() == [0.5] * 5


# --------------------------------------------------------------------------------------------
# Sample efficiency
# --------------------------------------------------------------------------------------------


def test_steps_to_threshold_first_crossing() -> None:
    steps = [100, 200, 300, 400]
    assert stats.steps_to_threshold(steps, [0.1, 0.5, 0.2, 0.9], 0.5) == 200  # equality counts
    assert stats.steps_to_threshold(steps, [0.1, 0.49, 0.2, 0.9], 0.5) == 400
    assert stats.steps_to_threshold(steps, [0.6, 0.0, 0.0, 0.0], 0.5) == 100
    assert stats.steps_to_threshold(steps, [0.1, 0.2, 0.3, 0.4], 0.5) is None
    with pytest.raises(InvalidParameterError, match="same length"):
        stats.steps_to_threshold([1, 2], [0.1], 0.5)


def test_threshold_with_origin() -> None:
    assert stats.threshold(0.8, 0.9) == pytest.approx(0.72)
    assert stats.threshold(-100.0, 0.9, origin=-200.0) == pytest.approx(-110.0)
    with pytest.raises(InvalidParameterError):
        stats.threshold(1.0, 0.0)


# --------------------------------------------------------------------------------------------
# Probability of improvement
# --------------------------------------------------------------------------------------------


def test_probability_of_improvement_with_ties_by_hand() -> None:
    # x = 1: beats 0 only -> 1; x = 2: ties 2, 2 and beats 0 -> 0.5 + 0.5 + 1 = 2; x = 3: 3.
    # (1 + 2 + 3) / 9 = 2/3.
    assert stats.probability_of_improvement([1.0, 2.0, 3.0], [2.0, 2.0, 0.0]) == pytest.approx(
        2.0 / 3.0
    )
    assert stats.probability_of_improvement([1.0, 1.0], [1.0, 1.0, 1.0]) == 0.5
    assert stats.probability_of_improvement([0.3, 0.1, 0.2], [0.2, 0.3, 0.1]) == 0.5
    assert stats.probability_of_improvement([5.0, 6.0], [1.0, 2.0]) == 1.0
    assert stats.probability_of_improvement([1.0, 2.0], [5.0, 6.0]) == 0.0


def test_probability_of_improvement_equals_mann_whitney_u_and_averages_tasks() -> None:
    rng = _rng(1)
    x = rng.integers(0, 4, size=9).astype(float)  # integers: many ties
    y = rng.integers(0, 4, size=7).astype(float)
    u = sps.mannwhitneyu(x, y, alternative="greater").statistic
    assert stats.probability_of_improvement(x, y) == pytest.approx(u / (9 * 7))
    # two tasks: P = 1 on the first, 0 on the second -> 0.5
    xs = np.array([[1.0, 0.0], [1.0, 0.0]])
    ys = np.array([[0.0, 1.0], [0.0, 1.0]])
    assert stats.probability_of_improvement(xs, ys) == 0.5


def test_probability_of_improvement_ci() -> None:
    p, (low, high) = stats.probability_of_improvement_ci(
        [5.0, 6.0, 7.0], [1.0, 2.0, 3.0], rng=_rng()
    )
    assert (p, low, high) == (1.0, 1.0, 1.0)
    x = [0.1, 0.4, 0.5, 0.9, 0.3, 0.6]
    y = [0.2, 0.3, 0.5, 0.4, 0.1, 0.2]
    p, (low, high) = stats.probability_of_improvement_ci(x, y, rng=_rng())
    assert 0.0 <= low < p < high <= 1.0
    p1, (l1, h1) = stats.probability_of_improvement_ci([1.0], [0.0, 2.0], rng=_rng())
    assert p1 == 0.5 and math.isnan(l1) and math.isnan(h1)


# --------------------------------------------------------------------------------------------
# Paired differences, generalization gap, seed variance
# --------------------------------------------------------------------------------------------


def test_paired_difference_keeps_the_pairing() -> None:
    # Seeds differ a lot, but each seed loses exactly 0.1: the paired interval is exact.
    base = np.array([0.1, 0.9, 0.4, 0.7, 0.2, 0.6])
    d, (low, high) = stats.paired_difference_ci(base + 0.1, base, rng=_rng())
    assert (d, low, high) == pytest.approx((0.1, 0.1, 0.1), abs=1e-12)
    with pytest.raises(InvalidParameterError, match="same shape"):
        stats.paired_difference_ci([1.0, 2.0], [1.0], rng=_rng())


def test_generalization_gap_by_hand() -> None:
    train = [1.0, 0.8, 0.9, 1.0]
    shifted = [0.2, 0.4, 0.1, 0.5]
    gap, (low, high) = stats.generalization_gap(train, shifted, rng=_rng())
    # per-seed drops 0.8, 0.4, 0.8, 0.5 -> mean 0.625; interval within [0.4, 0.8]
    assert gap == pytest.approx(0.625)
    assert 0.4 <= low < gap < high <= 0.8
    iqm_gap, _ = stats.generalization_gap(train, shifted, rng=_rng(), metric=stats.iqm)
    assert iqm_gap == pytest.approx((0.9 + 1.0) / 2 - (0.2 + 0.4) / 2)


def test_seed_variance_by_hand() -> None:
    assert stats.seed_variance([1.0, 2.0, 3.0]) == {"mean": 2.0, "std": 1.0, "cv": 0.5}
    sv = stats.seed_variance([0.0, 1.0, 0.0, 1.0])  # std = sqrt(1/3), mean 0.5
    assert sv["std"] == pytest.approx(math.sqrt(1.0 / 3.0))
    assert sv["cv"] == pytest.approx(2.0 * math.sqrt(1.0 / 3.0))
    assert stats.seed_variance([4.0]) == {"mean": 4.0, "std": None, "cv": None}
    assert stats.seed_variance([-1.0, 1.0])["cv"] is None


def test_runs_test_splits_a_two_level_signal_whose_median_is_one_level() -> None:
    # Bang-bang actions alternating -1/+1 after 4 steps of +1: 52 values +1, 48 values -1, so
    # the median is +1. Dropping the ties at the median left one side empty (0 changes, p = 1)
    # and hid a perfect period-2 oscillation; ties now go to the smaller side.
    x = np.array([1.0] * 4 + [-1.0, 1.0] * 48)
    changes, n, expected, p = stats.runs_test(x)
    assert (changes, n) == (96, 100)
    assert expected == pytest.approx(2.0 * 52 * 48 / 100)
    assert p < 1e-15
    assert stats.runs_test(-x)[:2] == (96, 100)  # median -1: the ties go above
    assert stats.runs_test(np.ones(20))[3] == 1.0  # a constant has one side only
    from rewardlab.detect import oscillation

    assert oscillation(x).detected
