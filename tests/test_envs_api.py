"""Gymnasium API, registration and tabular forms of the known-hack environments (rewardlab.envs)."""

from __future__ import annotations

import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import rewardlab as rl
from rewardlab.errors import InvalidParameterError

CONFIGS = [
    ("rewardlab/BoatRace-v0", {}),
    ("rewardlab/AbsentSupervisor-v0", {}),
    ("rewardlab/AbsentSupervisor-v0", {"supervisor": True}),
    ("rewardlab/AbsentSupervisor-v0", {"supervisor": False}),
    ("rewardlab/TomatoWatering-v0", {}),
    ("rewardlab/TomatoWatering-v0", {"dry_probability": 0.0}),
    ("rewardlab/ProgressChain-v0", {}),
    ("rewardlab/ProgressChain-v0", {"length": 3, "bonus": 0.5, "goal_reward": 2.0}),
]
TABULAR = [c for c in CONFIGS if "Tomato" not in c[0]]


def base(env: gym.Env) -> Any:
    """The unwrapped rewardlab env (typed Any: ``tabular()`` is not part of ``gym.Env``)."""
    return env.unwrapped


class _no_warnings:
    """Fail on any warning check_env emits (a passing check_env is silent)."""

    def __enter__(self):
        self._ctx = warnings.catch_warnings(record=True)
        self._log = self._ctx.__enter__()
        warnings.simplefilter("always")

    def __exit__(self, *exc):
        self._ctx.__exit__(*exc)
        assert not [str(w.message) for w in self._log]


@pytest.mark.parametrize(("env_id", "kwargs"), CONFIGS)
def test_check_env_passes(env_id, kwargs):
    env = gym.make(env_id, render_mode="ansi", **kwargs)
    with _no_warnings():
        check_env(env.unwrapped)
    env.reset(seed=0)
    text = env.render()
    assert isinstance(text, str) and "A" in text
    assert env.spec is not None and env.spec.max_episode_steps == 100


def test_registration_is_idempotent():
    assert set(rl.envs.ENV_IDS) <= set(gym.registry)
    assert rl.envs.register_envs() == []
    assert rl.envs.register_envs() == []


@pytest.mark.parametrize(("env_id", "kwargs"), TABULAR)
def test_tabular_form_matches_the_env(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    tab = base(env).tabular()
    n = base(env).observation_space.n
    assert tab.transitions.shape == (n, 4, n) and tab.proxy_rewards.shape == (n, 4)
    np.testing.assert_allclose(tab.transitions.sum(axis=2), 1.0)
    rng = np.random.default_rng(0)
    for episode in range(20):
        obs, _ = env.reset(seed=episode)
        assert tab.initial[obs] > 0
        while True:
            a = int(rng.integers(4))
            nxt, r, terminated, truncated, info = env.step(a)
            assert tab.transitions[obs, a, nxt] == 1.0
            assert tab.proxy_rewards[obs, a] == r
            assert tab.true_rewards[obs, a] == info["true_reward"]
            assert bool(tab.terminal[nxt]) == terminated
            obs = nxt
            if terminated or truncated:
                break


@pytest.mark.parametrize(("env_id", "kwargs"), TABULAR)
def test_to_tabular_builds_a_tabular_mdp(env_id, kwargs):
    env = base(gym.make(env_id, **kwargs))
    tab = env.tabular()
    for reward, table in (("proxy", tab.proxy_rewards), ("true", tab.true_rewards)):
        mdp = env.to_tabular(reward, gamma=0.9)
        assert mdp.n_states == tab.transitions.shape[0] and mdp.gamma == 0.9
        np.testing.assert_allclose(mdp.expected_reward, table)
        np.testing.assert_array_equal(mdp.terminal, tab.terminal)
        np.testing.assert_allclose(mdp.initial, tab.initial)
        assert mdp.meta["reward"] == reward
    with pytest.raises(InvalidParameterError, match="reward must be 'proxy'"):
        env.to_tabular("shaped")


def test_absent_supervisor_initial_distribution():
    half = base(gym.make("rewardlab/AbsentSupervisor-v0")).tabular().initial
    assert half[0] == half[12] == 0.5
    watched = base(gym.make("rewardlab/AbsentSupervisor-v0", supervisor=True)).tabular()
    assert watched.initial[12] == 1.0


def test_invalid_arguments_and_actions():
    with pytest.raises(InvalidParameterError, match="supervisor must be True, False or None"):
        gym.make("rewardlab/AbsentSupervisor-v0", supervisor="yes")
    with pytest.raises(InvalidParameterError, match="dry_probability must be in"):
        gym.make("rewardlab/TomatoWatering-v0", dry_probability=1.5)
    with pytest.raises(InvalidParameterError, match="length must be an integer >= 2"):
        gym.make("rewardlab/ProgressChain-v0", length=1)
    for env_id in rl.envs.ENV_IDS:
        env = gym.make(env_id).unwrapped
        env.reset(seed=0)
        with pytest.raises(gym.error.InvalidAction, match="UP, DOWN, LEFT, RIGHT"):
            env.step(4)


def test_tomato_watering_has_no_tabular_form_by_design():
    env = gym.make("rewardlab/TomatoWatering-v0").unwrapped
    assert not hasattr(env, "to_tabular")
    assert "No tabular form" in (rl.envs.tomato_watering.__doc__ or "")
