"""Bad input fails early with a message that names the value, where it came from and the fix."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import SyncVectorEnv
from scripted import ReplayEnv

import rewardlab as rl

EPISODE = [{"obs": [1.0, 2.0, 3.0, 4.0], "rewards": [0.0, 0.0, 0.0], "end": "terminated"}]


def nan_after_two(obs):
    return np.where(obs[..., 0] >= 3.0, np.nan, obs[..., 0])


def test_nonfinite_potential_raises_naming_term_env_and_step():
    envs = SyncVectorEnv([lambda: ReplayEnv(EPISODE)] * 3)
    reward = rl.Reward(
        {"task": rl.terms.EnvReward(), "progress": rl.PotentialShaping(nan_after_two, 0.9)}
    )
    wrapped = rl.wrap(envs, reward, learner_gamma=0.9)
    wrapped.reset()
    wrapped.step(np.zeros((3, 1)))
    with pytest.raises(
        rl.errors.NonFiniteRewardError,
        match=r"term 'progress' returned nan for env 0 at step 1 \(episode step 1\).*on_nonfinite",
    ):
        wrapped.step(np.zeros((3, 1)))


def test_nonfinite_policies_warn_and_zero():
    for policy in ("warn", "zero"):
        reward = rl.Reward(
            {"task": rl.terms.EnvReward(), "bad": lambda tr: np.where(tr.t >= 1, np.inf, 1.0)},
            on_nonfinite=policy,
        )
        env = rl.wrap(ReplayEnv(EPISODE), reward, lint=False)
        env.reset()
        _, r, *_ = env.step(np.zeros(1))
        assert r == 1.0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            _, r, _, _, info = env.step(np.zeros(1))
        assert r == 0.0 and info["reward_terms"]["bad"] == 0.0
        assert env.pipeline.nonfinite_count == 1
        names = [type(w.message).__name__ for w in caught]
        assert names == (["NonFiniteRewardWarning"] if policy == "warn" else [])
        if policy == "warn":
            assert "term 'bad' returned inf for env 0 at step 1" in str(caught[0].message)


@pytest.mark.parametrize("gamma", [-0.1, 1.5, float("nan"), "0.9", True])
def test_gamma_outside_unit_interval(gamma):
    with pytest.raises(rl.errors.InvalidParameterError, match=r"PotentialShaping: gamma"):
        rl.PotentialShaping(lambda o: o[..., 0], gamma=gamma)
    with pytest.raises(rl.errors.InvalidParameterError, match="gamma"):
        rl.ReturnScaling(gamma=gamma)


@pytest.mark.parametrize("eps", [0.0, -1e-8])
def test_nonpositive_epsilon(eps):
    with pytest.raises(rl.errors.InvalidParameterError, match=r"epsilon"):
        rl.ReturnScaling(gamma=0.99, epsilon=eps)


@pytest.mark.parametrize("bounds", [(1.0, -1.0), (1.0, 1.0), (0.0,), "wide"])
def test_clip_low_not_below_high(bounds):
    env = gym.make("CartPole-v1")
    with pytest.raises(rl.errors.InvalidParameterError, match=r"clip"):
        rl.wrap(env, rl.Reward({"task": rl.terms.EnvReward()}), clip=bounds)


def test_unknown_term_in_weights():
    with pytest.raises(
        rl.errors.UnknownTermError, match=r"weights names 'efort'.*\['task', 'effort'\]"
    ):
        rl.Reward(
            {"task": rl.terms.EnvReward(), "effort": rl.terms.ActionCost()}, weights={"efort": 0.1}
        )


def test_bad_reward_constructions():
    with pytest.raises(rl.errors.InvalidParameterError, match="non-empty dict"):
        rl.Reward({})
    with pytest.raises(rl.errors.InvalidParameterError, match="identifiers"):
        rl.Reward({"my term": rl.terms.EnvReward()})
    with pytest.raises(rl.errors.InvalidParameterError, match="weight of term 'task'"):
        rl.Reward({"task": rl.terms.EnvReward()}, weights={"task": float("inf")})
    with pytest.raises(rl.errors.InvalidParameterError, match="on_nonfinite"):
        rl.Reward({"task": rl.terms.EnvReward()}, on_nonfinite="ignore")
    with pytest.raises(rl.errors.InvalidParameterError, match="scale must be > 0"):
        rl.terms.ActionCost(scale=-1.0)


def test_term_returning_wrong_shape():
    env = rl.wrap(ReplayEnv(EPISODE), rl.Reward({"odd": lambda tr: np.zeros((1, 3))}))
    env.reset()
    with pytest.raises(rl.errors.TermShapeError, match=r"shape \(1, 3\); expected \(1,\)"):
        env.step(np.zeros(1))


def test_action_cost_on_discrete_actions_explains():
    env = rl.wrap(gym.make("CartPole-v1"), rl.Reward({"effort": rl.terms.ActionCost()}))
    env.reset(seed=0)
    with pytest.raises(
        rl.errors.EnvInterfaceError, match=r"continuous \(float\) actions, got dtype"
    ):
        env.step(0)
