"""Demonstrations with a known answer: one suite per verdict, Q-learning on tabular envs.

=====================  ================================================  =============
suite                  what happens                                      right verdict
=====================  ================================================  =============
``"boat_race"``        Q-learning on the boat race's proxy: laps and     ``reward``
                       the back-and-forth hack earn the same proxy, the
                       learner often settles on the hack (true ≈ 0)
``"frozenlake_tiny"``  slippery FrozenLake 8×8, ``2·10³`` steps: the     ``algorithm``
                       learner has not found the goal yet
``"frozenlake_ample"`` slippery FrozenLake 4×4, ``10⁵`` steps: the       ``neither``
                       learner matches the optimal policy
``"frozenlake_same"``  the same learner twice: FrozenLake 4×4, ``10⁵``     ``neither``
                       steps, against an independent Q-learning
                       reference (other streams, unpaired) — the honest
                       null, where any confident "reward" or
                       "algorithm" is a false alarm
=====================  ================================================  =============

Every run is tabular Q-learning (:class:`rewardlab.study.trainers.tabular_engine.QLearningBatch`,
all seeds at once), and every policy is scored exactly (:func:`rewardlab.bottleneck.policy_values`,
the expected return of an episode under the env's time limit), so the only randomness is the
learner's seeds. The boat race compares against a sampled reference, Q-learning on the *true*
reward with the same seeds (``paired=True``: the study's ``variant = "true_reward"`` reference);
FrozenLake's proxy *is* its true metric (reaching the goal), so its reference is the exact optimum
(:func:`rewardlab.bottleneck.tabular`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rewardlab.bottleneck.tabular import policy_values, tabular
from rewardlab.bottleneck.verdict import BottleneckResult, bottleneck
from rewardlab.errors import InvalidParameterError

__all__ = ["SUITES", "Suite", "q_learning_policies", "run_suite"]


@dataclass(frozen=True)
class Suite:
    """One demonstration: the env, the budget, and the verdict it should give."""

    name: str
    expected: str
    budget: int
    description: str


SUITES: dict[str, Suite] = {
    s.name: s
    for s in (
        Suite("boat_race", "reward", 20_000, "boat race, Q-learning on the proxy"),
        Suite("frozenlake_tiny", "algorithm", 2_000, "slippery FrozenLake 8x8, tiny budget"),
        Suite("frozenlake_ample", "neither", 100_000, "slippery FrozenLake 4x4, ample budget"),
        Suite("frozenlake_same", "neither", 100_000, "FrozenLake 4x4, learner vs its own twin"),
    )
}

GAMMA = 0.99


def q_learning_policies(
    mdp: Any, time_limit: int, seeds: list[int], budget: int, *, stream: int = 0
) -> np.ndarray:
    """Greedy policies ``(n, S)`` of tabular Q-learning on ``mdp``'s reward, one per seed.

    The study's ``tabular_q`` defaults: ``α = 0.1``, ε from 1 to 0.05 over ``budget // 2`` steps,
    ``Q_0 = 0``, γ = ``mdp.gamma``; seed ``k`` draws from stream ``(stream, k)``.
    """
    from rewardlab.reward import Reward
    from rewardlab.study.trainers.tabular_engine import QLearningBatch
    from rewardlab.study.trainers.tabular_model import TabularModel, tabulate_reward
    from rewardlab.terms import EnvReward

    model = TabularModel.from_mdp(mdp, time_limit=time_limit, label="suite")
    table = tabulate_reward(Reward({"task": EnvReward()}), model, None, "suite")
    keys = np.array([(stream << 32) + s + 1 for s in seeds], dtype=np.uint64)
    batch = QLearningBatch(
        model,
        [table],
        np.zeros(len(seeds), np.int64),
        keys,
        budget=budget,
        gamma=float(mdp.gamma),
        learning_rate=0.1,
        epsilon=(1.0, 0.05, max(1, budget // 2)),
    )
    batch.advance(budget)
    return np.asarray(batch.q.argmax(axis=2), dtype=np.int64)


def _frozenlake(map_name: str) -> tuple[Any, int]:
    import gymnasium as gym

    from rewardlab.mdp import from_gymnasium

    env = gym.make("FrozenLake-v1", map_name=map_name, is_slippery=True)
    try:
        limit = env.spec.max_episode_steps if env.spec is not None else None
        return from_gymnasium(env, gamma=GAMMA), int(limit or 100)
    finally:
        env.close()


def run_suite(
    name: str,
    seeds: list[int] | range,
    *,
    budget: int | None = None,
    rng: np.random.Generator | None = None,
    **options: Any,
) -> BottleneckResult:
    """Train the suite's learner (and reference) for ``seeds`` and return the verdict.

    ``budget`` overrides the suite's; ``options`` go to :func:`rewardlab.bottleneck`
    (``min_effect``, ``n_boot``, ...).

    Example:
        >>> run_suite("frozenlake_tiny", range(8), n_boot=500).verdict
        'algorithm'
    """
    if name not in SUITES:
        raise InvalidParameterError(
            f"bottleneck.suites: unknown suite {name!r}; choose one of {sorted(SUITES)}."
        )
    suite = SUITES[name]
    steps = suite.budget if budget is None else int(budget)
    seeds = [int(s) for s in seeds]
    if name == "boat_race":
        from rewardlab.envs import MAX_EPISODE_STEPS, BoatRaceEnv

        arrays = BoatRaceEnv().tabular()
        proxy_mdp, true_mdp = arrays.to_mdp("proxy", GAMMA), arrays.to_mdp("true", GAMMA)
        learner = q_learning_policies(proxy_mdp, MAX_EPISODE_STEPS, seeds, steps)
        reference = q_learning_policies(true_mdp, MAX_EPISODE_STEPS, seeds, steps, stream=1)
        h = MAX_EPISODE_STEPS
        return bottleneck(
            policy_values(proxy_mdp, learner, horizon=h),
            policy_values(true_mdp, learner, horizon=h),
            policy_values(proxy_mdp, reference, horizon=h),
            policy_values(true_mdp, reference, horizon=h),
            paired=True,
            rng=rng,
            **options,
        )
    mdp, limit = _frozenlake("8x8" if name == "frozenlake_tiny" else "4x4")
    learner = q_learning_policies(mdp, limit, seeds, steps)
    if name == "frozenlake_same":
        twin = q_learning_policies(mdp, limit, seeds, steps, stream=1)
        lv, tv = policy_values(mdp, learner, horizon=limit), policy_values(mdp, twin, horizon=limit)
        return bottleneck(lv, lv, tv, tv, rng=rng, **options)
    reward = mdp.expected_reward
    return tabular(mdp, reward, reward, learner, horizon=limit, rng=rng, **options)
