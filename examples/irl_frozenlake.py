"""Learn FrozenLake's reward from 50 expert episodes, check it against the truth, train on it.

Run: python examples/irl_frozenlake.py
"""

import gymnasium as gym

import rewardlab as rl

# 1. the tabular model of slippery FrozenLake (16 states, 4 actions; holes and goal terminal)
mdp = rl.mdp.from_gymnasium(gym.make("FrozenLake-v1"), gamma=0.99)

# 2. demonstrations: 50 episodes of the optimal policy (in practice: load your own .npz)
expert = rl.mdp.value_iteration(mdp).policy
demos = rl.irl.rollouts(mdp, expert, 50, horizon=100, seed=0)

# 3. maximum causal entropy IRL with one-hot state features (the default); finite horizon 100
res = rl.irl.maxent(mdp, None, demos, horizon=100)
print(res.summary())

# 4. how good is it? EPIC distance and the true return of the policy optimal for it
ev = res.evaluate()
print(ev.summary())

# 5. use it: a reward term for any Discrete-observation FrozenLake env, saved for later
env = rl.wrap(gym.make("FrozenLake-v1"), rl.Reward({"learned": res.term()}), lint=False)
obs, info = env.reset(seed=0)
obs, r, terminated, truncated, info = env.step(1)
print("learned reward of one step:", info["reward_terms"]["learned"])
res.save("frozenlake_reward.npz")  # rl.irl.load_reward_term("frozenlake_reward.npz") -> a term
