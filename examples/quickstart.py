"""The README quickstart: a composed reward on MountainCarContinuous, with shaping and scaling."""

import gymnasium as gym
import numpy as np

import rewardlab as rl


def closeness(obs):  # a potential; obs has a leading env axis when vectorized
    return -np.abs(obs[..., 0] - 0.45)


reward = rl.Reward(
    {
        "task": rl.terms.EnvReward(),
        "progress": rl.PotentialShaping(closeness, gamma=0.99),
        "effort": rl.terms.ActionCost(scale=0.1),
    },
    weights={"progress": 10.0},
)
env = rl.wrap(
    gym.make("MountainCarContinuous-v0"),
    reward,
    normalize=rl.ReturnScaling(gamma=0.99),
    learner_gamma=0.99,
)
obs, info = env.reset(seed=0)
obs, r, terminated, truncated, info = env.step(env.action_space.sample())
print(info["reward_terms"])  # {"task": ..., "progress": ..., "effort": ...}, unweighted values
print(rl.lint(reward, learner_gamma=0.99, normalize=rl.ReturnScaling(gamma=0.99)))
