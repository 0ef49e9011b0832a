"""The built-in demo study of ``rewardlab demo``.

Slippery FrozenLake 8×8, tabular Q-learning, 16 seeds, four candidate rewards:

* ``sparse`` (baseline) — the env's reward: 1 at the goal, 0 elsewhere;
* ``shaped`` — plus potential-based shaping (weight 2) with ``Φ(s) = γ^d(s)``, ``d`` the
  Manhattan distance to the goal: provably the same optimal policies, a denser signal;
* ``progress_bonus`` — plus a naive ``+0.1`` whenever the distance shrinks: not
  potential-based; stepping back and forth earns it forever, so the agent can learn to loop;
* ``shaped_clipped`` — the shaped reward clipped to ``[−1, 1]`` (the common "clip rewards"
  advice): the clip saturates the shaping's large terminal terms, so reaching the goal and falling
  into a hole near it are worth almost the same; the optimal policy changes.

Why ``Φ = γ^d`` and not the textbook ``Φ = −d``: shaping is equivalent to initialising Q with Φ
(Wiewiora, 2003), and Φ must be 0 at *every* terminal state. With ``Φ = −d < 0`` elsewhere, every
hole looks like a reward of ``+d`` to a learner that starts from ``Q = 0``, and tabular
Q-learning with a 300k-step budget learns to jump into holes (0 % success, measured).
``γ^d`` is the value of walking straight to the goal: positive, so holes cost ``−γ^d``.

Each variant also gets the exact ``verify`` verdict against the baseline, and the
"Reward or algorithm?" verdict (:func:`rewardlab.bottleneck`) against the ``sparse`` runs,
which are trained on the true reward itself (the ``[reference]`` table). The true metric is the
unshaped env return, which for FrozenLake is the success indicator. (No env variants: a tabular
policy is a table over this map's states, so another map measures nothing about the reward.)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rewardlab.study.spec import Study

__all__ = ["demo_study", "distance_potential", "manhattan_to_goal"]

_SIDE = 8
_GOAL = (7, 7)


def manhattan_to_goal(obs: Any) -> np.ndarray:
    """Manhattan distance from FrozenLake 8×8 state indices to the goal (row 7, column 7)."""
    s = np.asarray(obs)
    return (np.abs(s // _SIDE - _GOAL[0]) + np.abs(s % _SIDE - _GOAL[1])).astype(np.float64)


def distance_potential(obs: Any) -> np.ndarray:
    """``Φ(s) = 0.99^d(s)``; rewardlab's shaping uses ``Φ = 0`` at terminal states."""
    return np.power(0.99, manhattan_to_goal(obs))


def demo_study(seeds: int = 16, budget: int = 300_000) -> Study:
    """The demo study (see the module docstring)."""
    task = {"type": "env_reward"}
    shaping = {
        "type": "potential_shaping",
        "gamma": 0.99,
        "potential": "rewardlab.study.demo:distance_potential",
    }
    shaped = {"terms": {"task": task, "distance": shaping}, "weights": {"distance": 2.0}}
    return Study(
        name="demo: shaping FrozenLake 8x8",
        env={
            "id": "FrozenLake-v1",
            # text frames for the report's animations (rendering happens only there)
            "kwargs": {"map_name": "8x8", "is_slippery": True, "render_mode": "ansi"},
        },
        variants={
            "sparse": {"terms": {"task": task}},
            "shaped": shaped,
            "progress_bonus": {
                "terms": {
                    "task": task,
                    "progress": {
                        "type": "progress_bonus",
                        "distance": "rewardlab.study.demo:manhattan_to_goal",
                        "bonus": 0.1,
                    },
                }
            },
            "shaped_clipped": {"reward": shaped, "clip": [-1.0, 1.0]},
        },
        baseline="sparse",
        trainer="tabular_q",
        seeds=seeds,
        budget=budget,
        evaluation={"every": budget // 10, "episodes": 100},
        true_metric={"kind": "env_reward", "rate": True},  # FrozenLake: 1 at the goal only
        gamma=0.99,
        reference={"variant": "sparse"},  # trained on the true reward: "reward or algorithm?"
    )
