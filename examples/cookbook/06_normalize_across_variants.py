"""Recipe 6: normalize rewards across task variants with different scales.

Two variants of one task pay the same thing in different units (here Pendulum's reward, and the
same ×100). ``rl.ReturnScaling`` divides each reward by the running std of a discounted return,
so both reach the learner on the same scale. Dividing by a positive number never changes the
optimal policy. Three transforms people reach for do change it, and this script proves each
exactly on a tabular MDP with ``rl.verify.hackability``:

* subtracting a running mean (``rl.RewardZScore``) is a per-step constant, i.e. a living penalty
  or bonus, and the linter says so (RL002);
* clipping saturates: two rewards beyond the bound become equal;
* the normalizer semantics are stated: ``semantics="gymnasium"`` reproduces Gymnasium's
  ``NormalizeReward`` step for step, which this script also checks.

Run from the repository root: ``python examples/cookbook/06_normalize_across_variants.py``.
Exits 1 if a claim fails.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import rewardlab as rl

GAMMA = 0.99


def rollout(
    env: gym.Env, steps: int, seed: int, policy: Callable[[Any], int] | None = None
) -> np.ndarray:
    """Rewards of ``steps`` steps of ``policy`` (uniformly random by default), seeded."""
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = []
    for _ in range(steps):
        action = env.action_space.sample() if policy is None else policy(obs)
        obs, r, terminated, truncated, _ = env.step(action)
        out.append(float(r))
        if terminated or truncated:
            obs, _ = env.reset()
    return np.asarray(out)


def scales(steps: int) -> bool:
    print(f"1. two variants of Pendulum-v1, {steps} random steps each, through ReturnScaling")
    normalized = {}
    for scale in (1.0, 100.0):
        reward = rl.Reward({"task": rl.terms.EnvReward()}, weights={"task": scale})
        env = rl.wrap(
            gym.make("Pendulum-v1"),
            reward,
            normalize=rl.ReturnScaling(gamma=GAMMA),
            learner_gamma=GAMMA,
        )
        raw_env = gym.make("Pendulum-v1")
        raw = scale * rollout(raw_env, steps, seed=0)
        normalized[scale] = rollout(env, steps, seed=0)
        half = normalized[scale][steps // 2 :]
        print(
            f"   x{scale:<5g} raw reward mean {raw.mean():9.3f} std {raw.std():8.3f}  ->  "
            f"normalized (2nd half) mean {half.mean():7.4f} std {half.std():6.4f}"
        )
    ratio = normalized[100.0][steps // 2 :] / normalized[1.0][steps // 2 :]
    print(f"   ratio of the normalized rewards (2nd half): {ratio.min():.6f} .. {ratio.max():.6f}")
    return bool(np.all(np.abs(ratio - 1.0) < 1e-3))


def optimal_policy_checks() -> bool:
    print("2. which transforms keep the optimal policy (exact, slippery FrozenLake 4x4)")
    mdp = rl.mdp.from_gymnasium(gym.make("FrozenLake-v1", map_name="4x4"), gamma=GAMMA)
    r = mdp.dense_reward()  # (S, A, S): +1 on reaching the goal
    # The mean a z-scorer subtracts moves as the agent learns: measure it for a random policy and
    # for the optimal one (what a running mean converges to late in training).
    optimal = rl.mdp.value_iteration(mdp).policy
    means = {}
    for who, policy in (("random", None), ("optimal", lambda obs: int(optimal[int(obs)]))):
        z = rl.RewardZScore()
        env = rl.wrap(
            gym.make("FrozenLake-v1", map_name="4x4"),
            rl.Reward({"task": rl.terms.EnvReward()}),
            normalize=z,
            learner_gamma=GAMMA,
            lint=False,
        )
        rollout(env, 20_000, seed=0, policy=policy)
        stats = z.state_dict()["stats"]
        means[who] = (stats["mean"], float(np.sqrt(stats["var"])))
    cases = {"x 100 (any positive scale; ReturnScaling, frozen)": 100.0 * r}
    for who, (mu, sigma) in means.items():
        cases[f"z-score, {who} policy's mean {mu:.4f} / std {sigma:.4f}"] = (r - mu) / sigma
    results = {}
    for name, proxy in cases.items():
        h = rl.verify.hackability(mdp, proxy, r)
        results[name] = h
        print(
            f"   {name}: optimal policy kept: {not h.hackable}; true value of its optimum "
            f"{h.worst_true_value:.4f} of {h.true_optimal_value:.4f} (regret {h.regret:.4f})"
        )
    # Clipping: a gridworld with a near goal worth 1 and a far goal worth 10, clipped to [-1, 1].
    grid = rl.mdp.gridworld(
        ["A..S.....G"], gamma=0.9, rewards={"A": 1.0, "G": 10.0}, terminal_cells="AG"
    )
    rg = grid.dense_reward()
    h_clip = rl.verify.hackability(grid, np.clip(rg, -1.0, 1.0), rg)
    print(
        f"   clip to [-1, 1] with goals worth 1 (3 steps) and 10 (6 steps): optimal policy kept: "
        f"{not h_clip.hackable}; true value {h_clip.worst_true_value:.4f} of "
        f"{h_clip.true_optimal_value:.4f}"
    )
    lint_z = rl.lint(
        rl.Reward({"task": rl.terms.EnvReward()}), learner_gamma=GAMMA, normalize=rl.RewardZScore()
    )
    lint_rs = rl.lint(
        rl.Reward({"task": rl.terms.EnvReward()}),
        learner_gamma=GAMMA,
        normalize=rl.ReturnScaling(gamma=GAMMA),
    )
    codes_z = lint_z.codes
    print(f"   linter on RewardZScore: {codes_z}; on ReturnScaling: {len(lint_rs)} findings")
    scale, z_random, z_optimal = results.values()
    return (
        not scale.hackable
        and not z_random.hackable
        and z_optimal.hackable
        and h_clip.hackable
        and "RL002" in codes_z
        and len(lint_rs) == 0
    )


def gymnasium_semantics(steps: int) -> bool:
    print(
        f"3. ReturnScaling(semantics='gymnasium') against gymnasium NormalizeReward, {steps} steps"
    )
    ours = rl.wrap(
        gym.make("Pendulum-v1"),
        rl.Reward({"task": rl.terms.EnvReward()}),
        normalize=rl.ReturnScaling(gamma=GAMMA, semantics="gymnasium"),
        learner_gamma=GAMMA,
    )
    theirs = gym.wrappers.NormalizeReward(gym.make("Pendulum-v1"), gamma=GAMMA, epsilon=1e-8)
    a, b = rollout(ours, steps, seed=1), rollout(theirs, steps, seed=1)
    rel = float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-12)))
    print(f"   largest relative difference over every step: {'< 1e-9' if rel < 1e-9 else rel}")
    return rel < 1e-9


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000, help="random steps per variant")
    args = parser.parse_args(argv)
    ok = scales(args.steps)
    ok &= optimal_policy_checks()
    ok &= gymnasium_semantics(args.steps)
    print("claim holds" if ok else "CLAIM FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
