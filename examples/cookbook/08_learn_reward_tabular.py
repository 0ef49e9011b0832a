"""Recipe 8 (tabular): learn a reward from expert demonstrations and judge it.

Maximum-causal-entropy IRL (Ziebart et al. 2008, 2010) on slippery FrozenLake 4x4: demonstrations
of the optimal policy go in, a reward table comes out. It is judged three ways, all exact on the
tabular model:

* the **true return of the policy it induces** (optimal for the learned reward), against the
  expert's and the optimum: the number that says whether the reward is usable;
* the **EPIC distance** to the true reward (Gleave et al. 2021): 0 only when the two differ by
  potential shaping and positive scaling;
* the **occupancy gap** ``max_s |ω_π(s) − ω_E(s)|`` between the induced and demonstrated visits.

A bad demonstrator (uniformly random) is learned from too, to show what a failed reward looks like.

Run from the repository root:
``python examples/cookbook/08_learn_reward_tabular.py [--demos 10,50,200]``.
Exits 1 if the reward learned from 50+ expert episodes has a regret above 2 % of the optimum, or
the one learned from the random demonstrator does not fail.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import gymnasium as gym
import numpy as np

import rewardlab as rl

HORIZON = 100


def learn(mdp: rl.mdp.TabularMDP, demos: rl.irl.Demonstrations) -> tuple[Any, Any]:
    """The fitted IRL result and its evaluation against the MDP's own (true) reward."""
    res = rl.irl.maxent(mdp, None, demos, horizon=HORIZON)  # None: one-hot state features
    return res, res.evaluate()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", default="10,50,200", help="expert episode counts to try")
    args = parser.parse_args(argv)
    counts = [int(x) for x in args.demos.split(",")]

    mdp = rl.mdp.from_gymnasium(gym.make("FrozenLake-v1"), gamma=0.99)
    expert = rl.mdp.value_iteration(mdp).policy
    random_policy = np.full((mdp.n_states, mdp.n_actions), 1.0 / mdp.n_actions)
    print("demonstrator   episodes   EPIC   true return: induced  expert  optimal   regret", end="")
    print("  occupancy gap")
    ok = True
    learned = None
    rows = [("expert", n, expert) for n in counts] + [("random", 50, random_policy)]
    for who, n, policy in rows:
        demos = rl.irl.rollouts(mdp, policy, n, horizon=HORIZON, seed=0)
        res, ev = learn(mdp, demos)
        print(
            f"{who:<14} {n:>8}  {ev.epic:5.3f}  {ev.learned_return:20.4f} {ev.expert_return:7.4f} "
            f"{ev.optimal_return:8.4f} {ev.regret:8.4f}  {ev.occupancy_gap:13.3f}"
        )
        if who == "expert" and n == 50:
            learned = res
        if who == "expert" and n >= 50:
            ok &= ev.regret <= 0.02 * ev.optimal_return
        if who == "random":
            ok &= ev.regret > 0.5 * ev.optimal_return
    print("(returns: exact discounted values from the demonstrations' empirical start states)")

    # Use it: the learned reward is a term like any other.
    if learned is not None:
        term = learned.term()
        env = rl.wrap(gym.make("FrozenLake-v1"), rl.Reward({"learned": term}), lint=False)
        env.reset(seed=0)
        info = env.step(1)[-1]
        value = info["reward_terms"]["learned"]
        print(f"as a reward term (50 expert episodes): one step of FrozenLake pays {value:.4f}")
    print(
        "claim holds: expert demos give a usable reward, random ones do not"
        if ok
        else "CLAIM FAILED"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
