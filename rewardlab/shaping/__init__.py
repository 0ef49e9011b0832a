"""Potential-based shaping and the potentials it uses."""

from rewardlab.shaping.potential_shaping import PotentialShaping, shaping_reward
from rewardlab.shaping.potentials import (
    NegativeDistance,
    Potential,
    StatePotential,
    TablePotential,
    TimePotential,
    as_potential,
)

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
