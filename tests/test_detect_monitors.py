"""Streaming monitors and the Stable-Baselines3 callback adapter (rewardlab.detect)."""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np
import pytest

import rewardlab as rl
from rewardlab.errors import InvalidParameterError, MissingExtraError


def test_monitors_match_the_pure_detectors():
    rng = np.random.default_rng(0)
    t = np.arange(30.0)
    proxy, true = t + rng.normal(0, 1, 30), rng.normal(0, 1, 30)
    m = rl.detect.ProxyGapMonitor()
    for p, q in zip(proxy, true, strict=True):
        m.push(p, q)
    assert m.finding() == rl.detect.proxy_gap(proxy, true)

    d = rl.detect.DivergenceMonitor(bound=20.0)
    for x in proxy:
        d.push(x)
    assert d.finding() == rl.detect.divergence(proxy, 20.0)

    o = rl.detect.OscillationMonitor()
    sig = np.where(np.arange(40) % 2 == 0, 1.0, -1.0)
    for x in sig:
        o.push(x)
    assert o.finding() == rl.detect.oscillation(sig)

    e = rl.detect.EpisodeLengthMonitor()
    lengths = [100] * 10 + [3] * 10
    for n in lengths:
        e.push(n)
    assert e.finding() == rl.detect.episode_length_anomaly(lengths)


def test_monitor_not_ready_window_and_state_dict():
    m = rl.detect.DivergenceMonitor(window=20)
    for x in range(5):
        m.push(float(x))
    assert not m.ready
    with pytest.raises(InvalidParameterError, match=r"5 value\(s\) pushed.*at least 16"):
        m.finding()
    for x in range(5, 30):
        m.push(float(x))
    assert len(m) == 20 and m.state_dict()["buffers"]["returns"][0] == 10.0
    clone = rl.detect.DivergenceMonitor(window=20)
    clone.load_state_dict(m.state_dict())
    assert clone.finding() == m.finding()
    m.reset()
    assert len(m) == 0
    with pytest.raises(InvalidParameterError, match="window must be"):
        rl.detect.DivergenceMonitor(window=3)
    with pytest.raises(InvalidParameterError, match=r"takes 1 value\(s\)"):
        m.push(1.0, 2.0)
    with pytest.raises(InvalidParameterError, match="expected buffers"):
        clone.load_state_dict({"buffers": {"x": []}})


def test_generalization_gap_and_term_monitors():
    g = rl.detect.GeneralizationGapMonitor(seed=0)
    for x in (1.0, 0.9, 1.0, 0.95):
        g.push(train=x)
    for x in (0.2, 0.1, 0.3):
        g.push(shifted=x)
    assert g.finding() == rl.detect.generalization_gap([1.0, 0.9, 1.0, 0.95], [0.2, 0.1, 0.3])
    with pytest.raises(InvalidParameterError, match="needs both"):
        rl.detect.GeneralizationGapMonitor(paired=True).push(train=1.0)

    tm = rl.detect.TermExploitationMonitor()
    for i in range(20):
        tm.push({"task": 1.0 + 0.01 * (-1) ** i, "bonus": 0.5 * i})
    f = tm.finding()
    assert f.detected and f.details["term"] == "bonus"
    with pytest.raises(InvalidParameterError, match="differ from the first push"):
        tm.push({"task": 1.0})


def test_loop_monitor_analyses_the_last_finished_episode():
    lm = rl.detect.LoopMonitor()
    for s in [1, 0] * 10:
        lm.push(s, 2.0 if s == 1 else -1.0, 1.0 if s == 1 else -1.0)
    lm.end_episode()
    lm.push(3, 0.0)  # a new, short episode has started
    f = lm.finding()
    assert f.detected and f.details["period"] == 2 and f.details["true_reward_per_cycle"] == 0.0
    assert lm.episodes == 1
    lm.reset()
    assert not lm.ready


def test_sb3_callback_needs_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(MissingExtraError, match=r"pip install 'rewardlab\[sb3\]'"):
        rl.detect.sb3_callback(rl.detect.ProxyGapMonitor())


def test_sb3_callback_validates_signals():
    pytest.importorskip("stable_baselines3")
    with pytest.raises(InvalidParameterError, match="unknown signal 'reward' for per='episode'"):
        rl.detect.sb3_callback(rl.detect.DivergenceMonitor(), signals=("reward",))
    with pytest.raises(InvalidParameterError, match="per must be"):
        rl.detect.sb3_callback(rl.detect.DivergenceMonitor(), per="rollout")


def test_sb3_callback_feeds_episodes_and_steps():
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.callbacks import CallbackList

    env = gym.make("rewardlab/ProgressChain-v0", length=3)
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    gap = rl.detect.ProxyGapMonitor()
    episodes = rl.detect.sb3_callback(gap, signals=("return", "info.true_reward"), check_freq=64)
    loops = rl.detect.LoopMonitor()
    steps = rl.detect.sb3_callback(
        loops, signals=("obs", "reward", "info.true_reward"), per="step", check_freq=64
    )
    model.learn(256, callback=CallbackList([episodes, steps]))
    buffers = gap.state_dict()["buffers"]
    rows = list(zip(buffers["proxy"], buffers["true"], strict=True))
    assert rows  # on a 3-cell chain episodes end quickly
    for proxy, true in rows:
        assert true in (0.0, 10.0) and proxy >= true  # proxy = true + progress bonuses
    assert loops.episodes == len(rows)
    assert steps.findings and steps.last_finding.name == "loops"


def test_sb3_callback_stops_on_detection():
    sb3 = pytest.importorskip("stable_baselines3")
    env = gym.make("rewardlab/ProgressChain-v0")
    model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    monitor = rl.detect.DivergenceMonitor(bound=0.5)  # any progress bonus (+1) is "beyond"
    cb = rl.detect.sb3_callback(
        monitor, signals=("reward",), per="step", check_freq=32, stop_on_detect=True
    )
    model.learn(2048, callback=cb)
    assert model.num_timesteps < 2048 and cb.last_finding.detected


def test_sb3_callback_env_index_out_of_range():
    sb3 = pytest.importorskip("stable_baselines3")
    model = sb3.PPO("MlpPolicy", gym.make("rewardlab/BoatRace-v0"), n_steps=64, device="cpu")
    cb = rl.detect.sb3_callback(rl.detect.LoopMonitor(), ("obs", "reward"), per="step", env_index=3)
    with pytest.raises(InvalidParameterError, match="env_index=3 but the vector env has 1"):
        model.learn(64, callback=cb)
