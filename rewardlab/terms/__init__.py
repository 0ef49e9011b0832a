"""Built-in reward terms. Each maps a batch of transitions to one float per env.

| term | formula |
|---|---|
| ``EnvReward`` | the env's own reward |
| ``SuccessBonus`` | ``bonus · 1[success]`` from an ``info`` key or a predicate |
| ``PotentialShaping`` | ``γ·Φ(s') − Φ(s)``, Φ(terminal) = 0 (also ``rl.PotentialShaping``) |
| ``ActionCost`` | ``−scale · ‖a‖²`` |
| ``ActionSmoothness`` | ``−scale · ‖a_t − a_{t−1}‖²`` (non-Markovian) |
| ``SafetyPenalty`` | ``−scale · max(0, margin − clearance)`` |
| ``RegionPenalty`` | ``−penalty · 1[position outside box]`` |
| ``ForwardProgress`` | ``scale · (x(s') − x(s)) / dt`` |
| ``AliveBonus`` | ``bonus · 1[healthy]`` |
| ``TableReward`` | ``R[s]``, ``R[s, a]`` or ``R[s, a, s']`` |
| ``ProgressBonus`` | ``bonus · 1[d(s') < d(s)]`` — NOT potential-based (hackable) |
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.shaping.potential_shaping import PotentialShaping
    from rewardlab.terms.auxiliary import (
        ActionCost,
        ActionSmoothness,
        AliveBonus,
        ForwardProgress,
        ProgressBonus,
        RegionPenalty,
        SafetyPenalty,
    )
    from rewardlab.terms.base import FunctionTerm, Term
    from rewardlab.terms.task import EnvReward, SuccessBonus, TableReward

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "ActionCost",
    "ActionSmoothness",
    "AliveBonus",
    "EnvReward",
    "ForwardProgress",
    "FunctionTerm",
    "PotentialShaping",
    "ProgressBonus",
    "RegionPenalty",
    "SafetyPenalty",
    "SuccessBonus",
    "TableReward",
    "Term",
]
