"""Reward templates for common task families; each returns an :class:`rl.Reward <rewardlab.Reward>`.

Start from one, then read ``info["reward_terms"]`` and validate each term with and without it.

Example:
    >>> import rewardlab as rl
    >>> reward = rl.templates.goal_reaching(position=[0, 1], goal=[1.0, 1.0], gamma=0.99)
    >>> reward.names, reward.weights["effort"]
    (['success', 'distance', 'effort'], 1.0)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rewardlab.errors import InvalidParameterError
from rewardlab.reward import Reward
from rewardlab.shaping.potential_shaping import PotentialShaping
from rewardlab.shaping.potentials import NegativeDistance
from rewardlab.terms import ActionCost, AliveBonus, ForwardProgress, SuccessBonus, Term

__all__ = ["goal_reaching", "locomotion", "multi_objective"]


def goal_reaching(
    position: Any,
    goal: Any,
    gamma: float,
    *,
    success_key: str = "is_success",
    success_bonus: float = 1.0,
    distance_scale: float = 1.0,
    effort_scale: float | None = 0.01,
    ord: float = 2,
) -> Reward:
    """Sparse success + distance potential-based shaping + a small effort cost.

    ``r = success_bonus·1[info[success_key]] + (γ·Φ(s') − Φ(s)) − effort_scale·‖a‖²`` with
    ``Φ(s) = −distance_scale·‖x(s) − g‖``. The shaping leaves the optimal policy of the
    success + effort reward unchanged (γ must be the learner's); the effort cost does change it,
    on purpose, and should be kept small against the success bonus.

    Args:
        position: extractor of the agent's position (function, index or list of indices).
        goal: a fixed goal array, or an extractor for goals in the observation.
        gamma: the learner's discount.
        success_key: ``info`` key that marks success.
        success_bonus: reward on success.
        distance_scale: scale of the distance potential.
        effort_scale: weight of the effort cost; None for discrete actions (no effort term).
        ord: the distance's norm (1, 2 or inf).
    """
    terms: dict[str, Term] = {
        "success": SuccessBonus(success_key, bonus=success_bonus),
        "distance": PotentialShaping(
            NegativeDistance(position, goal, ord=ord, scale=distance_scale), gamma=gamma
        ),
    }
    if effort_scale is not None:
        terms["effort"] = ActionCost(scale=effort_scale)
    return Reward(terms)


def locomotion(
    position: Any = 0,
    *,
    dt: float = 1.0,
    forward_weight: float = 1.0,
    max_speed: float | None = None,
    alive_bonus: float = 1.0,
    upright: Any = None,
    effort_scale: float | None = 0.001,
) -> Reward:
    """Forward progress + an alive bonus while upright + an effort cost.

    ``r = forward_weight·(x(s') − x(s))/dt + alive_bonus·1[upright(s')] − effort_scale·‖a‖²``
    (MuJoCo-locomotion style). The upright requirement is the alive bonus's predicate: without
    one, "alive" means "not terminated". Set ``max_speed`` to bound the progress term (the
    linter flags an unbounded progress term with no clip).

    Args:
        position: extractor of the forward coordinate.
        dt: simulator time per step (makes the progress a velocity).
        forward_weight: weight of the progress term.
        max_speed: optional bound on ``|x' − x|/dt``.
        alive_bonus: reward per step while upright.
        upright: predicate ``next_obs -> bool (N,)``.
        effort_scale: weight of the effort cost; None for no effort term (discrete actions,
            where ``‖a‖²`` of an action index would charge only the higher-numbered actions;
            add ``ActionCost(costs=[...])`` with a cost per action instead).
    """
    terms: dict[str, Term] = {
        "forward": ForwardProgress(position, dt=dt, max_speed=max_speed),
        "alive": AliveBonus(alive_bonus, healthy=upright),
    }
    if effort_scale is not None:
        terms["effort"] = ActionCost(scale=effort_scale)
    return Reward(terms, weights={"forward": forward_weight})


def multi_objective(objectives: Mapping[str, Any], weights: Mapping[str, float]) -> Reward:
    """Explicitly weighted objectives: ``r = Σ_k w_k · objective_k``.

    Unlike :class:`~rewardlab.Reward`, every objective must have an explicit weight — a trade-off
    between objectives is a decision, and a silent default of 1 hides it.

    Example:
        >>> import rewardlab as rl
        >>> r = rl.templates.multi_objective({"task": rl.terms.EnvReward(),
        ...                                   "energy": rl.terms.ActionCost()},
        ...                                  weights={"task": 1.0, "energy": 0.05})
        >>> r.weights
        {'task': 1.0, 'energy': 0.05}
    """
    missing = [k for k in objectives if k not in weights]
    if missing:
        raise InvalidParameterError(
            f"multi_objective: objectives {missing} have no weight; give every objective an "
            f"explicit weight, e.g. weights={{{', '.join(f'{k!r}: 1.0' for k in missing)}}}."
        )
    return Reward(objectives, weights)
