"""Inverse RL: learn a reward from demonstrations, measure it against the truth, use it as a term.

Maximum-entropy (Ziebart, Maas, Bagnell & Dey 2008) and maximum-causal-entropy (Ziebart, Bagnell
& Dey 2010) IRL on tabular MDPs, exact: soft value iteration and occupancy measures are computed,
not sampled, on sparse transitions, for a finite horizon or the discounted infinite horizon.

MaxEnt IRL is maximum likelihood: the expert is the soft-optimal policy of ``r_θ``, and
``θ`` minimizes ``f(θ) = log Z(θ) − θ·μ_E`` (+ L2), where ``log Z = E_{s0}[V_0^soft]`` is the
partition function. The gradient is ``μ_π − μ_E``: the likelihood rises along expert feature
expectations minus learner feature expectations. A loss of "agent return − expert return"
without the normalizer ``log Z`` is linear in ``r`` and unbounded below — not an objective.

- Forward passes: :func:`soft_value_iteration` (that of :mod:`rewardlab.mdp`) → ``V, Q, π``;
  :func:`visitation` → ``D, D_disc`` (terminal states absorbing; :func:`rewardlab.mdp.occupancy`
  drops the mass that reached them);
  :func:`state_action_occupancy`, :func:`feature_expectations`.
- Learning: :func:`maxent` (L-BFGS or Adam, L2, linear or small MLP reward) → :class:`IRLResult`.
- Demonstrations: :class:`Demonstrations` (arrays, ``.npz``, Minari), :func:`rollouts`.
- Evaluation: :meth:`IRLResult.evaluate` → :class:`Evaluation` (EPIC distance, true returns of the
  learned-optimal, learned-soft, expert and optimal policies, gaps, a learning curve).
- Use: :meth:`IRLResult.term` (a :class:`~rewardlab.terms.TableReward` or
  :class:`FeatureReward`), :meth:`IRLResult.save` / :func:`load_reward_term`,
  :meth:`IRLResult.save_table` (``.npy`` for a TOML ``table_reward``).
- CLI: ``rewardlab irl --env FrozenLake-v1 --demos demos.npz --out DIR``.
- Continuous tasks: adversarial IRL, :func:`airl` (Fu, Luo & Levine 2018; a state reward ``g``
  and a potential ``h``, the policy by the batched PPO engine) on :class:`TransitionDemos`
  (``.npz`` or Minari), :func:`evaluate_airl` (true returns of AIRL's policy and of a policy
  retrained from scratch on ``g``, normalized; sampled EPIC), :class:`AIRLReward` (``g`` as a
  term, ``h`` as ``rl.PotentialShaping``; :func:`load_airl_reward`). CLI:
  ``rewardlab irl --algo airl --env Pendulum-v1 --demos demos.npz --out DIR``.

Example:
    >>> import numpy as np
    >>> import rewardlab as rl
    >>> mdp = rl.mdp.gridworld(["S...", "....", "...G"], gamma=0.95)
    >>> expert = rl.mdp.value_iteration(mdp).policy
    >>> demos = rl.irl.rollouts(mdp, expert, 50, horizon=10, seed=0)
    >>> res = rl.irl.maxent(mdp, None, demos, horizon=10)
    >>> ev = res.evaluate()
    >>> res.converged, ev.learned_return == ev.optimal_return
    (True, True)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from rewardlab.lazy import lazy_exports

if TYPE_CHECKING:
    from rewardlab.irl.adversarial import AIRLConfig, AIRLResult, airl
    from rewardlab.irl.airl_eval import AIRLEvaluation, evaluate_airl
    from rewardlab.irl.airl_nets import AIRLReward, load_airl_reward
    from rewardlab.irl.demos import Demonstrations, ExpertOccupancy, rollouts
    from rewardlab.irl.demos_continuous import TransitionDemos
    from rewardlab.irl.evaluate import Evaluation, estimated_expert_policy, evaluate
    from rewardlab.irl.forward import (
        Visitation,
        feature_expectations,
        soft_value_iteration,
        state_action_occupancy,
        visitation,
    )
    from rewardlab.irl.maxent import maxent, onehot_features
    from rewardlab.irl.result import IRLResult, TrainingHistory
    from rewardlab.irl.scripted_experts import record_demos
    from rewardlab.irl.term import FeatureReward, load_reward_term, save_reward_term

# Names before 0.2 (see CHANGELOG.md); each warns and forwards to the new name.
__getattr__, __dir__ = lazy_exports(
    __name__,
    __file__,
    renamed={
        "occupancy": "rewardlab.irl.forward:visitation",
        "load_reward": "rewardlab.irl.term:load_reward_term",
        "save_reward": "rewardlab.irl.term:save_reward_term",
    },
)

__all__ = [
    "AIRLConfig",
    "AIRLEvaluation",
    "AIRLResult",
    "AIRLReward",
    "Demonstrations",
    "Evaluation",
    "ExpertOccupancy",
    "FeatureReward",
    "IRLResult",
    "TrainingHistory",
    "TransitionDemos",
    "Visitation",
    "airl",
    "estimated_expert_policy",
    "evaluate",
    "evaluate_airl",
    "feature_expectations",
    "load_airl_reward",
    "load_reward_term",
    "maxent",
    "onehot_features",
    "record_demos",
    "rollouts",
    "save_reward_term",
    "soft_value_iteration",
    "state_action_occupancy",
    "visitation",
]
