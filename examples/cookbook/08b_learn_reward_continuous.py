"""Cookbook 8b: learn Pendulum's reward from 20 expert episodes with AIRL, then train on it.

AIRL (Fu, Luo & Levine 2018) learns a state reward g(s) and a potential h(s) whose
discriminator is f = g(s) + γh(s') − h(s). The honest test of g is transfer: train a *fresh*
PPO policy on g alone and measure its true return against the expert and a random policy.
Seeded; about 70 s of CPU on one core (at half this budget, 24,576 steps each, neither policy
has learned yet: 0.02 and 0.08 normalized). Exits 1 if the retrained policy scores below 0.5.

Run: python examples/cookbook/08b_learn_reward_continuous.py
"""

import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import rewardlab as rl
from rewardlab.irl.scripted_experts import pendulum_expert, pendulum_reward

torch.set_num_threads(1)

# 1. demonstrations: 20 episodes of a scripted swing-up + balance expert (or your own:
#    rl.irl.TransitionDemos.load("demos.npz"), rl.irl.TransitionDemos.from_minari("dataset-id"))
demos = rl.irl.record_demos("Pendulum-v1", pendulum_expert, 20, seed=0)
print(demos)
print("expert return per episode, mean:", round(float(demos.episode_returns().mean()), 1))

# 2. AIRL: PPO (rl-zoo3's Pendulum settings) on f − log π, the discriminator trained on
#    expert vs learner transitions after every 4 × 1024-step rollout (12 rollouts)
res = rl.irl.airl("Pendulum-v1", demos, total_steps=49_152, gamma=0.9)
for rec in res.history[::3]:
    print(
        f"  step {rec['step']:6.0f}: discriminator loss {rec['disc_loss']:.3f}, learner's "
        f"training return {rec['mean_episode_return']:8.1f}"
    )

# 3. the evaluation: AIRL's own policy and a fresh PPO trained on the frozen g, both
#    normalized (learner − random) / (expert − random); EPIC against the true reward
ev = rl.irl.evaluate_airl(res, retrain_steps=49_152, true_reward=pendulum_reward)
print(ev.summary())

# 4. use it: g as a reward term (h as rl.PotentialShaping: res.shaping()), saved and reloaded
with tempfile.TemporaryDirectory() as tmp:
    res.save(Path(tmp) / "pendulum_airl")  # .pt (state dict) + .json (architecture)
    reward = rl.irl.load_airl_reward(Path(tmp) / "pendulum_airl").reward(shaping=False)
env = rl.wrap(gym.make("Pendulum-v1"), reward, lint=False)
obs, info = env.reset(seed=0)
obs, r, terminated, truncated, info = env.step(np.array([0.5], dtype=np.float32))
print("learned reward g of one step:", round(float(info["reward_terms"]["airl_g"]), 4))

if not (ev.retrained_normalized or 0.0) >= 0.5:
    sys.exit("the policy retrained on the learned reward scored below 0.5 normalized")
