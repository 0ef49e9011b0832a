"""Tabular MDPs and their exact solvers.

- :class:`TabularMDP`: sparse transitions ``P(s'|s,a)`` (CSR ``(S*A, S)``), reward ``R(s,a,s')`` or
  ``r(s,a)``, terminal states, initial distribution, γ; a batched simulator
  (:meth:`TabularMDP.sample_next`).
- Constructors: :func:`from_gymnasium` (FrozenLake, CliffWalking, Taxi), :func:`gridworld` (ASCII
  maps), :func:`random_mdp`; from arrays, call :class:`TabularMDP` directly.
- Solvers: :func:`value_iteration` (ε-optimal stop), :func:`policy_evaluation`,
  :func:`q_values`, :func:`optimal_action_sets`, :func:`soft_value_iteration` and
  :func:`occupancy` (finite or discounted infinite horizon).

Example:
    >>> import rewardlab as rl
    >>> mdp = rl.mdp.gridworld(["S..G"], gamma=0.9)
    >>> res = rl.mdp.value_iteration(mdp)
    >>> res.policy[:3].tolist(), round(float(res.values[0]), 6)  # go right; 0.9**2
    ([2, 2, 2], 0.81)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.mdp.constructors import (
        GRID_ACTIONS,
        from_gymnasium,
        gridworld,
        load_gridworld,
        random_mdp,
    )
    from rewardlab.mdp.soft import Occupancy, SoftValueResult, occupancy, soft_value_iteration
    from rewardlab.mdp.solvers import (
        ValueIterationResult,
        greedy_policy,
        optimal_action_sets,
        policy_evaluation,
        policy_model,
        progress_action_sets,
        q_values,
        value_iteration,
    )
    from rewardlab.mdp.tabular import TabularMDP

__getattr__, __dir__ = lazy_exports(__name__, __file__)

__all__ = [
    "GRID_ACTIONS",
    "Occupancy",
    "SoftValueResult",
    "TabularMDP",
    "ValueIterationResult",
    "from_gymnasium",
    "greedy_policy",
    "gridworld",
    "load_gridworld",
    "occupancy",
    "optimal_action_sets",
    "policy_evaluation",
    "policy_model",
    "progress_action_sets",
    "q_values",
    "random_mdp",
    "soft_value_iteration",
    "value_iteration",
]
