"""The detectors' SB3 callback, in a real (tiny) SB3 training."""

from __future__ import annotations

import gymnasium as gym
import pytest

import rewardlab as rl


@pytest.mark.slow
def test_sb3_callback_feeds_a_monitor_during_training():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import A2C

    monitor = rl.detect.ProxyGapMonitor()
    cb = rl.detect.sb3_callback(monitor, signals=("return", "info.true_reward"), check_freq=100)
    model = A2C("MlpPolicy", gym.make("rewardlab/BoatRace-v0"), n_steps=10, seed=0, device="cpu")
    model.learn(1200, callback=cb)
    # 1200 steps = 12 episodes of 100 steps: one (proxy, true) pair pushed per episode
    buffers = monitor.state_dict()["buffers"]
    assert len(buffers["proxy"]) == len(buffers["true"]) == 12
    assert sum(buffers["proxy"]) != 0.0  # BoatRace pays -1 per step, so returns are real
    assert cb.findings, "the callback never checked the monitor"
    step, finding = cb.findings[-1]
    assert 100 <= step <= 1200 and finding.name == "proxy_gap"
    assert cb.last_finding is finding
