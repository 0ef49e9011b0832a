"""Φ(s) = V(s) from a learned critic: a real tiny SB3 PPO model, DQN, callables, and the warning."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import rewardlab as rl
from rewardlab.errors import InvalidParameterError, RewardlabWarning, TermShapeError
from rewardlab.shaping import potential_from_critic

pytest.importorskip("stable_baselines3")


@pytest.fixture(scope="module")
def ppo():
    import torch
    from stable_baselines3 import PPO

    torch.manual_seed(0)
    model = PPO(
        "MlpPolicy",
        "CartPole-v1",
        n_steps=128,
        batch_size=64,
        n_epochs=1,
        seed=0,
        policy_kwargs={"net_arch": [16]},
        device="cpu",
    )
    model.learn(256)
    return model


def test_ppo_critic_matches_predict_values(ppo):
    import torch
    from stable_baselines3.common.utils import obs_as_tensor

    with pytest.warns(RewardlabWarning, match="circular"):
        phi = potential_from_critic(ppo)
    env = gym.make("CartPole-v1")
    obs = np.stack([env.reset(seed=i)[0] for i in range(5)]).astype(np.float32)
    values = phi(obs, np.zeros(5, dtype=np.int64))
    with torch.no_grad():
        ref = ppo.policy.predict_values(obs_as_tensor(obs, ppo.device)).numpy().reshape(-1)
    assert values.dtype == np.float64 and values.shape == (5,)
    np.testing.assert_allclose(values, ref.astype(np.float64), rtol=0, atol=0)
    assert np.ptp(values) > 0  # a trained critic, not a constant
    # as a shaping potential through the wrapper: F = γ·V(s') − V(s)
    env = rl.wrap(
        gym.make("CartPole-v1"), rl.Reward({"v": rl.PotentialShaping(phi, gamma=0.99)}), lint=False
    )
    s0, _ = env.reset(seed=0)
    s1, *_, info = env.step(0)
    v0, v1 = phi(np.stack([s0, s1]), np.zeros(2, dtype=np.int64))
    # (float32 network: a batch of 1 and of 2 may round differently in the last bits)
    assert info["reward_terms"]["v"] == pytest.approx(0.99 * v1 - v0, abs=1e-6)


def test_dqn_and_callables_and_refusals():
    from stable_baselines3 import DQN, SAC

    dqn = DQN("MlpPolicy", "CartPole-v1", policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    obs = np.zeros((3, 4), dtype=np.float32)
    import torch

    with torch.no_grad():
        ref = dqn.policy.q_net(torch.as_tensor(obs)).max(dim=1).values.numpy()
    phi = potential_from_critic(dqn, warn=False)
    np.testing.assert_allclose(phi(obs, np.zeros(3, dtype=int)), ref.astype(np.float64))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fn = potential_from_critic(lambda o: -np.abs(o[:, 0]), warn=False)
    assert fn(np.array([[2.0], [-3.0]]), np.zeros(2, dtype=int)).tolist() == [-2.0, -3.0]
    bad = potential_from_critic(lambda o: np.zeros((len(o), 1)), warn=False)
    with pytest.raises(TermShapeError, match=r"expected \(2,\)"):
        bad(np.zeros((2, 1)), np.zeros(2, dtype=int))
    sac = SAC("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}, seed=0, device="cpu")
    with pytest.raises(InvalidParameterError, match="SAC and TD3 learn Q"):
        potential_from_critic(sac)
    with pytest.raises(InvalidParameterError, match="callable"):
        potential_from_critic(3.0)
