"""Recipe 2: add potential-based shaping correctly (terminal states, truncation, vector envs).

``F = γ·Φ(s') − Φ(s)`` keeps the optimal policy only if three episode-boundary rules hold:

1. termination: ``Φ(s') = 0`` (a terminal state's value is 0, holes included);
2. truncation (time limit): ``Φ(s')`` of the real final observation, never the reset one;
3. vector envs in Gymnasium's NEXT_STEP autoreset mode: the step after a done is a reset step with
   no transition, and gets no reward and no shaping.

With them, every episode's discounted shaping telescopes: ``Σ_t γ^t F_t = −Φ(s_0)`` if it
terminated, ``γ^T·Φ(s_T) − Φ(s_0)`` if truncated at T. This script shows each rule with numbers on
deterministic FrozenLake 4x4 (``Φ = −d``, d the Manhattan distance to the goal, γ = 0.9), in a
single env and in a Gymnasium vector env, and checks the telescoping sums.

Run from the repository root: ``python examples/cookbook/02_shaping_boundaries.py``.
Exits 1 if a shaping value or a telescoping sum is off by more than 1e-12.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np

import rewardlab as rl

GAMMA = 0.9
LEFT, DOWN, RIGHT, UP = 0, 1, 2, 3
s = np.arange(16)
d = (np.abs(s % 4 - 3) + np.abs(s // 4 - 3)).astype(float)
TERMINAL = np.isin(s, [5, 7, 11, 12, 15])  # the holes and the goal of the 4x4 map
PHI = np.where(TERMINAL, 0.0, -d)  # Phi = -d, and 0 at EVERY terminal state


def reward() -> rl.Reward:
    shaping = rl.PotentialShaping(rl.TablePotential(PHI), gamma=GAMMA)
    return rl.Reward({"task": rl.terms.EnvReward(), "shaping": shaping})


def expected_f(state: int, next_state: int, terminated: bool) -> float:
    return GAMMA * (0.0 if terminated else PHI[next_state]) - PHI[state]


def episode(actions: list[int], max_steps: int) -> bool:
    env = rl.wrap(
        gym.make("FrozenLake-v1", is_slippery=False, max_episode_steps=max_steps),
        reward(),
        learner_gamma=GAMMA,
    )
    obs, _ = env.reset(seed=0)
    s0, total, ok = int(obs), 0.0, True
    for t, a in enumerate(actions):
        nxt, _, terminated, truncated, info = env.step(a)
        f = info["reward_terms"]["shaping"]
        want = expected_f(int(obs), int(nxt), terminated)
        phi_next = 0.0 if terminated else PHI[nxt]
        print(
            f"  t={t} s={int(obs):>2} -> s'={int(nxt):>2}  terminated={terminated!s:<5} "
            f"truncated={truncated!s:<5}  F = {GAMMA}*({phi_next:+.0f}) - ({PHI[obs]:+.0f}) "
            f"= {f:+.2f}"
        )
        ok &= abs(f - want) < 1e-12
        total += GAMMA**t * f
        obs = nxt
        if terminated or truncated:
            break
    end = "terminated" if terminated else "truncated"
    closed = -PHI[s0] if terminated else GAMMA ** (t + 1) * PHI[obs] - PHI[s0]
    formula = "-Phi(s_0)" if terminated else f"{GAMMA}^{t + 1}*Phi(s_T) - Phi(s_0)"
    print(f"  {end}: sum_t gamma^t F_t = {total:.6f}; {formula} = {closed:.6f}")
    if truncated and not terminated:
        wrong = GAMMA * PHI[0] - PHI[actions_state(actions[:-1])]
        print(
            f"  (with the reset observation s'=0 instead, the last F would be {wrong:+.2f}: "
            "the learner bootstraps from the real final state, so that is wrong)"
        )
    return ok and abs(total - closed) < 1e-12


def actions_state(actions: list[int]) -> int:
    """The state deterministic FrozenLake 4x4 reaches from 0 by ``actions``."""
    row = col = 0
    for a in actions:
        row += {DOWN: 1, UP: -1}.get(a, 0)
        col += {RIGHT: 1, LEFT: -1}.get(a, 0)
        row, col = min(max(row, 0), 3), min(max(col, 0), 3)
    return row * 4 + col


def vector() -> bool:
    venv = gym.make_vec(
        "FrozenLake-v1",
        num_envs=2,
        vectorization_mode="sync",
        is_slippery=False,
        max_episode_steps=3,
    )
    print(f"  autoreset mode: {rl.wrappers.autoreset_mode(venv).name}")
    venv = rl.wrap(venv, reward(), learner_gamma=GAMMA)
    obs, _ = venv.reset(seed=0)
    # env 0: right, right, down -> truncated at t=2 (time limit 3); env 1: right, down -> hole 5
    plan = [(RIGHT, RIGHT), (RIGHT, DOWN), (DOWN, RIGHT), (RIGHT, RIGHT)]
    ok, prev_done = True, np.zeros(2, dtype=bool)
    for t, acts in enumerate(plan):
        nxt, r, terminated, truncated, info = venv.step(np.array(acts))
        f = info["reward_terms"]["shaping"]
        for i in range(2):
            if prev_done[i]:  # NEXT_STEP: this step only reset env i
                note = "reset step (no transition): F = 0, reward = 0"
                ok &= f[i] == 0.0 and r[i] == 0.0
            else:
                note = "terminated" if terminated[i] else "truncated" if truncated[i] else ""
                want = expected_f(int(obs[i]), int(nxt[i]), bool(terminated[i]))
                ok &= abs(f[i] - want) < 1e-12
            line = f"  step {t} env {i}: s={int(obs[i]):>2} -> {int(nxt[i]):>2}  F = {f[i]:+.2f}"
            print(f"{line}  {note}".rstrip())
        if "episode_reward_terms" in info:
            done = info["_episode_reward_terms"]
            sums = info["episode_reward_terms"]["shaping"]
            print(f"  step {t}: undiscounted episode sums of F (info): {np.round(sums[done], 2)}")
        prev_done = terminated | truncated
        obs = nxt
    return bool(ok)


def main() -> int:
    print(f"Phi = -d, 0 at terminal states; gamma = {GAMMA}")
    print("1. termination (walk to the goal 15): Phi(s') = 0 on the last step")
    ok = episode([RIGHT, RIGHT, DOWN, DOWN, DOWN, RIGHT], max_steps=100)
    print("   termination in a hole (state 5) is the same rule: Phi(hole) = 0")
    ok &= episode([RIGHT, DOWN], max_steps=100)
    print("2. truncation (time limit of 3 steps): Phi(s') of the real final observation")
    ok &= episode([RIGHT, RIGHT, DOWN], max_steps=3)
    print("3. Gymnasium vector env, NEXT_STEP autoreset")
    ok &= vector()
    print("claim holds: every F and every telescoping sum is exact" if ok else "CLAIM FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
