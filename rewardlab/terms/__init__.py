"""Built-in reward terms. Each maps a batch of transitions to one float per env.

====================  ============================================================
term                  formula
====================  ============================================================
``EnvReward``         the env's own reward
``SuccessBonus``      ``bonus · 1[success]`` from an ``info`` key or a predicate
``ActionCost``        ``−scale · ‖a‖²``
``ActionSmoothness``  ``−scale · ‖a_t − a_{t−1}‖²`` (non-Markovian)
``SafetyPenalty``     ``−scale · max(0, margin − clearance)``
``RegionPenalty``     ``−penalty · 1[position outside box]``
``ForwardProgress``   ``scale · (x(s') − x(s)) / dt``
``AliveBonus``        ``bonus · 1[healthy]``
``TableReward``       ``R[s]``, ``R[s, a]`` or ``R[s, a, s']``
``ProgressBonus``     ``bonus · 1[d(s') < d(s)]`` — NOT potential-based (hackable)
====================  ============================================================

Potential-based shaping ``γ·Φ(s') − Φ(s)`` is a term too, in its own room:
:class:`rewardlab.shaping.PotentialShaping` (also ``rl.PotentialShaping``). ``shaping`` builds on
``terms`` (it imports :mod:`rewardlab.terms.base`), never the reverse, so the two packages import
in any order.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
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

# rewardlab.terms.PotentialShaping before 0.2: terms never imports shaping (CHANGELOG.md).
__getattr__, __dir__ = lazy_exports(
    __name__, __file__, renamed={"PotentialShaping": "rewardlab.shaping:PotentialShaping"}
)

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
