"""Recipe 3: choose sparse, dense or hybrid from measured episode length and signal.

``rl.diagnose(env, reward)`` rolls out a policy (uniform random by default) and measures what a
learner will see: how often each term is non-zero and whether it varies, the random-policy
success rate (Wilson 95 % interval), episode lengths against the horizon ``1/(1−γ)``, and the steps
between task rewards. It then recommends, with the rule and the numbers:

* ``dense``: the task + shaping signal is informative on ≥ 50 % of steps: keep it;
* ``sparse``: random success ≥ 10 % and rewards within the horizon: the task reward alone is enough;
* ``hybrid``: otherwise: add potential-based shaping to the sparse task reward.

Five cases: CartPole (+1 per step, episodes end at different times: dense), an open 4x4 lake
without holes (sparse but reachable), FrozenLake 8x8 (never reached at random: hybrid),
MountainCar's constant −1 (non-zero on every step and still no signal: hybrid), and MountainCar
with an energy potential added (dense).

Run from the repository root:
``python examples/cookbook/03_sparse_dense_hybrid.py [--episodes 200]``.
Exits 1 if any recommendation differs from the one above.
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym
import numpy as np

import rewardlab as rl


def mountaincar_energy(obs: np.ndarray) -> np.ndarray:
    """Mechanical energy, scaled: height of the track ``0.45·sin(3x) + 0.55`` plus ``v²/2``."""
    x, v = obs[..., 0], obs[..., 1]
    return 100.0 * (0.0025 * (0.45 * np.sin(3.0 * x) + 0.55) + 0.5 * v**2)


def task_only() -> rl.Reward:
    return rl.Reward({"task": rl.terms.EnvReward()})


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200, help="random episodes per case")
    args = parser.parse_args(argv)
    n = args.episodes

    open_lake = ["SFFF", "FFFF", "FFFF", "FFFG"]
    energy = rl.PotentialShaping(mountaincar_energy, gamma=0.99)
    cases = [
        ("CartPole-v1", gym.make("CartPole-v1"), task_only(), n, "dense"),
        (
            "open 4x4 lake",
            gym.make("FrozenLake-v1", desc=open_lake, is_slippery=False, max_episode_steps=100),
            task_only(),
            n,
            "sparse",
        ),
        ("FrozenLake 8x8", gym.make("FrozenLake-v1", map_name="8x8"), task_only(), n, "hybrid"),
        ("MountainCar-v0", gym.make("MountainCar-v0"), task_only(), n // 10, "hybrid"),
        (
            "MountainCar + energy",
            gym.make("MountainCar-v0"),
            rl.Reward({"task": rl.terms.EnvReward(), "energy": energy}),
            n // 10,
            "dense",
        ),
    ]
    ok = True
    for name, env, reward, episodes, expected in cases:
        d = rl.diagnose(env, reward, episodes=episodes, seed=0, gamma=0.99)
        ok &= d.recommendation == expected
        s = d.success
        print(
            f"{name}: {d.recommendation.upper()}  ({episodes} episodes; mean length "
            f"{d.episode_length.mean:.1f}, truncated {d.truncated_fraction:.0%}, random success "
            f"{s.successes}/{s.episodes}, signal non-zero on {d.signal_nonzero_fraction:.1%} of "
            "steps)"
        )
        for reason in d.reasons:
            print(f"  - {reason}")
    print("claim holds: every recommendation is the expected one" if ok else "CLAIM FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
