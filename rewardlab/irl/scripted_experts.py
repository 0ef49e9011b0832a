"""Scripted experts for two classic-control tasks, their true rewards in observation terms, and a
recorder of demonstrations.

* :func:`pendulum_expert` (Pendulum-v1, ``obs = (cos θ, sin θ, θ̇)``, θ = 0 upright): energy
  pumping then a PD balance. With ``θ̈ = 15 sin θ + 3u`` (g = 10, m = l = 1) the energy
  ``E = ½θ̇² + 15(cos θ − 1)`` is 0 upright at rest and ``dE/dt = 3uθ̇``, so far from the top it
  pushes ``u = 2·sign(θ̇)`` while ``E < 0`` (and brakes when ``E > 0``); within 0.5 rad of the
  top it balances with ``u = −(12θ + 2.5θ̇)``, clipped to ±2.
* :func:`mountain_car_expert` (MountainCarContinuous-v0, ``obs = (x, ẋ)``): push along the
  velocity, ``a = sign(ẋ)`` (``+1`` at rest).
* :func:`pendulum_reward` / :func:`mountain_car_reward`: the envs' rewards as vectorized
  ``R(s, a, s')`` of observations (for sampled EPIC).
* :func:`record_demos`: roll a policy out and keep the transitions as
  :class:`~rewardlab.irl.TransitionDemos`, terminations and rewards included.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rewardlab.irl.demos_continuous import TransitionDemos

__all__ = [
    "mountain_car_expert",
    "mountain_car_reward",
    "pendulum_expert",
    "pendulum_reward",
    "record_demos",
]


def pendulum_expert(obs: Any) -> np.ndarray:
    """Energy swing-up + PD balance for Pendulum-v1 (module docstring); ``(3,) → (1,)``.

    Example:
        >>> pendulum_expert(np.array([1.0, 0.0, 0.0])).tolist()   # upright at rest: no torque
        [0.0]
    """
    c, s, w = (float(v) for v in np.asarray(obs, dtype=np.float64).reshape(3))
    th = np.arctan2(s, c)
    if abs(th) < 0.5:
        u = -(12.0 * th + 2.5 * w)
    else:
        energy = 0.5 * w * w + 15.0 * (c - 1.0)
        direction = 1.0 if w >= 0 else -1.0
        u = 2.0 * direction if energy < 0 else -0.5 * direction
    return np.array([float(np.clip(u, -2.0, 2.0))], dtype=np.float32)


def mountain_car_expert(obs: Any) -> np.ndarray:
    """``a = sign(ẋ)`` (``+1`` at rest) for MountainCarContinuous-v0; ``(2,) → (1,)``."""
    v = float(np.asarray(obs, dtype=np.float64).reshape(2)[1])
    return np.array([1.0 if v >= 0 else -1.0], dtype=np.float32)


def pendulum_reward(s: Any, a: Any, s2: Any) -> np.ndarray:
    """Pendulum-v1's reward ``−(θ² + 0.1θ̇² + 0.001u²)`` of ``s_t``, with ``u`` clipped to ±2."""
    s = np.asarray(s, dtype=np.float64)
    u = np.clip(np.asarray(a, dtype=np.float64).reshape(s.shape[0], -1)[:, 0], -2.0, 2.0)
    th = np.arctan2(s[:, 1], s[:, 0])
    return -(th * th + 0.1 * s[:, 2] ** 2 + 0.001 * u * u)


def mountain_car_reward(s: Any, a: Any, s2: Any) -> np.ndarray:
    """MountainCarContinuous-v0's reward ``100·[x' ≥ 0.45 and ẋ' ≥ 0] − 0.1a²`` (a clipped)."""
    s2 = np.asarray(s2, dtype=np.float64)
    u = np.clip(np.asarray(a, dtype=np.float64).reshape(s2.shape[0], -1)[:, 0], -1.0, 1.0)
    goal = (s2[:, 0] >= 0.45) & (s2[:, 1] >= 0.0)
    return 100.0 * goal - 0.1 * u * u


def record_demos(
    env: Any,
    policy: Callable[[Any], Any],
    episodes: int,
    *,
    seed: int = 0,
    max_steps: int | None = None,
) -> TransitionDemos:
    """Roll ``policy(obs) -> action`` out for ``episodes`` episodes (reset seeds ``seed + i``).

    ``env`` is a Gymnasium id or an env; ``max_steps`` cuts an episode (recorded as truncated).
    Terminations and the env's rewards are kept.

    Example:
        >>> d = record_demos("Pendulum-v1", pendulum_expert, 2, seed=0)
        >>> d.n_episodes, len(d), bool(d.terminated.any())
        (2, 400, False)
    """
    import gymnasium as gym

    own = isinstance(env, str)
    e = gym.make(env) if own else env
    obs_l, act_l, next_l, term_l, rew_l, lens = [], [], [], [], [], []
    try:
        for i in range(int(episodes)):
            o, _ = e.reset(seed=int(seed) + i)
            steps = 0
            while True:
                a = policy(o)
                o2, r, te, tr, _ = e.step(a)
                obs_l.append(np.asarray(o, np.float64).reshape(-1))
                act_l.append(np.asarray(a, np.float64).reshape(-1))
                next_l.append(np.asarray(o2, np.float64).reshape(-1))
                term_l.append(bool(te))
                rew_l.append(float(r))
                steps += 1
                o = o2
                if te or tr or (max_steps is not None and steps >= max_steps):
                    break
            lens.append(steps)
    finally:
        if own:
            e.close()
    label = env if isinstance(env, str) else type(env).__name__
    return TransitionDemos(
        np.array(obs_l),
        np.array(act_l),
        lengths=np.array(lens, dtype=np.int64),
        next_observations=np.array(next_l),
        terminations=np.array(term_l),
        rewards=np.array(rew_l),
        source=f"recorded demos ({label}, {getattr(policy, '__name__', 'policy')})",
    )
