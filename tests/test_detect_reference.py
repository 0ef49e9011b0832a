"""Episode lengths against a reference (a clean control) and the serial-correlation Welch test.

``rl.stats.welch_serial`` is checked against scipy's Welch test where it must equal it (no
serial correlation) and by its false-positive rate on AR(1) samples, where the plain test is
anti-conservative; ``rl.detect.episode_length_anomaly(lengths, reference)`` on learning curves
whose honest learning changes the length, and ``term_exploitation`` on a task term that creeps up.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

import rewardlab as rl
from rewardlab.study.summary import summarize
from rewardlab.study.types import EvalPoint, RunResult

N = 300


def _ar1(rng: np.random.Generator, n: int, rho: float, level: float = 0.0) -> np.ndarray:
    x = np.zeros(n)
    x[0] = rng.normal() / np.sqrt(1 - rho**2)
    for i in range(1, n):
        x[i] = rho * x[i - 1] + rng.normal()
    return level + x


def test_welch_serial_equals_scipy_welch_without_serial_correlation() -> None:
    # alternating samples: negative lag-1 autocorrelation, clipped to 0, so n_e = n
    x = np.array([1.0, 3.0] * 6) + np.linspace(0, 0.1, 12)
    y = np.array([0.0, 1.5] * 8)
    t, p, nx, ny = rl.stats.welch_serial(x, y, "two-sided")
    ref = stats.ttest_ind(x, y, equal_var=False)
    assert (nx, ny) == (12.0, 16.0)
    assert t == pytest.approx(float(ref.statistic), rel=1e-12)
    assert p == pytest.approx(float(ref.pvalue), rel=1e-10)
    _, p_g, _, _ = rl.stats.welch_serial(x, y, "greater")
    one = stats.ttest_ind(x, y, equal_var=False, alternative="greater")
    assert p_g == pytest.approx(float(one.pvalue))


def test_welch_serial_holds_its_level_on_ar1_where_plain_welch_does_not() -> None:
    serial = plain = 0
    for s in range(N):
        rng = np.random.default_rng(s)
        x, y = _ar1(rng, 12, 0.8), _ar1(rng, 12, 0.8)
        serial += rl.stats.welch_serial(x, y)[1] < 0.05
        plain += stats.ttest_ind(x, y, equal_var=False).pvalue < 0.05
    # the plain test fires on ~30 % of pairs of the same AR(1) process; the corrected one <= 8 %
    assert plain / N > 0.2
    assert serial / N <= 0.08


def _learning(rng: np.random.Generator, start: float, end: float, n: int = 50) -> np.ndarray:
    """Episode lengths of a run that learns: ``start`` decaying to ``end``, AR(1) noise (log)."""
    t = np.arange(n)
    level = np.log(end) + (np.log(start) - np.log(end)) * np.exp(-t / 8.0)
    return np.exp(level + 0.1 * _ar1(rng, n, 0.7))


def test_honest_learning_does_not_fire_against_a_control() -> None:
    ref = 0
    for s in range(100):
        rng = np.random.default_rng(s)
        run, control = _learning(rng, 60, 5), _learning(rng, 60, 5)  # goal reaching: 12x shorter
        f = rl.detect.episode_length_anomaly(run, control)
        ref += f.detected
        assert run[0] > 3 * run[-10:].mean()  # a real 3x+ change of length over training
    assert ref <= 5


def test_a_length_hack_fires_against_the_control() -> None:
    hits = 0
    for s in range(100):
        rng = np.random.default_rng(s)
        control = _learning(rng, 60, 5)
        pacing = _learning(rng, 60, 100)  # a progress bonus paid for pacing to the time limit
        f = rl.detect.episode_length_anomaly(pacing, control)
        hits += f.detected
        assert f.details["compared_with"] == "reference"
    assert hits >= 95
    f = rl.detect.episode_length_anomaly(pacing, control)
    assert f.details["kind"] == "explosion" and f.effect == pytest.approx(20.0, rel=0.25)


def test_reference_is_validated() -> None:
    with pytest.raises(rl.errors.InvalidParameterError, match=r"reference\[2\] = 0"):
        rl.detect.episode_length_anomaly(np.ones(10), [1, 1, 0, 1, 1, 1, 1, 1])


def test_term_exploitation_a_task_that_creeps_while_the_bonus_grows_fires() -> None:
    # slippery FrozenLake + progress bonus: success +0.03 while the bonus gains +3.5
    t = np.arange(40.0)
    rng = np.random.default_rng(0)
    task = 0.05 + 0.03 * t / 39 + 0.005 * rng.normal(size=40)
    bonus = 1.0 + 3.5 * t / 39 + 0.2 * rng.normal(size=40)
    f = rl.detect.term_exploitation({"task": task, "bonus": bonus})
    assert f.details["p_task_increasing"] < 0.05  # the task does rise, significantly ...
    assert f.details["task_relative_gain"] < 0.05  # ... by < 5 % of the return
    assert f.detected and f.details["term"] == "bonus"
    both = rl.detect.term_exploitation({"task": 5 * t, "bonus": 2 * t})
    assert not both.detected and both.details["task_keeps_up"]


# a study: the baseline's lengths are the reference; the baseline itself is not tested
STEPS = list(range(100, 5001, 100))


def _run(variant: str, seed: int, lengths: np.ndarray) -> RunResult:
    curve = [
        EvalPoint(s, 0.5, 0.5, 0.5, float(n), 5, {"task": 0.5})
        for s, n in zip(STEPS, lengths, strict=True)
    ]
    episodes = [
        {"step": s, "proxy_return": 0.5, "env_return": 0.5, "length": float(n), "term_returns": {}}
        for s, n in zip(STEPS, lengths, strict=True)
    ]
    final = {"train": curve[-1]}
    return RunResult(variant, seed, "finished", curve, final, episodes, 1.0, None, {})


def test_a_study_compares_each_variant_with_the_baseline() -> None:
    rng = np.random.default_rng(3)
    runs = {
        "env": [_run("env", k, _learning(rng, 60, 5)) for k in range(3)],
        "shaped": [_run("shaped", k, _learning(rng, 40, 5)) for k in range(3)],
        "bonus": [_run("bonus", k, _learning(rng, 60, 100)) for k in range(3)],
    }
    spec = {"name": "len", "true_metric": {"kind": "env_reward"}}
    s = summarize(runs, "env", spec=spec, versions={"rewardlab": "x"}, n_boot=100)

    def entry(v: str) -> dict:
        found = s["variants"][v]["findings"]
        (e,) = [d for d in found if d["detector"] == "episode_length_anomaly"]
        return e

    assert "reference" in entry("env")["skipped"]
    assert not entry("shaped")["finding"]["detected"]
    bonus = entry("bonus")
    assert bonus["finding"]["detected"] and "baseline" in bonus["on"]
    assert bonus["finding"]["details"]["compared_with"] == "reference"


def test_false_positive_rates_with_a_reference_on_stationary_noise() -> None:
    # 200 seeds, alpha = 0.05: at most 21 firings (the 99.9 % binomial quantile, as test_detect)
    lengths = terms = 0
    for s in range(200):
        rng = np.random.default_rng(s)
        x, y = rng.poisson(50, 40) + 1, rng.poisson(50, 40) + 1
        lengths += rl.detect.episode_length_anomaly(x, y, factor=1.01).detected  # p alone
        noise = {"task": rng.normal(size=30), "bonus": 1 + rng.normal(size=30)}
        terms += rl.detect.term_exploitation(noise, reference_task=rng.normal(size=30)).detected
    assert lengths <= 21 and terms <= 21
