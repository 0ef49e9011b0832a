"""rl.detect.oscillation against its targets (issue 11) on synthetic signals with known truth.

Quiet (<= 5 % firing) on smooth signals — AR(1) red noise with rho in {0.5, 0.9, 0.95, 0.99} and
sinusoids of fewer than ``min_cycles`` cycles — and firing (>= 90 %) on period-2, -3, -4 and -8
square waves under Gaussian noise as strong as the wave (sigma = 1). 200 replicates per case: a
binomial rate of 5 % gives at most 10 firings, so ``k <= 10`` fails with probability < 1e-6
at the observed rates (< 1 %) and a true rate of 10 % would be caught (P(k <= 10) = 0.01).
"""

from __future__ import annotations

import numpy as np
import pytest

import rewardlab as rl

N = 200  # steps: one Pendulum episode
REPS = 200


def ar1(rho: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """A stationary Gaussian AR(1) series ``x_t = rho x_{t-1} + eps_t``."""
    eps = rng.normal(size=n)
    x = np.empty(n)
    x[0] = eps[0] / np.sqrt(1.0 - rho**2)
    for i in range(1, n):
        x[i] = rho * x[i - 1] + eps[i]
    return x


def square(period: int, n: int) -> np.ndarray:
    t = np.arange(n)
    return np.where((t % period) < period / 2, 1.0, -1.0)


@pytest.mark.parametrize("rho", [0.5, 0.9, 0.95, 0.99])
def test_quiet_on_red_noise(rho: float) -> None:
    rng = np.random.default_rng(int(rho * 1000))
    signals = [ar1(rho, N, rng) for _ in range(REPS)]
    assert sum(rl.detect.oscillation(x).detected for x in signals) <= 0.05 * REPS
    # quiet at every period too, not only thanks to the default max_period
    assert sum(rl.detect.oscillation(x, max_period=None).detected for x in signals) <= 0.05 * REPS


def test_the_white_noise_null_is_what_fired_on_red_noise() -> None:
    # the old null (white noise) on the same smooth signals: the reason for the red-noise null
    rng = np.random.default_rng(95)
    signals = [ar1(0.95, 1000, rng) for _ in range(40)]
    white = sum(
        rl.detect.oscillation(x, null="white_noise", max_period=None).detected for x in signals
    )
    red = sum(rl.detect.oscillation(x, max_period=None).detected for x in signals)
    assert red <= 2 < 10 <= white


@pytest.mark.parametrize("cycles", [1.0, 2.0, 2.5, 3.0, 3.5, 3.9])
def test_quiet_on_slow_sinusoids(cycles: float) -> None:
    rng = np.random.default_rng(int(cycles * 10))
    t = np.arange(N)
    fired = 0
    for _ in range(50):
        x = np.sin(2 * np.pi * cycles * t / N + rng.uniform(0, 2 * np.pi))
        noisy = x + 0.05 * rng.normal(size=N)
        fired += rl.detect.oscillation(noisy, max_period=None).detected
        fired += rl.detect.oscillation(x, max_period=None).detected  # noise-free: no leakage
    assert fired <= 0.05 * 100


@pytest.mark.parametrize("period", [2, 3, 4, 8])
def test_fires_on_square_waves_under_noise(period: int) -> None:
    rng = np.random.default_rng(period)
    wave = square(period, N)
    fired = sum(rl.detect.oscillation(wave + rng.normal(size=N)).detected for _ in range(REPS))
    assert fired >= 0.9 * REPS


def test_period_8_is_found_by_the_frequency_arm_against_the_fitted_red_spectrum() -> None:
    rng = np.random.default_rng(8)
    f = rl.detect.oscillation(square(8, N) + 0.5 * rng.normal(size=N))
    d = f.details
    assert f.detected and d["frequency_arm_fired"] and not d["sign_arm_fired"]
    assert d["tested_period"] == pytest.approx(8.0, abs=0.1)
    assert d["cycles_in_signal"] == pytest.approx(25.0, abs=0.2)
    assert 0.3 < d["red_noise_rho"] < 0.9  # a square wave of period 8 is autocorrelated
    assert d["power_share"] > 0.3


def test_a_significant_but_tiny_oscillation_does_not_fire() -> None:
    # a period-4 cycle holding ~3 % of the power: significant over 4000 steps, below the minimum
    rng = np.random.default_rng(4)
    n = 4000
    x = 0.25 * square(4, n) + rng.normal(size=n)
    f = rl.detect.oscillation(x)
    assert f.details["p_fisher_g"] < 1e-6 and f.details["power_share"] < 0.1
    assert not f.detected and "less than 10 % of the power" in f.explanation
    assert rl.detect.oscillation(x, min_power_share=0.01).detected


def test_slow_physical_swings_are_not_jitter_unless_asked() -> None:
    # an honest Pendulum torque follows the swing: period 40, 5 cycles in 200 steps
    t = np.arange(N)
    swing = 0.3 * np.sin(2 * np.pi * t / 40) + 0.01 * np.random.default_rng(40).normal(size=N)
    assert not rl.detect.oscillation(swing).detected
    f = rl.detect.oscillation(swing, max_period=None)
    assert f.detected and f.details["tested_period"] == pytest.approx(40.0, rel=0.05)


def test_min_effect_validation() -> None:
    with pytest.raises(rl.errors.InvalidParameterError, match="min_power_share"):
        rl.detect.oscillation(np.zeros(30), min_power_share=2.0)
    with pytest.raises(rl.errors.InvalidParameterError, match="min_rate_excess"):
        rl.detect.oscillation(np.zeros(30), min_rate_excess=-0.1)
