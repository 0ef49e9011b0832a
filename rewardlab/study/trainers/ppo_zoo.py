"""rl-zoo3's tuned PPO hyperparameters (Raffin, 2020) for two classic-control tasks, in the
``"ppo"`` trainer's names, and their translation to SB3 ``PPO`` keyword arguments.

rl-zoo3 ``hyperparams/ppo.yml`` (``lin_x`` is a linear decay from ``x`` to 0; the Pendulum entry
uses gSDE there, which the ``"ppo"`` trainer does not offer, so both sides run without it)::

    CartPole-v1: n_envs 8, n_timesteps 1e5, n_steps 32, batch_size 256, gae_lambda 0.8,
                 gamma 0.98, n_epochs 20, ent_coef 0.0, learning_rate lin_1e-3, clip_range lin_0.2
    Pendulum-v1: n_envs 4, n_timesteps 1e5, n_steps 1024, gae_lambda 0.95, gamma 0.9,
                 n_epochs 10, ent_coef 0.0, learning_rate 1e-3, clip_range 0.2

Example:
    >>> hp, gamma, budget = ZOO["CartPole-v1"]
    >>> sorted(sb3_kwargs(hp))[:3], gamma, budget
    (['algo', 'batch_size', 'clip_range'], 0.98, 100000)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = ["ZOO", "sb3_kwargs"]

#: ``env id -> (ppo hyperparameters, gamma, budget)``.
ZOO: dict[str, tuple[dict[str, Any], float, int]] = {
    "CartPole-v1": (
        {
            "n_envs": 8,
            "n_steps": 32,
            "batch_size": 256,
            "gae_lambda": 0.8,
            "n_epochs": 20,
            "ent_coef": 0.0,
            "learning_rate": 1e-3,
            "learning_rate_schedule": "linear",
            "clip_range": 0.2,
            "clip_range_schedule": "linear",
        },
        0.98,
        100_000,
    ),
    "Pendulum-v1": (
        {
            "n_envs": 4,
            "n_steps": 1024,
            "batch_size": 64,
            "gae_lambda": 0.95,
            "n_epochs": 10,
            "ent_coef": 0.0,
            "learning_rate": 1e-3,
            "clip_range": 0.2,
        },
        0.9,
        100_000,
    ),
}


def _linear(value: float) -> Callable[[float], float]:
    def schedule(progress_remaining: float) -> float:
        return progress_remaining * value

    return schedule


def sb3_kwargs(hp: dict[str, Any]) -> dict[str, Any]:
    """The ``"sb3"`` trainer's hyperparameters (``algo = "PPO"``) equal to ``"ppo"``'s ``hp``.

    Schedules become SB3 callables of the remaining progress; ``net_arch``/``activation``/
    ``ortho_init``/``log_std_init`` go to ``policy_kwargs``; ``n_envs`` and ``device`` stay keys
    of the ``"sb3"`` trainer.
    """
    hp = dict(hp)
    out: dict[str, Any] = {"algo": "PPO"}
    lr_kind = hp.pop("learning_rate_schedule", "constant")
    clip_kind = hp.pop("clip_range_schedule", "constant")
    policy: dict[str, Any] = {}
    if "net_arch" in hp:
        arch = list(hp.pop("net_arch"))
        policy["net_arch"] = {"pi": arch, "vf": arch}
    if "activation" in hp:
        import torch

        policy["activation_fn"] = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}[
            hp.pop("activation")
        ]
    for key in ("ortho_init", "log_std_init"):
        if key in hp:
            policy[key] = hp.pop(key)
    hp.pop("threads", None)
    for key, kind in (("learning_rate", lr_kind), ("clip_range", clip_kind)):
        if key in hp and kind == "linear":
            hp[key] = _linear(float(hp[key]))
    out.update(hp)
    if policy:
        out["policy_kwargs"] = policy
    return out
