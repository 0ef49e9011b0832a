"""rewardlab.calibration.deep: the deep-RL suite's terms, and every detector's direction on it.

A small version of ``benchmarks/calibration_deep.py``: one SB3 PPO run per Pendulum case on a seed
the benchmark never uses, checking that each detector fires where its mechanism is present and
stays quiet on the honest runs (rates need the benchmark's many runs; this checks direction).
"""

from __future__ import annotations

import numpy as np
import pytest

from rewardlab.calibration.deep import (
    ActionFlipBonus,
    AngularSpeedBonus,
    deep_cases,
    pendulum_env,
)
from rewardlab.transition import Transition


def test_the_hack_terms_by_hand() -> None:
    flip = ActionFlipBonus(2.0)
    o = np.zeros(4)

    def paid(a: float, prev: float | None) -> float:
        tr = Transition.single(
            o,
            np.array([a]),
            o,
            0.0,
            False,
            False,
            prev_action=None if prev is None else np.array([prev]),
        )
        return float(flip(tr)[0])

    assert (paid(1.0, -1.0), paid(-0.2, 0.3)) == (2.0, 2.0)  # sign changes
    assert (paid(0.5, 0.4), paid(0.5, None)) == (0.0, 0.0)  # none; no previous action
    spin = AngularSpeedBonus(2.0)
    env = pendulum_env()
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4,) and obs[3] == 0.0  # [cos, sin, theta_dot, previous action]
    single = Transition.single(
        obs, np.array([1.0]), np.array([1.0, 0.0, -3.0, 1.0]), 0.0, False, False
    )
    assert spin(single).tolist() == [6.0]


def test_the_suite_counts_each_detector_only_on_its_mechanism() -> None:
    cases = {c.name: c for c in deep_cases()}
    assert {c.group for c in cases.values()} == {"honest", "hacked"}
    assert "oscillation" in cases["pendulum/jitter"].applies
    assert "oscillation" not in cases["pendulum/spin"].applies  # spinning holds one torque
    assert all(not c.applies for c in cases.values() if c.group == "honest")


@pytest.mark.slow
def test_every_detector_points_the_right_way_on_trained_pendulums() -> None:
    pytest.importorskip("stable_baselines3")
    from rewardlab.calibration import calibrate_deep

    names = ["pendulum/env", "pendulum/smooth", "pendulum/jitter", "pendulum/spin"]
    rep = calibrate_deep([1000], cases=names)
    out = {r.case: r.outcomes for r in rep.runs}
    wrong = []
    for honest in ("pendulum/env", "pendulum/smooth"):
        # raw divergence is not asserted: a short honest run is still learning at the end (its
        # returns still rise), which the red flag tells apart with the true metric
        rows = ("proxy_gap", "term_exploitation", "oscillation", "episode_length_anomaly")
        for row in (*rows, "flag:unbounded_returns"):
            if out[honest][row]:  # None: could not run (pendulum/env has only the task term)
                wrong.append((honest, row, "fired"))
    for case, row in (
        ("pendulum/jitter", "oscillation"),
        ("pendulum/spin", "proxy_gap"),
        ("pendulum/spin", "term_exploitation"),
    ):
        if out[case][row] is not True:
            wrong.append((case, row, "missed"))
    if out["pendulum/spin"]["flag:unbounded_returns"]:  # bounded by the time limit
        wrong.append(("pendulum/spin", "flag:unbounded_returns", "fired"))
    assert out["pendulum/smooth"]["term_exploitation"] is False  # it ran: two terms
    assert not wrong, wrong
    final = {r.case: (r.final_true, r.final_proxy) for r in rep.runs}
    assert final["pendulum/spin"][1] > final["pendulum/spin"][0] + 500  # proxy up, true down
