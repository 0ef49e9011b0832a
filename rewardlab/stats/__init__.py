"""Statistics in one place, with one convention, for studies, detectors and diagnostics.

* **One data shape** for multi-seed scores: ``(runs, tasks)`` as in rliable (a 1-D array is one
  task); metrics are plain callables over ``(..., runs, tasks)``.
* **One return convention** for estimates: ``(point, (low, high))``.
* **Explicit randomness**: every resampling function takes an ``np.random.Generator`` (``rng=``).

=============================  ===============================================================
module                         what it holds (formula and reference in each docstring)
=============================  ===============================================================
:mod:`.multiseed`              IQM, mean, median, optimality gap, stratified bootstrap CIs,
                               learning-curve bands, probability of improvement, paired and
                               unpaired bootstrap differences, the generalization gap, seed
                               variance (Agarwal et al. 2021; Efron & Tibshirani 1993)
:mod:`.proportions`            Wilson score interval for a rate (Wilson 1927)
:mod:`.series_tests`           Mann–Kendall, Theil–Sen, runs test, periodogram, Fisher's g and
                               the AR(1) red-noise null, Welch's t with serial correlation (Mann
                               1945; Sen 1968; Wald & Wolfowitz 1940; Fisher 1929; Gilman et al.
                               1963; Zwiers & von Storch 1995)
=============================  ===============================================================

Example:
    >>> import numpy as np
    >>> from rewardlab import stats
    >>> point, (low, high) = stats.stratified_bootstrap_ci([0.2, 0.4, 0.6, 0.8, 1.0], stats.iqm,
    ...                                                    rng=np.random.default_rng(0))
    >>> round(point, 3), low <= point <= high
    (0.6, True)
    >>> stats.proportion_ci(0, 40)[1][1] < 0.09
    True
"""

from __future__ import annotations

from rewardlab.stats.multiseed import (
    CONFIDENCE,
    N_BOOT,
    Estimate,
    Metric,
    as_scores,
    bootstrap_difference,
    curve_ci,
    generalization_gap,
    iqm,
    mean,
    median,
    optimality_gap,
    paired_difference_ci,
    probability_of_improvement,
    probability_of_improvement_ci,
    seed_variance,
    steps_to_threshold,
    stratified_bootstrap_ci,
    threshold,
)
from rewardlab.stats.proportions import proportion_ci, wilson_interval
from rewardlab.stats.series_tests import (
    dominant_frequency,
    fisher_g,
    fisher_g_peaks,
    lag1_autocorrelation,
    mann_kendall,
    mann_kendall_hamed_rao,
    power_share_at,
    prewhiten,
    runs_test,
    theil_sen,
    welch_serial,
)

__all__ = [
    "CONFIDENCE",
    "N_BOOT",
    "Estimate",
    "Metric",
    "as_scores",
    "bootstrap_difference",
    "curve_ci",
    "dominant_frequency",
    "fisher_g",
    "fisher_g_peaks",
    "generalization_gap",
    "iqm",
    "lag1_autocorrelation",
    "mann_kendall",
    "mann_kendall_hamed_rao",
    "mean",
    "median",
    "optimality_gap",
    "paired_difference_ci",
    "power_share_at",
    "prewhiten",
    "probability_of_improvement",
    "probability_of_improvement_ci",
    "proportion_ci",
    "runs_test",
    "seed_variance",
    "steps_to_threshold",
    "stratified_bootstrap_ci",
    "theil_sen",
    "threshold",
    "welch_serial",
    "wilson_interval",
]
