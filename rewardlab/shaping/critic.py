"""A state potential from a learned value function: ``Φ(s) = V(s)``.

A good value estimate is the textbook potential: with ``Φ = V^π`` the shaped reward
``r + γV(s') − V(s)`` is the TD error, whose expectation under π is 0, so the shaped task is
"collect more than π would". Shaping with any potential keeps the optimal policy
(Ng, Harada & Russell, 1999), so this is safe *as shaping*; what it buys depends on where the
critic comes from.

Warning:
    A critic trained under the **same** reward the shaping is added to makes the shaping
    circular — above all the learner's own critic, trained on the shaped reward while it learns:
    the learner's estimate is fed back as reward, its errors are rewarded, and a critic that keeps
    training moves the potential (dynamic shaping, Devlin & Kudenko 2012: invariant only if each
    state keeps the potential it was given when reached, which
    :class:`~rewardlab.shaping.PotentialShaping` does within an episode). Use a separate critic,
    trained before on the unshaped task reward (``Φ ≈ V*`` is the ideal potential) or on another
    task, and freeze it. :func:`potential_from_critic` warns
    (``rewardlab.errors.RewardlabWarning``, a ``UserWarning``) unless ``warn=False``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from rewardlab.errors import InvalidParameterError, RewardlabWarning, TermShapeError
from rewardlab.shaping.potentials import StatePotential

__all__ = ["CriticPotential", "potential_from_critic"]

CIRCULAR_WARNING = (
    "potential_from_critic: a critic trained under the same reward the shaping is added to (above "
    "all the learner's own critic, trained on the shaped reward) makes the shaping circular: its "
    "value errors are paid back as reward, and a critic that keeps training moves the potential. "
    "Use a separate critic, trained before on the unshaped task reward or another task, and "
    "frozen; pass warn=False once you have checked this."
)


class CriticPotential(StatePotential):
    """``Φ(s) = V(s)`` as a state potential: float64 ``(N,)`` over a batch of observations."""

    def __init__(self, fn: Callable[[Any], Any], source: str) -> None:
        super().__init__(fn)
        self.source = source

    def __call__(self, obs: Any, t: np.ndarray) -> Any:
        return self.fn(obs)

    def __repr__(self) -> str:
        return f"CriticPotential({self.source})"


def _sb3_value_fn(model: Any) -> tuple[Callable[[Any], np.ndarray], str]:
    policy = model.policy
    import torch

    name = type(model).__name__
    if hasattr(policy, "predict_values"):  # PPO, A2C: V(s) from the critic head

        def values(obs: Any) -> np.ndarray:
            tensor, _ = policy.obs_to_tensor(obs)
            with torch.no_grad():
                v = policy.predict_values(tensor)
            return v.detach().cpu().numpy().reshape(-1).astype(np.float64)

        return values, f"{name}.policy.predict_values"
    if hasattr(policy, "q_net"):  # DQN: V*(s) = max_a Q(s, a)

        def values(obs: Any) -> np.ndarray:
            tensor, _ = policy.obs_to_tensor(obs)
            with torch.no_grad():
                q = policy.q_net(tensor)
            return q.max(dim=1).values.cpu().numpy().astype(np.float64)

        return values, f"max_a {name}.policy.q_net"
    raise InvalidParameterError(
        f"potential_from_critic: {name} has no state-value critic. PPO/A2C give V(s) "
        "(policy.predict_values) and DQN max_a Q(s, a); SAC and TD3 learn Q(s, a) only, and "
        "V(s) = E_{a~π}[Q(s, a)] (minus α·log π for SAC) is not min Q at one action. Pass a "
        "callable obs -> (N,) instead if you accept an approximation, e.g. min over the twin "
        "critics at the policy's deterministic action."
    )


def potential_from_critic(model: Any, *, warn: bool = True) -> CriticPotential:
    """``Φ(s) = V(s)`` from a Stable-Baselines3 model's critic or any value function.

    Args:
        model: an SB3 PPO/A2C model (``Φ = model.policy.predict_values`` on
            ``model.policy.obs_to_tensor(obs)``, SB3's own preprocessing), an SB3 DQN
            (``Φ = max_a Q(s, a)``), or a callable ``obs -> (N,)`` over a batch of
            observations with a leading env axis. SAC/TD3 are refused (see the error).
        warn: issue the circularity warning (see the module docstring).

    Returns:
        A :class:`CriticPotential` for :class:`~rewardlab.shaping.PotentialShaping`; it returns
        float64 ``(N,)`` and raises :class:`~rewardlab.errors.TermShapeError` on another shape.
    """
    if hasattr(model, "policy") and hasattr(model, "observation_space"):
        fn, source = _sb3_value_fn(model)
    elif callable(model):
        fn, source = model, getattr(model, "__qualname__", type(model).__name__)
    else:
        raise InvalidParameterError(
            f"potential_from_critic: expected an SB3 model (PPO, A2C, DQN) or a callable "
            f"obs -> (N,), got {type(model).__name__} ({model!r})."
        )
    if warn:
        warnings.warn(CIRCULAR_WARNING, RewardlabWarning, stacklevel=2)

    def phi(obs: Any) -> np.ndarray:
        v = np.asarray(fn(obs), dtype=np.float64)
        first = next(iter(obs.values())) if isinstance(obs, dict) else obs
        n = len(first)
        if v.shape != (n,):
            raise TermShapeError(
                f"potential_from_critic: the value function {source} returned shape {v.shape} for "
                f"a batch of {n} observations; expected ({n},)."
            )
        return v

    return CriticPotential(phi, source)
