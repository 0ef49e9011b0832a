"""Exact verification of rewards on tabular MDPs.

- :func:`invariance`: prove or refute that a shaping (a potential Φ or any ``F(s,a,s')``) keeps
  the optimal policies: identity error ``max |Q_shaped − (Q − Φ)|``, changed states, regret,
  positive-shaping cycles, non-zero terminal potentials.
- :func:`advice_invariance`: the same for look-ahead advice with a state–action potential
  ``Φ(s, a)``: the identity ``Q_shaped = Q* − Φ``, and that the *corrected* greedy policy
  ``argmax (Q_shaped + Φ)`` is the original optimal one (the uncorrected one can differ).
- :func:`fit_potential`: "is my shaping potential-based?" from sampled ``F(s,a,s')``.
- :func:`hackability`: the true value of a proxy reward's optimal policies, and the regret.

The EPIC distance between rewards is :func:`rewardlab.epic_distance`.

Example:
    >>> import numpy as np
    >>> import rewardlab as rl
    >>> mdp = rl.mdp.gridworld(["S...G"], gamma=0.9)
    >>> rl.verify.invariance(mdp, potential=-np.array([4.0, 3, 2, 1, 0])).invariant
    True
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import callable_package, lazy_exports

if TYPE_CHECKING:
    from rewardlab.verify.advice import (
        AdviceReport,
        advice_invariance,
        shaped_policy_q,
        shaped_q_iteration,
    )
    from rewardlab.verify.fit import PotentialFit, fit_potential
    from rewardlab.verify.hackability import HackabilityReport, hackability
    from rewardlab.verify.invariance import Cycle, InvarianceReport, StateChange, invariance

__getattr__, __dir__ = lazy_exports(__name__, __file__)
callable_package(__name__, "invariance")  # rl.verify(mdp, potential=...) runs invariance

__all__ = [
    "AdviceReport",
    "Cycle",
    "HackabilityReport",
    "InvarianceReport",
    "PotentialFit",
    "StateChange",
    "advice_invariance",
    "fit_potential",
    "hackability",
    "invariance",
    "shaped_policy_q",
    "shaped_q_iteration",
]
