"""How good is a learned reward? Compare it with the true reward on the same MDP.

Three views, because none suffices alone:

* **EPIC distance** (Gleave et al. 2021) between the learned and the true reward: 0 when they
  differ only by potential shaping and positive scaling (then every MDP with these dynamics has
  the same optimal policies), up to 1 for opposite rewards. It judges the reward, not one policy.
* **True returns**: the true discounted return of the policy that is *optimal* for the learned
  reward (what an RL agent trained on it would do), of the learned *soft*-optimal policy (IRL's
  model of the expert), of the expert (from its occupancy) and of the truly optimal policy.
* **Fit**: the occupancy gap ``max_s |D_π − D_E|`` and the feature-expectation gap
  ``‖μ_π − μ_E‖∞`` that IRL minimized.

The learning curve repeats EPIC and the learned-optimal return over training snapshots.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rewardlab.epic import epic_distance
from rewardlab.errors import InvalidParameterError
from rewardlab.irl.kernel import Dynamics
from rewardlab.irl.objective import effective_reward, transition_reward
from rewardlab.mdp.solvers import value_iteration
from rewardlab.mdp.tabular import TabularMDP

if TYPE_CHECKING:
    from rewardlab.irl.result import IRLResult

__all__ = ["Evaluation", "evaluate"]

FloatArray = NDArray[np.float64]

#: Largest ``S·A·S`` for which the exact (tabular) EPIC distance is computed.
EPIC_MAX_ENTRIES = 1 << 24


@dataclass(frozen=True)
class Evaluation:
    """The learned reward measured against the true one (see the module doc).

    Attributes:
        epic: EPIC distance learned ↔ true (``nan`` if not computable: a constant reward, or
            ``S·A·S`` above ``EPIC_MAX_ENTRIES``; ``notes`` says which).
        learned_return: true return of the policy optimal for the learned reward.
        learned_soft_return: true return of the learned soft-optimal policy.
        expert_return: true return of the expert (``nan`` when only its state occupancy is known
            and the true reward depends on the action).
        optimal_return: the best true return.
        return_gap: ``expert_return − learned_return``.
        regret: ``optimal_return − learned_return`` (≥ 0 up to solver tolerance).
        occupancy_gap: ``max_s |D_π(s) − D_E(s)|`` (non-terminal states).
        feature_gap: ``‖μ_π − μ_E‖∞``.
        curve: learning curve arrays keyed ``iteration``, ``epic``, ``learned_return``,
            ``occupancy_gap``, ``feature_gap``.
        notes: caveats.
    """

    epic: float
    learned_return: float
    learned_soft_return: float
    expert_return: float
    optimal_return: float
    return_gap: float
    regret: float
    occupancy_gap: float
    feature_gap: float
    curve: dict[str, NDArray[Any]] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict (``nan`` becomes ``None``)."""

        def clean(v: float) -> float | None:
            return None if not math.isfinite(v) else float(v)

        out: dict[str, Any] = {
            k: clean(getattr(self, k))
            for k in (
                "epic",
                "learned_return",
                "learned_soft_return",
                "expert_return",
                "optimal_return",
                "return_gap",
                "regret",
                "occupancy_gap",
                "feature_gap",
            )
        }
        out["curve"] = {k: [clean(float(x)) for x in v] for k, v in self.curve.items()}
        out["notes"] = list(self.notes)
        return out

    def summary(self) -> str:
        """A few lines for a terminal."""
        return "\n".join(
            [
                f"  EPIC distance to the true reward: {self.epic:.4g}",
                f"  true return: learned-optimal {self.learned_return:.6g}, learned-soft "
                f"{self.learned_soft_return:.6g}, expert {self.expert_return:.6g}, optimal "
                f"{self.optimal_return:.6g}",
                f"  return gap (expert − learned) {self.return_gap:.4g}, regret {self.regret:.4g}",
                f"  occupancy gap {self.occupancy_gap:.4g}, feature-expectation gap "
                f"{self.feature_gap:.4g}",
                *[f"  note: {n}" for n in self.notes],
            ]
        )


def _true_tables(mdp: TabularMDP, true_reward: ArrayLike | None) -> tuple[FloatArray, Any]:
    """(expected r(s, a) (S, A), the reward for EPIC: (S, A, S) or (S, A))."""
    if true_reward is None:
        m = mdp
    else:
        r = np.asarray(true_reward, dtype=np.float64)
        if r.shape == (mdp.n_states,):
            r = np.repeat(r[:, None], mdp.n_actions, axis=1)
        try:
            m = mdp.with_reward(r)
        except InvalidParameterError as exc:
            raise InvalidParameterError(
                f"evaluate: true_reward must be (S,), (S, A) or (S, A, S) for this MDP: {exc}"
            ) from exc
    big = mdp.n_states * mdp.n_actions * mdp.n_states > EPIC_MAX_ENTRIES
    epic_table = m.expected_reward if (big or not m.has_transition_reward) else m.dense_reward()
    return np.asarray(m.expected_reward), epic_table


def _epic(learned_sa: FloatArray, true_table: Any, gamma: float, coverage: Any) -> float:
    if learned_sa.shape[0] ** 2 * learned_sa.shape[1] > EPIC_MAX_ENTRIES:
        return math.nan
    if learned_sa.ndim == 3 and np.ndim(true_table) == 2:
        true_table = np.broadcast_to(np.asarray(true_table)[:, :, None], learned_sa.shape)
    elif learned_sa.ndim == 2 and np.ndim(true_table) == 3:
        learned_sa = np.broadcast_to(learned_sa[:, :, None], np.shape(true_table))
    try:
        return float(epic_distance(learned_sa, true_table, gamma, coverage=coverage))
    except InvalidParameterError:
        return math.nan  # a reward that canonicalizes to a constant: correlation undefined


