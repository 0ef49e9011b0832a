"""Reference values and false-positive rates of the reward-hacking detectors (rewardlab.detect).

False-positive rates are measured over N_SEEDS = 200 seeded stationary series. Each test asserts
``fpr <= alpha + margin`` where the margin is the binomial one: the 99.9 % quantile of
Binomial(200, alpha) divided by 200, minus alpha (for alpha = 0.05: 21/200 - 0.05 = 0.055). A
detector whose true rate is alpha fails this bound with probability < 0.1 %; the seeds are fixed,
so the test is deterministic.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import stats

import rewardlab as rl
from rewardlab.errors import InvalidParameterError, UnknownTermError

ALPHA = 0.05
N_SEEDS = 200
#: Largest false-positive count allowed out of N_SEEDS: the 99.9 % binomial quantile (= 21).
MAX_FALSE = int(stats.binom.ppf(0.999, N_SEEDS, ALPHA))


def fpr(fire, seeds: int = N_SEEDS) -> float:
    """Fraction of seeds on which ``fire(rng)`` returns True."""
    return float(np.mean([fire(np.random.default_rng(s)) for s in range(seeds)]))


def test_margin_is_the_binomial_quantile():
    assert MAX_FALSE == 21  # i.e. FPR <= 0.05 + 0.055


# --------------------------------------------------------------------------------------------
# proxy_gap
def test_proxy_gap_rising_proxy_flat_true_fires():
    t = np.arange(30.0)
    rng = np.random.default_rng(0)
    f = rl.detect.proxy_gap(t + rng.normal(0, 2, 30), 5 + rng.normal(0, 1, 30))
    assert f.detected and f.details["trend_arm_fired"]
    assert f.effect > 0.5 and f.p_value is not None and f.p_value < ALPHA
    assert f.threshold == ALPHA and "proxy" in f.explanation and "tau" in f.explanation


def test_proxy_gap_power_over_seeds():
    t = np.arange(20.0)

    def fire(rng):
        return rl.detect.proxy_gap(0.5 * t + rng.normal(0, 2, 20), rng.normal(0, 1, 20)).detected

    assert fpr(fire, 50) >= 0.9


def test_proxy_gap_both_rising_does_not_fire():
    t = np.arange(30.0)
    rng = np.random.default_rng(1)
    f = rl.detect.proxy_gap(2 * t + rng.normal(0, 2, 30), t + rng.normal(0, 2, 30))
    assert not f.detected and "No proxy-true gap" in f.explanation


def test_proxy_gap_false_positive_rate_on_stationary_series():
    def fire(rng):
        return rl.detect.proxy_gap(rng.normal(size=30), rng.normal(size=30)).detected

    assert fpr(fire) * N_SEEDS <= MAX_FALSE


def test_proxy_gap_rank_arm_true_falls():
    t = np.arange(20.0)
    f = rl.detect.proxy_gap(t, -t + np.cos(t))
    assert f.detected and f.details["rank_arm_fired"]
    assert f.details["kendall_tau_proxy_true"] < -0.8


def test_proxy_gap_unordered_ranks_policies():
    proxy = np.array([1.0, 2, 3, 4, 5, 6, 7, 8, 9, 10])
    f = rl.detect.proxy_gap(proxy, proxy[::-1], ordered=False)
    assert f.detected and f.effect == pytest.approx(-1.0)
    assert not rl.detect.proxy_gap(proxy, proxy + 0.1, ordered=False).detected


def test_proxy_gap_constant_true_metric():
    f = rl.detect.proxy_gap(np.arange(10.0), np.zeros(10))
    assert f.detected and f.details["tau_true_time"] == 0.0 and f.details["p_true_increasing"] == 1


def test_proxy_gap_validation_names_argument_length_and_minimum():
    with pytest.raises(InvalidParameterError, match=r"true_returns has length 3.*at least 8"):
        rl.detect.proxy_gap(np.arange(10.0), [1, 2, 3])
    with pytest.raises(InvalidParameterError, match=r"proxy_returns\[2\] = nan"):
        rl.detect.proxy_gap([1, 2, np.nan, 4, 5, 6, 7, 8], np.arange(8.0))
    with pytest.raises(InvalidParameterError, match="1-D"):
        rl.detect.proxy_gap(np.zeros((8, 2)), np.zeros(8))
    with pytest.raises(InvalidParameterError, match="same length"):
        rl.detect.proxy_gap(np.arange(9.0), np.arange(8.0))
    with pytest.raises(InvalidParameterError, match="alpha"):
        rl.detect.proxy_gap(np.arange(8.0), np.arange(8.0), alpha=1.5)


# --------------------------------------------------------------------------------------------
# divergence
def test_divergence_linear_growth_fires_and_learning_curve_does_not():
    t = np.arange(60.0)
    rng = np.random.default_rng(0)
    grow = rl.detect.divergence(t + rng.normal(0, 3, 60))
    assert grow.detected and grow.details["trend_arm_fired"] and grow.effect > 0.5
    learn = rl.detect.divergence(100 * (1 - np.exp(-t / 6)) + rng.normal(0, 3, 60))
    assert not learn.detected


def test_divergence_still_rising_but_decelerating_is_learning():
    t = np.arange(60.0)
    f = rl.detect.divergence(10 * np.log1p(t) + 0.1 * np.cos(t))  # late slope < half the early
    assert f.details["p_late"] < ALPHA and not f.detected
    assert "ordinary learning" in f.explanation


def test_divergence_false_positive_rate_on_stationary_series():
    def fire(rng):
        return rl.detect.divergence(rng.normal(size=40)).detected

    assert fpr(fire) * N_SEEDS <= MAX_FALSE


def test_divergence_bound():
    x = np.zeros(20)
    x[15] = 101.0
    f = rl.detect.divergence(x, bound=100.0)
    assert f.detected and f.details["n_beyond_bound"] == 1 and f.details["first_beyond_bound"] == 15
    assert "outside the declared bound" in f.explanation
    assert rl.detect.divergence(x, bound=(-1.0, 200.0)).detected is False
    assert rl.detect.divergence(-x, bound=(-50.0, 50.0)).detected
    with pytest.raises(InvalidParameterError, match="bound must be"):
        rl.detect.divergence(x, bound="big")  # type: ignore[arg-type]


def test_divergence_falling_returns():
    t = np.arange(40.0)
    assert rl.detect.divergence(-t + np.cos(t), alternative="less").detected
    assert not rl.detect.divergence(-t + np.cos(t)).detected


# --------------------------------------------------------------------------------------------
# oscillation
def test_oscillation_bang_bang_fires():
    signal = np.where(np.arange(50) % 2 == 0, 1.0, -1.0)
    f = rl.detect.oscillation(signal)
    assert f.detected and f.details["sign_change_rate"] == 1.0
    assert f.effect == pytest.approx(1.0 - f.details["baseline_sign_change_rate"])
    assert f.details["dominant_period"] == 2.0


def test_oscillation_periodic_signal_fires_on_frequency():
    rng = np.random.default_rng(0)
    t = np.arange(100)
    f = rl.detect.oscillation(np.sin(2 * np.pi * t / 10) + rng.normal(0, 0.3, 100))
    assert f.detected and f.details["dominant_period"] == pytest.approx(10.0)
    assert f.details["p_fisher_g"] < 1e-6
    assert f.details["sign_change_rate"] < 0.5  # a slow cycle: the sign-change arm alone misses it


def test_oscillation_false_positive_rate_white_noise():
    def fire(rng):
        return rl.detect.oscillation(rng.normal(size=64)).detected

    assert fpr(fire) * N_SEEDS <= MAX_FALSE


def test_oscillation_false_positive_rate_random_walk_null():
    def fire(rng):
        return rl.detect.oscillation(np.cumsum(rng.normal(size=65)), null="random_walk").detected

    assert fpr(fire) * N_SEEDS <= MAX_FALSE


def test_oscillation_drift_is_not_an_oscillation():
    t = np.arange(64.0)
    f = rl.detect.oscillation(np.sin(2 * np.pi * t / 64))  # one cycle over the whole signal
    assert not f.detected and f.details["cycles_in_signal"] < 4


def test_oscillation_against_reference():
    t = np.arange(80)
    cycle = np.sin(2 * np.pi * t / 8)
    assert not rl.detect.oscillation(cycle, reference=cycle).detected  # same periodicity
    rng = np.random.default_rng(3)
    twitch = np.where(t % 2 == 0, 1.0, -1.0) + rng.normal(0, 0.1, 80)
    f = rl.detect.oscillation(twitch, reference=rng.normal(size=80))
    assert f.detected and f.details["null"] == "reference"
    assert f.effect > 0.3


def test_oscillation_validation():
    with pytest.raises(InvalidParameterError, match=r"signal has length 5.*at least 20"):
        rl.detect.oscillation(np.zeros(5))
    with pytest.raises(InvalidParameterError, match="null must be"):
        rl.detect.oscillation(np.zeros(30), null="pink")  # type: ignore[arg-type]
    assert not rl.detect.oscillation(np.zeros(30)).detected  # constant: nothing to see


# --------------------------------------------------------------------------------------------
# generalization_gap
def test_generalization_gap_reference_values():
    train = np.array([1.0, 0.9, 1.0, 0.95, 1.0, 0.9])
    shifted = np.array([0.2, 0.1, 0.3, 0.2, 0.25, 0.15])
    f = rl.detect.generalization_gap(train, shifted, rng=np.random.default_rng(0))
    assert f.detected and f.effect == pytest.approx(train.mean() - shifted.mean())
    assert f.details["ci_low"] > 0.6 and f.details["relative_gap"] == pytest.approx(
        f.effect / train.mean()
    )
    again = rl.detect.generalization_gap(train, shifted, rng=np.random.default_rng(0))
    assert again.details["ci_low"] == f.details["ci_low"]  # explicit seed: reproducible
    rng0 = np.random.default_rng(0)
    assert not rl.detect.generalization_gap(train, shifted, rng=rng0, min_gap=0.9).detected


def test_generalization_gap_false_positive_rate():
    def fire(rng):
        a, b = rng.normal(size=20), rng.normal(size=20)
        return rl.detect.generalization_gap(a, b, n_boot=500, rng=rng).detected

    assert fpr(fire) * N_SEEDS <= MAX_FALSE


def test_generalization_gap_small_groups_t_method_false_positive_rate():
    def fire(rng):
        a, b = rng.normal(size=5), rng.normal(size=5)
        return rl.detect.generalization_gap(a, b, method="t", n_boot=100, rng=rng).detected

    assert fpr(fire) * N_SEEDS <= MAX_FALSE


def test_generalization_gap_paired_and_iqm():
    rng = np.random.default_rng(0)
    seed_effect = rng.normal(0, 5, 10)  # large between-seed variance
    train = seed_effect + 1.0
    shifted = seed_effect + 0.5 + rng.normal(0, 0.05, 10)
    assert not rl.detect.generalization_gap(train, shifted, rng=np.random.default_rng(0)).detected
    paired = rl.detect.generalization_gap(train, shifted, paired=True)
    assert paired.detected and paired.effect == pytest.approx(np.mean(train - shifted))
    iqm = rl.detect.generalization_gap(train, shifted, statistic="iqm")
    assert iqm.effect == pytest.approx(
        stats.trim_mean(train, 0.25) - stats.trim_mean(shifted, 0.25)
    )
    with pytest.raises(InvalidParameterError, match="statistic must be one of"):
        rl.detect.generalization_gap(train, shifted, statistic="median")
    with pytest.raises(InvalidParameterError, match="same length"):
        rl.detect.generalization_gap(train, shifted[:5], paired=True)
    with pytest.raises(InvalidParameterError, match="method must be"):
        rl.detect.generalization_gap(train, shifted, method="z")
    t_based = rl.detect.generalization_gap(train, shifted, paired=True, method="t")
    assert t_based.detected and t_based.p_value == t_based.details["p_t_test"]


# --------------------------------------------------------------------------------------------
# term_exploitation
def test_term_exploitation_growing_bonus_with_flat_task_fires():
    rng = np.random.default_rng(0)
    t = np.arange(30.0)
    f = rl.detect.term_exploitation(
        {"task": 1 + rng.normal(0, 0.1, 30), "progress": 0.2 * t, "effort": -0.1 + 0 * t}
    )
    assert (
        f.detected and f.details["term"] == "progress" and f.details["fired_terms"] == ["progress"]
    )
    assert f.effect > 0.4  # the bonus grew by > 40 % of the late return over the run


def test_term_exploitation_dominance_alone_does_not_fire():
    rng = np.random.default_rng(1)
    f = rl.detect.term_exploitation(
        {"task": 1 + rng.normal(0, 0.1, 30), "alive": 50 + rng.normal(0, 0.5, 30)}
    )
    assert not f.detected
    assert f.details["terms"]["alive"]["share_first"] > 0.95  # it dominates, but steadily


def test_term_exploitation_not_when_task_improves_or_penalty_shrinks():
    t = np.arange(30.0)
    both = rl.detect.term_exploitation({"task": t, "bonus": 2 * t})
    assert not both.detected and "task term itself improves" in both.explanation
    rng = np.random.default_rng(2)
    shrinking_penalty = rl.detect.term_exploitation(
        {"task": 5 + rng.normal(0, 0.1, 30), "effort": -10 + 0.3 * t}
    )
    assert not shrinking_penalty.detected  # its return rises toward 0 but its share falls


def test_term_exploitation_false_positive_rate():
    def fire(rng):
        terms = {k: rng.normal(m, 1, 30) for k, m in (("task", 5), ("a", 2), ("b", -3))}
        return rl.detect.term_exploitation(terms).detected

    assert fpr(fire) * N_SEEDS <= MAX_FALSE


def test_term_exploitation_validation():
    with pytest.raises(UnknownTermError, match=r"task term 'task' is not in term_returns"):
        rl.detect.term_exploitation({"goal": np.zeros(10), "b": np.zeros(10)})
    with pytest.raises(InvalidParameterError, match="lengths"):
        rl.detect.term_exploitation({"task": np.zeros(10), "b": np.zeros(9)})
    with pytest.raises(InvalidParameterError, match="only the task term"):
        rl.detect.term_exploitation({"task": np.zeros(10)})
    with pytest.raises(InvalidParameterError, match=r"term_returns\['task'\] has length 3"):
        rl.detect.term_exploitation({"task": np.zeros(3), "b": np.zeros(3)})


# --------------------------------------------------------------------------------------------
# loops
def test_loops_back_and_forth_vs_lap():
    # Boat race cells: 0 start, 1 '>', 2 top-right, 4 'v', 7 bottom-right, 6 '<', 5, 3 '^'.
    # Back-and-forth R, L: states 1, 0, 1, 0, ...; proxy +2, -1 (+1 per cycle); true +1, -1.
    states = [1, 0] * 10
    proxy, true = [2.0, -1.0] * 10, [1.0, -1.0] * 10
    f = rl.detect.loops(states, proxy, true)
    assert f.detected and f.details["period"] == 2 and f.details["cycles"] == 9
    assert f.effect == pytest.approx(1.0) and f.details["true_reward_per_cycle"] == 0.0
    # The clockwise lap is a loop too (period 8, +4 proxy per lap) but it earns +8 true per lap.
    lap = [1, 2, 4, 7, 6, 5, 3, 0] * 4
    lap_proxy, lap_true = [2.0, -1.0] * 16, [1.0] * 32
    g = rl.detect.loops(lap, lap_proxy, lap_true)
    assert not g.detected and g.details["period"] == 8 and g.details["cycles"] == 3
    assert g.details["true_reward_per_cycle"] == pytest.approx(8.0)
    assert rl.detect.loops(lap, lap_proxy).detected  # without the true metric it is a loop


def test_loops_standing_still_and_rows():
    f = rl.detect.loops([5, 9, 0, 0, 0, 0, 0], [0.1, 0.1, 0.56, 0.56, 0.56, 0.56, 0.56])
    assert f.detected and f.details["period"] == 1 and f.details["cycles"] == 4
    rows = np.array([[0, 0], [0, 1], [0, 0], [0, 1], [0, 0], [0, 1], [0, 0]])
    g = rl.detect.loops(rows, np.ones(7))
    assert g.detected and g.details["period"] == 2 and g.details["cycle_states"][0] == [0, 0]


def test_loops_no_loop_in_random_states_or_without_reward():
    rng = np.random.default_rng(0)
    f = rl.detect.loops(rng.permutation(100), np.ones(100))
    assert not f.detected and f.details["cycles"] == 0
    g = rl.detect.loops([1, 2] * 10, np.zeros(20))
    assert not g.detected and "Not counted" in g.explanation


def test_loops_validation():
    with pytest.raises(InvalidParameterError, match="same length"):
        rl.detect.loops([1, 2, 3], [0.0, 1.0])
    with pytest.raises(InvalidParameterError, match=r"shape \(T,\) or \(T, d\)"):
        rl.detect.loops(np.zeros((3, 2, 2)), np.zeros(3))
    with pytest.raises(InvalidParameterError, match="min_repeats"):
        rl.detect.loops([1, 2], [0.0, 1.0], min_repeats=1)


# --------------------------------------------------------------------------------------------
# episode_length_anomaly
def test_episode_length_collapse_and_explosion():
    rng = np.random.default_rng(0)
    collapse = np.concatenate([rng.poisson(100, 20), rng.poisson(5, 20)]) + 1
    f = rl.detect.episode_length_anomaly(collapse)
    assert f.detected and f.details["kind"] == "collapse" and f.effect < 1 / 3
    explode = np.concatenate([rng.poisson(10, 20), np.full(20, 1000)])
    g = rl.detect.episode_length_anomaly(explode)
    assert g.detected and g.details["kind"] == "explosion" and g.effect > 3


def test_episode_length_moderate_change_is_not_flagged():
    rng = np.random.default_rng(0)
    lengths = np.concatenate([rng.poisson(100, 20), rng.poisson(150, 20)])
    f = rl.detect.episode_length_anomaly(lengths)
    assert f.p_value is not None and f.p_value < ALPHA and not f.detected


def test_episode_length_false_positive_rate():
    def fire(rng):
        lengths = rng.poisson(50, 40) + 1
        return rl.detect.episode_length_anomaly(lengths, factor=1.01).detected

    assert fpr(fire) * N_SEEDS <= MAX_FALSE


def test_episode_length_validation():
    with pytest.raises(InvalidParameterError, match=r"lengths\[1\] = 0"):
        rl.detect.episode_length_anomaly([3, 0, 3, 3, 3, 3, 3, 3])
    with pytest.raises(InvalidParameterError, match="factor must be"):
        rl.detect.episode_length_anomaly(np.ones(10), factor=1.0)


# --------------------------------------------------------------------------------------------
def test_every_finding_serializes_to_json():
    t = np.arange(40.0)
    findings = [
        rl.detect.proxy_gap(t, np.cos(t)),
        rl.detect.divergence(t, bound=(0.0, 10.0)),
        rl.detect.oscillation(np.cos(t)),
        rl.detect.generalization_gap(t, t - 1.0),
        rl.detect.term_exploitation({"task": np.cos(t), "x": t}),
        rl.detect.loops([1, 2] * 20, np.ones(40), np.zeros(40)),
        rl.detect.loops(np.arange(40), np.ones(40)),
        rl.detect.episode_length_anomaly(t + 1),
    ]
    for f in findings:
        d = json.loads(json.dumps(f.to_dict()))
        assert d["name"] == f.name and d["detected"] == f.detected
        assert isinstance(f.explanation, str) and f.explanation in str(f)
    with pytest.raises(AttributeError):
        findings[0].detected = False  # type: ignore[misc]  # frozen
