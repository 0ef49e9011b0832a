"""Recipe 10: start from a task-family template (goal reaching, locomotion, multi-objective).

``rl.templates`` returns an ``rl.Reward`` of named terms to start from, each term visible in
``info["reward_terms"]`` and summed per episode in ``info["episode_reward_terms"]``:

* ``goal_reaching(position, goal, gamma)``: sparse success bonus + distance potential shaping
  ``γ·Φ(s') − Φ(s)`` with ``Φ = −‖x − g‖`` + a small effort cost;
* ``locomotion(position, dt, upright=...)``: forward progress + an alive bonus while upright +
  effort;
* ``multi_objective(objectives, weights)``: every objective with an explicit weight.

For each, this script lints the reward, runs scripted episodes, prints each term's episode sum,
and checks the property the template promises: the goal-reaching shaping telescopes to
``−Φ(s_0)``; the locomotion alive bonus pays exactly the upright steps (and the linter flags an
unbounded progress term until ``max_speed`` bounds it); a multi-objective reward without a weight
is refused.

Run from the repository root: ``python examples/cookbook/10_templates.py``.
Exits 1 if a check fails.
"""

from __future__ import annotations

import sys
from typing import Any

import gymnasium as gym
import numpy as np

import rewardlab as rl

GAMMA = 0.99


class FlagIsSuccess(gym.Wrapper):
    """MountainCarContinuous terminates only at the flag: say so in ``info["is_success"]``."""

    def step(self, action: Any) -> Any:
        obs, r, terminated, truncated, info = self.env.step(action)
        return obs, r, terminated, truncated, {**info, "is_success": bool(terminated)}


def run_episode(env: gym.Env, policy: Any, seed: int) -> tuple[dict[str, float], list[Any], bool]:
    """One episode: (its per-term sums, the observations, terminated)."""
    obs, _ = env.reset(seed=seed)
    observations, terms = [obs], []
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        terms.append(info["reward_terms"])
        if terminated or truncated:
            return info["episode_reward_terms"], observations, terminated


def goal_reaching() -> bool:
    print("goal_reaching on MountainCarContinuous-v0 (position x = obs[0], flag at 0.45)")
    reward = rl.templates.goal_reaching(position=0, goal=[0.45], gamma=GAMMA)
    print(f"  terms {reward.names}, weights {reward.weights}")
    print(f"  lint: {rl.lint(reward, learner_gamma=GAMMA)}")
    env = rl.wrap(FlagIsSuccess(gym.make("MountainCarContinuous-v0")), reward, learner_gamma=GAMMA)
    pump = lambda obs: np.array([1.0 if obs[1] >= 0 else -1.0])  # noqa: E731  push along v
    rewards: list[dict[str, float]] = []
    obs, _ = env.reset(seed=0)
    s0 = obs
    t = 0
    while True:
        obs, _, terminated, truncated, info = env.step(pump(obs))
        rewards.append(info["reward_terms"])
        t += 1
        if terminated or truncated:
            break
    sums = info["episode_reward_terms"]
    discounted = sum(GAMMA**k * r["distance"] for k, r in enumerate(rewards))
    phi0 = -abs(float(s0[0]) - 0.45)
    print(
        f"  energy-pumping policy: {t} steps, terminated={terminated}; episode sums: "
        + ", ".join(f"{k} {v:+.4f}" for k, v in sums.items())
    )
    print(
        f"  distance shaping, discounted: {discounted:.6f} = -Phi(s_0) = {-phi0:.6f} "
        "(telescopes: it cannot change which policy is optimal)"
    )
    return bool(terminated and sums["success"] == 1.0 and abs(discounted + phi0) < 1e-9)


def locomotion() -> bool:
    print("locomotion on CartPole-v1 (forward = cart x, upright = |pole angle| < 0.1 rad)")
    upright = lambda obs: np.abs(obs[..., 2]) < 0.1  # noqa: E731
    # CartPole's actions are discrete (0, 1): an L2 effort cost of the index would charge only
    # action 1, so there is none (add ActionCost(costs=[...]), a cost per action, if you need one).
    unbounded = rl.templates.locomotion(position=0, dt=0.02, upright=upright, effort_scale=None)
    print(f"  lint without max_speed: {rl.lint(unbounded, learner_gamma=GAMMA).codes}")
    reward = rl.templates.locomotion(
        position=0, dt=0.02, upright=upright, effort_scale=None, max_speed=5.0
    )
    lint = rl.lint(reward, learner_gamma=GAMMA)
    print(f"  lint with max_speed=5: {lint.codes}")
    env = rl.wrap(gym.make("CartPole-v1"), reward, learner_gamma=GAMMA)
    balance = lambda obs: int(obs[2] + 0.5 * obs[3] > 0)  # noqa: E731  push toward the lean
    sums, observations, _ = run_episode(env, balance, seed=0)
    upright_steps = int(sum(abs(o[2]) < 0.1 for o in observations[1:]))
    x_gain = float(observations[-1][0] - observations[0][0])
    print(
        f"  balancing policy: {len(observations) - 1} steps; episode sums: "
        + ", ".join(f"{k} {v:+.4f}" for k, v in sums.items())
    )
    print(
        f"  alive = {sums['alive']:.0f} upright steps (counted: {upright_steps}); forward = "
        f"x gain / dt = {x_gain:.4f} / 0.02 = {x_gain / 0.02:.4f}"
    )
    return (
        "RL008" in rl.lint(unbounded, learner_gamma=GAMMA).codes
        and "RL008" not in lint.codes
        and sums["alive"] == upright_steps
        and abs(sums["forward"] - x_gain / 0.02) < 1e-4  # float32 observations
    )


def multi_objective() -> bool:
    print("multi_objective on Pendulum-v1 (task and energy, weights explicit)")
    objectives = {"task": rl.terms.EnvReward(), "energy": rl.terms.ActionCost(scale=1.0)}
    try:
        rl.templates.multi_objective(objectives, weights={"task": 1.0})
        refused = False
    except rl.errors.InvalidParameterError as err:
        print(f"  without a weight for 'energy': {type(err).__name__}: {err}")
        refused = True
    reward = rl.templates.multi_objective(objectives, weights={"task": 1.0, "energy": 0.05})
    env = rl.wrap(gym.make("Pendulum-v1"), reward, learner_gamma=GAMMA)
    sums, _, _ = run_episode(env, lambda obs: np.array([-2.0 * obs[1]]), seed=0)
    total = sum(reward.weights[k] * v for k, v in sums.items())
    print(
        "  damping policy, episode sums: "
        + ", ".join(f"{k} {v:+.3f}" for k, v in sums.items())
        + f"; weighted total {total:+.3f}"
    )
    return refused


def main() -> int:
    ok = goal_reaching()
    ok &= locomotion()
    ok &= multi_objective()
    print("claim holds: every template does what it promises" if ok else "CLAIM FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