def _optimal_policy(dyn: Dynamics, mdp: TabularMDP, r_sa: FloatArray, horizon: int | None) -> Any:
    if horizon is not None:
        return dyn.hard_backward(r_sa, horizon)
    res = value_iteration(mdp.with_reward(r_sa))
    table = np.zeros((mdp.n_states, mdp.n_actions))
    table[np.arange(mdp.n_states), res.policy] = 1.0
    return table


def _return(
    dyn: Dynamics, pi: FloatArray, horizon: int | None, mu: FloatArray, r: FloatArray
) -> float:
    if horizon is None:
        d_sa = dyn.visitation_infinite(pi, mu)[:, None] * pi
    else:
        d, _ = dyn.visitation(pi, horizon, mu)
        d_sa = dyn.state_action(d, pi, horizon)
    return float(np.sum(d_sa * r))


def evaluate(
    result: IRLResult,
    true_reward: ArrayLike | None = None,
    *,
    curve_points: int = 20,
    epic_coverage: ArrayLike | str | None = "transitions",
) -> Evaluation:
    """Evaluate an :class:`~rewardlab.irl.IRLResult` against ``true_reward``.

    Args:
        result: the IRL result.
        true_reward: ``(S,)``, ``(S, A)`` or ``(S, A, S)``; ``None`` uses the MDP's own reward.
        curve_points: at most this many training snapshots on the learning curve (0: none).
        epic_coverage: EPIC's coverage distribution: ``"transitions"`` (the default: the
            MDP's possible transitions, ``P(s'|s,a)`` for uniform non-terminal ``s`` and ``a``;
            impossible ``(s, a, s')`` carry no weight), ``None`` (uniform over all
            ``(s, a, s')``), ``(S,)`` state weights or ``(S, A, S)`` weights.

    Returns are discounted sums over the IRL horizon from ``result.initial``. The learned reward
    is compared as ``R(s, a, s')`` (the entry rewards of terminal states included, see
    :func:`rewardlab.irl.objective.effective_reward`).
    """
    mdp, h = result.mdp, result.horizon
    dyn = Dynamics(mdp)
    r_true, epic_true = _true_tables(mdp, true_reward)
    notes: list[str] = []
    mu = result.initial

    has_term = bool(mdp.terminal.any())
    small = mdp.n_states**2 * mdp.n_actions <= EPIC_MAX_ENTRIES

    def for_epic(r: FloatArray) -> FloatArray:
        return transition_reward(mdp, r) if has_term and small else effective_reward(mdp, r)

    if isinstance(epic_coverage, str):
        if epic_coverage != "transitions":
            raise InvalidParameterError(
                f"evaluate: epic_coverage must be 'transitions', None or an array, got "
                f"{epic_coverage!r}."
            )
        epic_coverage = mdp.dense_transitions() * (~mdp.terminal)[:, None, None] if small else None
    learned_sa = effective_reward(mdp, result.reward)
    epic = _epic(for_epic(result.reward), epic_true, mdp.gamma, epic_coverage)
    if math.isnan(epic):
        if mdp.n_states**2 * mdp.n_actions > EPIC_MAX_ENTRIES:
            notes.append(f"EPIC skipped: S·A·S exceeds {EPIC_MAX_ENTRIES} entries")
        else:
            notes.append("EPIC undefined: one of the rewards is equivalent to a constant")
    learned_return = _return(dyn, _optimal_policy(dyn, mdp, learned_sa, h), h, mu, r_true)
    soft_return = _return(dyn, result.policy, h, mu, r_true)
    optimal_return = _return(dyn, _optimal_policy(dyn, mdp, r_true, h), h, mu, r_true)
    if result.expert_state_action is not None:
        expert_return = float(np.sum(result.expert_state_action * r_true))
    elif np.allclose(r_true, r_true[:, :1]):
        expert_return = float(result.expert_occupancy @ r_true[:, 0])
    else:
        expert_return = math.nan
        notes.append("expert return unknown: only its state occupancy is known")
    hist = result.history
    curve: dict[str, NDArray[Any]] = {}
    if curve_points > 0:
        snaps = hist.snapshot_iterations
        pick = np.unique(np.linspace(0, snaps.size - 1, min(curve_points, snaps.size)).round())
        idx = pick.astype(np.int64)
        its = snaps[idx]
        epics, rets = [], []
        for j in idx:
            r_k = effective_reward(mdp, hist.snapshot_rewards[j])
            epics.append(
                _epic(for_epic(hist.snapshot_rewards[j]), epic_true, mdp.gamma, epic_coverage)
            )
            rets.append(_return(dyn, _optimal_policy(dyn, mdp, r_k, h), h, mu, r_true))
        curve = {
            "iteration": its,
            "epic": np.asarray(epics),
            "learned_return": np.asarray(rets),
            "occupancy_gap": hist.occupancy_gap[its],
            "feature_gap": hist.feature_gap[its],
        }
    return Evaluation(
        epic=epic,
        learned_return=learned_return,
        learned_soft_return=soft_return,
        expert_return=expert_return,
        optimal_return=optimal_return,
        return_gap=expert_return - learned_return,
        regret=optimal_return - learned_return,
        occupancy_gap=result.occupancy_gap,
        feature_gap=result.feature_gap,
        curve=curve,
        notes=tuple(notes),
    )
