"""Built-in reward terms. Each maps a batch of transitions to one float per env.

| term | formula |
|---|---|
| ``EnvReward`` | the env's own reward |
| ``SuccessBonus`` | ``bonus · 1[success]`` from an ``info`` key or a predicate |
| ``ActionCost`` | ``−scale · ‖a‖²`` |
| ``ActionSmoothness`` | ``−scale · ‖a_t − a_{t−1}‖²`` (non-Markovian) |
| ``SafetyPenalty`` | ``−scale · max(0, margin − clearance)`` |
| ``RegionPenalty`` | ``−penalty · 1[position outside box]`` |
| ``ForwardProgress`` | ``scale · (x(s') − x(s)) / dt`` |
| ``AliveBonus`` | ``bonus · 1[healthy]`` |
| ``TableReward`` | ``R[s]``, ``R[s, a]`` or ``R[s, a, s']`` |
| ``ProgressBonus`` | ``bonus · 1[d(s') < d(s)]`` — NOT potential-based (hackable) |

Potential-based shaping ``γ·Φ(s') − Φ(s)`` is a term too, in its own room:
:class:`rewardlab.shaping.PotentialShaping` (also ``rl.PotentialShaping``). ``shaping`` builds on
``terms`` (it imports :mod:`rewardlab.terms.base`), never the reverse, so the two packages import
in any order.
"""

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

__all__ = [
    "ActionCost",
    "ActionSmoothness",
    "AliveBonus",
    "EnvReward",
    "ForwardProgress",
    "FunctionTerm",
    "ProgressBonus",
    "RegionPenalty",
    "SafetyPenalty",
    "SuccessBonus",
    "TableReward",
    "Term",
]


def __getattr__(name: str) -> object:
    # rewardlab.terms.PotentialShaping before 0.2 (CHANGELOG.md): imported on first use, so that
    # importing rewardlab.terms never imports rewardlab.shaping.
    if name == "PotentialShaping":
        import warnings

        from rewardlab.shaping import PotentialShaping

        warnings.warn(
            "rewardlab.terms.PotentialShaping moved to rewardlab.shaping.PotentialShaping "
            "(also rl.PotentialShaping).",
            DeprecationWarning,
            stacklevel=2,
        )
        return PotentialShaping
    raise AttributeError(f"module 'rewardlab.terms' has no attribute {name!r}")
