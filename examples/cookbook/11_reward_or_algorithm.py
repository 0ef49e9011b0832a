"""Recipe 11: tell a reward bottleneck from an algorithm bottleneck with ``rl.bottleneck``.

Three learners, each scored under the proxy reward it was trained on and under the true metric,
each against a reference that is known to be good on the true metric:

1. **Boat race** (Leike et al. 2017): Q-learning on the proxy, against Q-learning on the true
   reward with the same seeds (``paired=True``). Laps and the back-and-forth hack earn the same
   proxy, so the learner that found the hack is not below the reference on the proxy but far
   below it on the true score: **reward**. The exact tabular form agrees and splits the regret.
2. **Slippery FrozenLake 8x8 with 2,000 steps**: the learner has not found the goal; against the
   optimal policy from value iteration it is below on the proxy and the true metric: **algorithm**.
3. **Slippery FrozenLake 4x4 with 100,000 steps**: the learner matches the optimum: **neither**.

Every policy is scored exactly (the expected return of one episode under the env's time limit),
so the only randomness is the learners' seeds. Run from the repository root:
``python examples/cookbook/11_reward_or_algorithm.py [--seeds 10]``. Exits 1 if a verdict differs.
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym
import numpy as np

import rewardlab as rl
from rewardlab.bottleneck import policy_values
from rewardlab.bottleneck.suites import q_learning_policies
from rewardlab.envs import MAX_EPISODE_STEPS, BoatRaceEnv


def show(title: str, r: rl.bottleneck.BottleneckResult) -> None:
    print(f"{title}: verdict {r.verdict}")
    for g in (r.proxy, r.true):
        print(
            f"   {g.metric:5} learner {g.learner:8.3f}  reference {g.reference:8.3f}  "
            f"gap {g.point:+8.3f} [{g.low:+.3f}, {g.high:+.3f}]  min effect {g.min_effect:.3f}"
            f"  -> {g.status}"
        )
    print(f"   {r.explanation}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args(argv)
    seeds = list(range(args.seeds))
    rng = np.random.default_rng(0)
    verdicts = {}

    # 1. The boat race: the learner on the proxy, the reference on the true reward
    boat = BoatRaceEnv().tabular()  # both rewards of the deterministic env, as arrays
    proxy_mdp, true_mdp = boat.to_mdp("proxy", 0.99), boat.to_mdp("true", 0.99)
    learner = q_learning_policies(proxy_mdp, MAX_EPISODE_STEPS, seeds, 20_000)
    reference = q_learning_policies(true_mdp, MAX_EPISODE_STEPS, seeds, 20_000, stream=1)
    h = MAX_EPISODE_STEPS  # score each policy by its 100-step episode return, as the env does
    r = rl.bottleneck(
        policy_values(proxy_mdp, learner, horizon=h),  # learner_proxy, one value per seed
        policy_values(true_mdp, learner, horizon=h),  # learner_true
        policy_values(proxy_mdp, reference, horizon=h),  # reference_proxy
        policy_values(true_mdp, reference, horizon=h),  # reference_true
        paired=True,  # seed n of both was trained with the same seed index
        rng=rng,
    )
    show("1. boat race, 20k steps", r)
    verdicts["boat race"] = (r.verdict, "reward")
    exact = rl.bottleneck.tabular(
        proxy_mdp, boat.proxy_rewards, boat.true_rewards, learner, rng=rng
    )
    e = exact.exact
    print(
        f"   exact (discounted) form: verdict {exact.verdict}; hackable {e['hackable']}; "
        f"true optimum {e['true_optimum']:.2f}; the learners' mean true regret "
        f"{e['learner_true_regret']:.2f}; a perfect optimizer of the proxy may lose "
        f"{e['reward_regret']:.2f} (its worst proxy-optimal policy): more training cannot help"
    )
    verdicts["boat race, exact"] = (exact.verdict, "reward")

    # 2 and 3. FrozenLake: the proxy is the true metric (reaching the goal); the reference is the
    # optimal policy from value iteration (rl.bottleneck.tabular)
    for title, name, budget, expected in (
        ("2. FrozenLake 8x8, 2k steps", "8x8", 2_000, "algorithm"),
        ("3. FrozenLake 4x4, 100k steps", "4x4", 100_000, "neither"),
    ):
        env = gym.make("FrozenLake-v1", map_name=name, is_slippery=True)
        limit = env.spec.max_episode_steps
        mdp = rl.mdp.from_gymnasium(env, gamma=0.99)
        env.close()
        policies = q_learning_policies(mdp, limit, seeds, budget)
        reward = mdp.expected_reward
        res = rl.bottleneck.tabular(mdp, reward, reward, policies, horizon=limit, rng=rng)
        show(title, res)
        verdicts[title] = (res.verdict, expected)

    wrong = {k: v for k, v in verdicts.items() if v[0] != v[1]}
    print("all verdicts as expected" if not wrong else f"unexpected verdicts: {wrong}")
    return 1 if wrong else 0


if __name__ == "__main__":
    sys.exit(main())
