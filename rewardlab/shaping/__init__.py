"""Potential-based shaping and the potentials it uses."""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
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
    "NegativeDistance",
    "Potential",
    "PotentialShaping",
    "StatePotential",
    "TablePotential",
    "TimePotential",
    "as_potential",
    "shaping_reward",
]
