"""Potential-based shaping, look-ahead advice, and the potentials they use."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.shaping.advice import (
        LookAheadAdvice,
        StateActionPotential,
        StateActionTable,
        advice_reward,
        as_state_action_potential,
        corrected_greedy,
    )
    from rewardlab.shaping.critic import potential_from_critic
    from rewardlab.shaping.potential_shaping import PotentialShaping, shaping_reward
    from rewardlab.shaping.potentials import (
        NegativeDistance,
        Potential,
        StatePotential,
        TablePotential,
        TimePotential,
        as_potential,
    )

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "LookAheadAdvice",
    "NegativeDistance",
    "Potential",
    "PotentialShaping",
    "StateActionPotential",
    "StateActionTable",
    "StatePotential",
    "TablePotential",
    "TimePotential",
    "advice_reward",
    "as_potential",
    "as_state_action_potential",
    "corrected_greedy",
    "potential_from_critic",
    "shaping_reward",
]
