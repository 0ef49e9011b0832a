"""PPO's rollout arithmetic: generalized advantage estimation and per-run action sampling.

GAE (Schulman et al., 2016), per run and sub-env, over a rollout of ``T`` steps::

    δ_t = r_t + γ·(1 − d_t)·V(s_{t+1}) − V(s_t)
    A_t = δ_t + γ·λ·(1 − d_t)·A_{t+1},          A_T = 0
    R_t = A_t + V(s_t)                           (the value target)

where ``d_t`` is 1 when the episode ended at step ``t`` (terminated *or* truncated: the next
observation then belongs to a new episode) and ``V(s_T)`` is the value of the observation after the
last step. ``terminated`` and ``truncated`` are not merged before this point: on truncation the
reward already holds ``γ·V(s_final)`` of the real final observation (SB3's bootstrap on
``TimeLimit.truncated``; Pardo et al., 2018), on termination nothing is added.

Sampling uses each run's own counter-based stream (:mod:`~rewardlab.study.trainers.rng`), so a
run's actions do not depend on the other runs of its batch: a categorical action is the inverse
CDF at ``u``, ``a = #{b : Σ_{c ≤ b} π_c ≤ u}`` (capped at ``A − 1``); a Gaussian one is
``μ + σ·z`` with ``z = √(−2 log(1 − u₁))·cos(2π u₂)`` (Box–Muller).

Example:
    >>> import torch
    >>> r = torch.tensor([[[1.0]], [[1.0]]])                # T=2, K=1, n_envs=1
    >>> v = torch.tensor([[[0.5]], [[0.5]]]); d = torch.tensor([[[0.0]], [[1.0]]])
    >>> adv, ret = gae(r, v, torch.tensor([[9.0]]), d, gamma=0.9, lam=1.0)
    >>> [round(x, 4) for x in adv.flatten().tolist()], [round(x, 4) for x in ret.flatten().tolist()]
    ([1.4, 0.5], [1.9, 1.0])
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rewardlab.study.trainers.rng import uniform_block

__all__ = ["gae", "sample_categorical", "sample_gaussian", "stream_uniforms"]


def gae(
    rewards: Any, values: Any, last_values: Any, dones: Any, *, gamma: float, lam: float
) -> tuple[Any, Any]:
    """Advantages and value targets (module docstring); arrays ``(T, K, n_envs)``,
    ``last_values`` ``(K, n_envs)``. Works on torch tensors."""
    import torch

    steps = rewards.shape[0]
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(last_values)
    next_values = last_values
    for t in range(steps - 1, -1, -1):
        keep = 1.0 - dones[t]
        delta = rewards[t] + gamma * keep * next_values - values[t]
        last = delta + gamma * lam * keep * last
        adv[t] = last
        next_values = values[t]
    return adv, adv + values


def stream_uniforms(keys: np.ndarray, counter: int, count: int) -> np.ndarray:
    """``count`` uniforms of each run's stream at ``counter``: shape ``(K, count)``.

    Draw ``n`` of the stream starts at ``counter·count``: each call with a new ``counter`` takes
    a fresh block.
    """
    return uniform_block(keys, int(counter) * int(count), int(count))


def sample_categorical(probs: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Inverse-CDF draws: ``probs`` ``(..., A)``, ``u`` ``(...)`` in [0, 1) → int64 ``(...)``."""
    cdf = np.cumsum(probs, axis=-1)
    a = (cdf <= u[..., None]).sum(-1)
    return np.minimum(a, probs.shape[-1] - 1).astype(np.int64)


def sample_gaussian(mean: np.ndarray, std: np.ndarray, u1: np.ndarray, u2: np.ndarray) -> Any:
    """``μ + σ·z`` with Box–Muller ``z`` from two uniform arrays of ``mean``'s shape."""
    z = np.sqrt(-2.0 * np.log1p(-u1)) * np.cos(2.0 * math.pi * u2)
    return mean + std * z
