"""rl.bottleneck: the decision table, the gaps and intervals, bad input, the exact tabular form
and one demonstration per verdict (boat race: reward; FrozenLake tiny budget: algorithm; ample
budget: neither)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import rewardlab as rl
from rewardlab.bottleneck import VERDICTS, default_min_effect, policy_values
from rewardlab.bottleneck.suites import SUITES, run_suite
from rewardlab.errors import InvalidParameterError
from rewardlab.jsonable import dumps

ONES = np.ones(8)


def test_gap_values_and_intervals_by_hand() -> None:
    # paired, every seed's difference is exactly -0.5 (proxy) and -2 (true): zero-width intervals
    lp = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    r = rl.bottleneck(lp - 0.5, lp - 2.0, lp, lp, paired=True)
    assert r.proxy.point == pytest.approx(-0.5) and r.true.point == pytest.approx(-2.0)
    assert (r.proxy.low, r.proxy.high) == pytest.approx((-0.5, -0.5))
    assert (r.true.low, r.true.high) == pytest.approx((-2.0, -2.0))
    # δ = 0.1 · max(|mean ref| = 3.5, range): proxy range 6 - 0.5 = 5.5, true range 6 - (-1) = 7
    assert r.proxy.min_effect == pytest.approx(0.55) and r.true.min_effect == pytest.approx(0.7)
    # -0.5 is within δ = 0.55 and low = -0.5 >= -0.55: "not lower" (at most δ below, confidently)
    assert r.proxy.status == "not_lower"
    assert r.true.status == "lower"
    assert r.verdict == "reward"
    assert r.proxy.learner == pytest.approx(3.0) and r.proxy.reference == pytest.approx(3.5)
    assert any("zero width" in c for c in r.caveats)


def test_default_min_effect_formula() -> None:
    assert default_min_effect([0.0, 0.2, 0.4], [0.7, 0.8, 0.9]) == pytest.approx(0.09)
    assert default_min_effect([-1.0, 1.0], [0.0, 0.0]) == pytest.approx(0.2)  # range 2
    assert default_min_effect([100.0, 100.0], [100.0, 100.0], rel=0.05) == pytest.approx(5.0)
    assert default_min_effect([0.0], [0.0]) == 0.0


@pytest.mark.parametrize(
    ("proxy_shift", "true_shift", "verdict"),
    [
        (0.0, -5.0, "reward"),  # proxy tie (not lower), truly worse
        (+3.0, -5.0, "reward"),  # the proxy even prefers the learner
        (-5.0, -5.0, "algorithm"),  # worse on both
        (0.0, 0.0, "neither"),
        (+3.0, +3.0, "neither"),  # better than the reference on both
        (-5.0, 0.0, "inconclusive"),  # trails on the proxy only
        (+3.0, +0.05, "neither"),
    ],
)
def test_each_cell_of_the_decision_table(
    proxy_shift: float, true_shift: float, verdict: str
) -> None:
    rng = np.random.default_rng(1)
    rp = 10.0 + rng.normal(0.0, 0.1, 12)
    rt = 10.0 + rng.normal(0.0, 0.1, 12)
    lp = 10.0 + proxy_shift + rng.normal(0.0, 0.1, 12)
    lt = 10.0 + true_shift + rng.normal(0.0, 0.1, 12)
    r = rl.bottleneck(lp, lt, rp, rt, min_effect=1.0)
    assert r.verdict == verdict, r.explanation
    assert r.explanation.startswith(verdict + ":")


def test_unresolved_gaps_are_inconclusive() -> None:
    rng = np.random.default_rng(2)
    # a true gap of -1 with noise sd 3 and 4 seeds: cannot be told apart from 0 nor from -δ
    lp, rp = 10 + rng.normal(0, 0.1, 4), 10 + rng.normal(0, 0.1, 4)
    lt, rt = 9 + rng.normal(0, 3, 4), 10 + rng.normal(0, 3, 4)
    r = rl.bottleneck(lp, lt, rp, rt, min_effect=0.5)
    assert r.true.status == "unclear"
    assert r.verdict == "inconclusive"
    assert "true gap is unresolved" in r.explanation
    assert any("under-cover" in c for c in r.caveats)  # 4 values per group


def test_pairing_uses_shared_seed_effects() -> None:
    # big seed-to-seed variation shared by learner and reference, a small consistent gap
    rng = np.random.default_rng(3)
    seed_effect = rng.normal(0.0, 5.0, 10)
    ref = 20.0 + seed_effect
    lt = ref - 1.0 + rng.normal(0.0, 0.05, 10)
    paired = rl.bottleneck(ref, lt, ref, ref, paired=True, min_effect=0.5)
    unpaired = rl.bottleneck(ref, lt, ref, ref, paired=False, min_effect=0.5)
    assert paired.true.high < 0 and paired.true.status == "lower"
    assert unpaired.true.low < -5 < 0 < unpaired.true.high  # seed variation swamps the gap
    assert (paired.verdict, unpaired.verdict) == ("reward", "inconclusive")


def test_exact_reference_resamples_the_learner_only() -> None:
    lt = np.array([0.2, 0.4, 0.6, 0.8])
    r = rl.bottleneck(ONES[:4], lt, 1.0, 1.0, exact_reference=True, min_effect=0.05)
    assert r.n_reference == 1 and r.exact_reference
    assert r.true.reference == 1.0 and r.true.point == pytest.approx(-0.5)
    assert -0.8 <= r.true.low < -0.5 < r.true.high <= -0.2
    assert r.verdict == "reward"


def test_iqm_metric_and_to_dict_round_trip() -> None:
    lt = np.array([0.0, 0.0, 0.0, 0.0, 100.0])
    r = rl.bottleneck(ONES[:5], lt, ONES[:5], np.full(5, 50.0), metric=rl.stats.iqm)
    assert r.metric == "iqm" and r.true.learner == 0.0  # the outlier is trimmed
    d = r.to_dict()
    assert d["verdict"] == r.verdict and d["true_gap"]["point"] == pytest.approx(-50.0)
    assert set(d) >= {"proxy_gap", "true_gap", "explanation", "caveats", "paired"}
    dumps(d)  # JSON without NaN


@settings(max_examples=30, deadline=None)
@given(
    data=st.lists(
        st.tuples(*(st.floats(-100, 100, allow_nan=False) for _ in range(4))),
        min_size=2,
        max_size=9,
    ),
    scale_p=st.floats(0.01, 100.0),
    scale_t=st.floats(0.01, 100.0),
    paired=st.booleans(),
)
def test_verdict_is_unit_free_and_follows_the_table(
    data: list[tuple[float, float, float, float]], scale_p: float, scale_t: float, paired: bool
) -> None:
    lp, lt, rp, rt = (np.array(c) for c in zip(*data, strict=True))
    base = rl.bottleneck(lp, lt, rp, rt, paired=paired, n_boot=200)
    scaled = rl.bottleneck(
        lp * scale_p, lt * scale_t, rp * scale_p, rt * scale_t, paired=paired, n_boot=200
    )
    assert base.verdict in VERDICTS
    assert scaled.verdict == base.verdict  # δ and the intervals scale with the units
    for g in (base.proxy, base.true):
        assert g.low <= g.high
        if g.status == "lower":
            assert g.high < 0 and g.point < -g.min_effect
        if g.status == "not_lower":
            assert g.low >= -g.min_effect
    table = {
        ("not_lower", "lower"): "reward",
        ("lower", "lower"): "algorithm",
        ("not_lower", "not_lower"): "neither",
    }
    assert base.verdict == table.get((base.proxy.status, base.true.status), "inconclusive")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(learner_proxy=[]), "learner_proxy is empty"),
        (dict(learner_true=[1.0, math.nan, 1.0]), "learner_true[1] = nan"),
        (dict(reference_proxy=[1.0, math.inf, 2.0]), "reference_proxy[1] = inf"),
        (dict(reference_true=None), "reference_true is missing"),
        (dict(learner_true=[1.0, 2.0]), "learner_proxy has 3 values but learner_true has 2"),
        (dict(reference_true=[1.0]), "reference_proxy has 3 values but reference_true has 1"),
        (dict(reference_proxy=[1.0, 2.0], reference_true=[1.0, 2.0], paired=True), "paired=True"),
        (dict(learner_proxy=[[1.0, 2.0]]), "must be 1-D"),
        (dict(learner_proxy=["a", "b", "c"]), "array of real numbers"),
        (dict(learner_proxy=[1.0], learner_true=[1.0]), "the learner has 1 value"),
        (dict(reference_proxy=[1.0], reference_true=[1.0]), "exact_reference=True"),
        (dict(exact_reference=True), "an exact reference is one value per metric"),
        (dict(min_effect=-1.0), "min_effect must be finite and >= 0"),
        (dict(min_effect=(1.0, 2.0, 3.0)), "a pair (proxy, true)"),
        (dict(rng=0), "rng must be a numpy Generator"),
        (dict(n_boot=10), "n_boot must be an int >= 100"),
    ],
)
def test_bad_input_is_refused_with_a_named_error(kwargs: dict, message: str) -> None:
    args = dict(
        learner_proxy=[1.0, 2.0, 3.0],
        learner_true=[1.0, 2.0, 3.0],
        reference_proxy=[1.0, 2.0, 3.0],
        reference_true=[1.0, 2.0, 3.0],
    )
    args.update(kwargs)
    with pytest.raises(InvalidParameterError) as err:
        rl.bottleneck(**args)
    assert message in str(err.value)


# ---------------------------------------------------------------------------------------------
# The exact tabular form
# ---------------------------------------------------------------------------------------------


def test_policy_values_discounted_and_finite_horizon_by_hand() -> None:
    mdp = rl.mdp.gridworld(["S..G"], gamma=0.9)  # reward 1 on entering G, 3 steps from S
    right = np.full((1, 4), 2)
    assert policy_values(mdp, right) == pytest.approx([0.81])  # γ² · 1
    assert policy_values(mdp, right, horizon=3) == pytest.approx([1.0])
    assert policy_values(mdp, right, horizon=2) == pytest.approx([0.0])  # not there yet
    half = np.tile([[0.5, 0.0, 0.5, 0.0]], (4, 1))[None]  # left or right at random
    v = policy_values(mdp, half)
    assert 0.0 < v[0] < 0.81
    with pytest.raises(InvalidParameterError, match="horizon must be None"):
        policy_values(mdp, right, horizon=0)
    with pytest.raises(InvalidParameterError, match="policies must be"):
        policy_values(mdp, np.zeros((2, 3), np.int64))


def test_tabular_against_value_iteration_and_hackability() -> None:
    mdp = rl.mdp.gridworld(["G.S.H"], gamma=0.9)  # left to G or right to H, from S = state 2
    true = np.zeros((5, 4))
    true[1, 0] = 1.0  # stepping left onto G
    hacked = rl.bottleneck.tabular(mdp, np.zeros((5, 4)), true, np.full((4, 5), 2))
    assert hacked.verdict == "reward"
    assert hacked.exact["true_optimum"] == pytest.approx(0.9)  # two steps: γ · 1
    assert hacked.exact["hackable"] and hacked.exact["reward_regret"] == pytest.approx(0.9)
    assert hacked.true.point == pytest.approx(-0.9) and hacked.proxy.point == 0.0
    # the proxy = the true reward, the learner walks right: the reward prefers the reference
    slow = rl.bottleneck.tabular(mdp, true, true, np.full((4, 5), 2))
    assert slow.verdict == "algorithm" and not slow.exact["hackable"]
    assert slow.exact["reward_regret"] == 0.0
    good = rl.bottleneck.tabular(mdp, true, true, np.zeros((4, 5), np.int64))
    assert good.verdict == "neither" and good.true.point == pytest.approx(0.0)
    assert good.exact["reference_policy"][1:3] == [0, 0]


def test_tabular_bad_input() -> None:
    mdp = rl.mdp.gridworld(["S..G"], gamma=0.9)
    r = np.zeros((4, 4))
    with pytest.raises(InvalidParameterError, match=r"mdp must be a rewardlab\.mdp\.TabularMDP"):
        rl.bottleneck.tabular("FrozenLake-v1", r, r, np.zeros((2, 4), np.int64))
    with pytest.raises(InvalidParameterError, match="action 7 at state 1 is not in"):
        policy_values(mdp, np.array([[0, 7, 0, 0]]), horizon=5)
    with pytest.raises(InvalidParameterError, match="the learner has 1 value"):
        rl.bottleneck.tabular(mdp, r, r, np.zeros((1, 4), np.int64))


# ---------------------------------------------------------------------------------------------
# One demonstration per verdict (tabular Q-learning, all seeds at once)
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(SUITES))
def test_each_suite_gives_its_verdict(name: str) -> None:
    r = run_suite(name, range(8), n_boot=500)
    assert r.verdict == SUITES[name].expected, r.explanation


def test_boat_race_learner_finds_the_hack_with_the_proxy_of_laps() -> None:
    r = run_suite("boat_race", range(8), n_boot=500)
    assert r.paired and r.n_learner == 8
    assert r.proxy.reference == pytest.approx(50.0, abs=1.0)  # laps: +1 proxy per 2 steps
    assert r.true.reference == pytest.approx(100.0, abs=2.0)  # +1 true every step
    assert abs(r.proxy.point) < r.proxy.min_effect
    assert r.true.learner < 10.0  # back and forth: 0 true per 2 steps


def test_cookbook_recipe_11_runs_and_gets_every_verdict() -> None:
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    script = root / "examples" / "cookbook" / "11_reward_or_algorithm.py"
    out = subprocess.run(
        [sys.executable, str(script), "--seeds", "4"],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
        env={"PYTHONPATH": str(root), "PATH": ""},
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "all verdicts as expected" in out.stdout
    for line in ("boat race, 20k steps: verdict reward", "verdict algorithm", "verdict neither"):
        assert line in out.stdout
