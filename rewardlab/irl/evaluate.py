"""How good is a learned reward? Compare it with the true reward on the same MDP.

Three views, because none suffices alone:

* **EPIC distance** (Gleave et al. 2021) between the learned and the true reward: 0 when they
  differ only by potential shaping and positive scaling (then every MDP with these dynamics has
  the same optimal policies), up to 1 for opposite rewards. It judges the reward, not one policy.
* **True returns**: the true discounted return of the policy that is *optimal* for the learned
  reward (what an RL agent trained on it would do), of the learned *soft*-optimal policy (IRL's
  model of the expert), of the expert and of the truly optimal policy — all four *exact* values
  ``Σ_{t<H} γ^t E[r_t]`` from the same start distribution (``Evaluation.start`` names it), so
  their differences are not sampling noise. The expert's value is that of its policy: given, or
  estimated from the demonstrations (``π_E(a|s) ∝`` their discounted state–action counts), or,
  when the expert was given as an exact occupancy ``ω_E``, ``Σ ω_E·r``. The demonstrations' own
  empirical average return is reported beside it (``expert_demo_return``), never subtracted.
* **Fit**: the occupancy gap ``max_s |ω_π − ω_E|`` and the feature-expectation gap
  ``‖μ_π − μ_E‖∞`` of the same two occupancies (equal for one-hot state features).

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

__all__ = ["Evaluation", "estimated_expert_policy", "evaluate"]

FloatArray = NDArray[np.float64]

#: Largest ``S·A·S`` for which the exact (tabular) EPIC distance is computed.
EPIC_MAX_ENTRIES = 1 << 24


@dataclass(frozen=True)
class Evaluation:
    """The learned reward measured against the true one (see the module doc).

    Attributes:
        epic: EPIC distance learned ↔ true (``nan`` if not computable: a constant reward, or
            ``S·A·S`` above ``EPIC_MAX_ENTRIES``; ``notes`` says which).
        learned_return: exact true return of the policy optimal for the learned reward.
        learned_soft_return: exact true return of the learned soft-optimal policy.
        expert_return: exact true return of the expert (``expert_basis`` says how it is known;
            ``nan`` when only its state occupancy is known and the true reward depends on the
            action).
        optimal_return: the best true return.
        return_gap: ``expert_return − learned_return``: exact value against exact value.
        regret: ``optimal_return − learned_return`` (≥ 0 up to solver tolerance).
        occupancy_gap: ``max_s |ω_π(s) − ω_E(s)|`` over all states (see
            :class:`~rewardlab.irl.TrainingHistory`).
        feature_gap: ``‖μ_π − μ_E‖∞`` of the same occupancies (``= occupancy_gap`` for one-hot
            state features).
        start: the start distribution of every return above, in words.
        expert_basis: how ``expert_return`` was computed, in words.
        expert_demo_return: the demonstrations' empirical discounted return ``Σ ω̂_E(s,a)·r(s,a)``
            (from their own empirical start; ``nan`` when the expert was not given as
            trajectories). A sample average: it differs from ``expert_return`` by sampling noise.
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
    start: str = ""
    expert_basis: str = ""
    expert_demo_return: float = math.nan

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
                "expert_demo_return",
            )
        }
        out["start"] = self.start
        out["expert_basis"] = self.expert_basis
        out["curve"] = {k: [clean(float(x)) for x in v] for k, v in self.curve.items()}
        out["notes"] = list(self.notes)
        return out

    def summary(self) -> str:
        """A few lines for a terminal."""
        return "\n".join(
            [
                f"  EPIC distance to the true reward: {self.epic:.4g}",
                f"  exact true return from {self.start}: learned-optimal "
                f"{self.learned_return:.6g}, learned-soft {self.learned_soft_return:.6g}, expert "
                f"{self.expert_return:.6g}, optimal {self.optimal_return:.6g}",
                f"  return gap (expert − learned) {self.return_gap:.4g}, regret {self.regret:.4g}",
                f"  expert: {self.expert_basis}"
                + (
                    f"; the demonstrations' own average return {self.expert_demo_return:.6g}"
                    if math.isfinite(self.expert_demo_return)
                    else ""
                ),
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


_START_WORDS = {
    "demos": "the demonstrations' empirical start distribution",
    "mdp": "the MDP's initial distribution",
    "given": "the start distribution given to maxent",
}


def _start(result: IRLResult, initial: ArrayLike | str | None) -> tuple[FloatArray, str, bool]:
    """(μ, its description, whether it is the distribution IRL was fitted from)."""
    mdp = result.mdp
    if initial is None:
        words = _START_WORDS.get(result.initial_source, "the start distribution of the fit")
        return np.asarray(result.initial, dtype=np.float64), words, True
    if isinstance(initial, str):
        if initial != "mdp":
            raise InvalidParameterError(
                f"evaluate: initial must be None (the fit's start), 'mdp' or an (S,) "
                f"distribution, got {initial!r}."
            )
        mu = np.asarray(mdp.initial, dtype=np.float64)
        return mu, _START_WORDS["mdp"], bool(np.allclose(mu, result.initial))
    mu = np.asarray(initial, dtype=np.float64)
    if (
        mu.shape != (mdp.n_states,)
        or not np.all(np.isfinite(mu))
        or np.any(mu < 0)
        or abs(float(mu.sum()) - 1.0) > 1e-6
    ):
        raise InvalidParameterError(
            f"evaluate: initial must be a distribution over the {mdp.n_states} states (shape "
            f"({mdp.n_states},), >= 0, summing to 1), got shape {mu.shape}."
        )
    return mu, "the start distribution given to evaluate", bool(np.allclose(mu, result.initial))


def _policy_table(mdp: TabularMDP, policy: ArrayLike, horizon: int | None) -> FloatArray:
    """A given expert policy as probabilities: actions ``(S,)``, ``(S, A)`` or ``(H, S, A)``."""
    n_s, n_a = mdp.n_states, mdp.n_actions
    p = np.asarray(policy)
    if p.shape == (n_s,) and np.issubdtype(p.dtype, np.integer):
        if np.any(p < 0) or np.any(p >= n_a):
            raise InvalidParameterError(
                f"evaluate: expert_policy actions must be in [0, {n_a}), got {p.min()}..{p.max()}."
            )
        table = np.zeros((n_s, n_a))
        table[np.arange(n_s), p] = 1.0
        return table
    ok = p.shape == (n_s, n_a) or (horizon is not None and p.shape == (horizon, n_s, n_a))
    if not ok or not np.all(np.isfinite(p)) or np.any(p < 0):
        raise InvalidParameterError(
            f"evaluate: expert_policy must be actions (S,) = ({n_s},), probabilities (S, A) = "
            f"({n_s}, {n_a}) or, for horizon H, (H, S, A); got shape {p.shape}."
        )
    sums = p.sum(axis=-1)
    if not np.allclose(sums, 1.0, atol=1e-6):
        raise InvalidParameterError(
            "evaluate: expert_policy rows must sum to 1 (a probability over actions per state)."
        )
    return np.asarray(p, dtype=np.float64)


def estimated_expert_policy(mdp: TabularMDP, state_action: ArrayLike) -> tuple[FloatArray, Any]:
    """The expert's stationary policy from its state–action occupancy, and the unseen states.

    ``π_E(a|s) = ω_E(s, a) / Σ_a' ω_E(s, a')`` where the expert acted in ``s``; uniform in the
    non-terminal states it never acted in (returned as a bool mask).

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import random_mdp
        >>> mdp = random_mdp(3, 2, 2, seed=0, gamma=0.9)
        >>> pi, unseen = estimated_expert_policy(mdp, [[3.0, 1.0], [0.0, 2.0], [0.0, 0.0]])
        >>> pi.tolist(), unseen.tolist()
        ([[0.75, 0.25], [0.0, 1.0], [0.5, 0.5]], [False, False, True])
    """
    sa = np.asarray(state_action, dtype=np.float64)
    total = sa.sum(axis=1)
    seen = total > 0
    pi = np.full(sa.shape, 1.0 / mdp.n_actions)
    pi[seen] = sa[seen] / total[seen, None]
    return pi, ~seen & ~mdp.terminal


def _reach(dyn: Dynamics, pi: FloatArray, horizon: int | None, mu: FloatArray) -> FloatArray:
    """Discounted state occupancy ``(S,)`` of ``pi`` from ``mu``."""
    if horizon is None:
        return np.asarray(dyn.visitation_infinite(pi, mu))
    return np.asarray(dyn.visitation(pi, horizon, mu)[1])


def evaluate(
    result: IRLResult,
    true_reward: ArrayLike | None = None,
    *,
    curve_points: int = 20,
    epic_coverage: ArrayLike | str | None = "transitions",
    initial: ArrayLike | str | None = None,
    expert_policy: ArrayLike | None = None,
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
        initial: the start distribution of the returns: ``None`` (the one IRL was fitted from,
            ``result.initial``), ``"mdp"`` (the MDP's own) or an ``(S,)`` distribution.
        expert_policy: the expert's policy, when known — actions ``(S,)``, probabilities
            ``(S, A)`` or ``(H, S, A)`` — for its exact value. Without it the expert's policy is
            estimated from the demonstrations (:func:`estimated_expert_policy`, stationary); an
            expert given to IRL as an exact occupancy is valued as ``Σ ω_E·r``.

    Returns are exact discounted sums ``Σ_{t<H} γ^t E[r_t]`` over the IRL horizon (the
    discounted infinite sum without one), all from the same start distribution, computed from
    the model (no sampling). The learned reward is compared as ``R(s, a, s')`` (the entry rewards
    of terminal states included, see :func:`rewardlab.irl.objective.effective_reward`).
    """
    mdp, h = result.mdp, result.horizon
    dyn = Dynamics(mdp)
    r_true, epic_true = _true_tables(mdp, true_reward)
    notes: list[str] = []
    mu, start, fitted_start = _start(result, initial)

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
    expert_demo_return = math.nan
    sa = result.expert_state_action
    if result.n_trajectories is not None and sa is not None:
        # the demonstrations' empirical average, from their own empirical start: shown, not used
        expert_demo_return = float(np.sum(np.where(mdp.terminal[:, None], 0.0, sa) * r_true))
    if expert_policy is not None:
        pi_e = _policy_table(mdp, expert_policy, h)
        expert_return = _return(dyn, pi_e, h, mu, r_true)
        expert_basis = "exact value of the given expert policy"
    elif sa is not None and (result.n_trajectories is not None or not fitted_start):
        pi_e, unseen = estimated_expert_policy(mdp, sa)
        expert_return = _return(dyn, pi_e, h, mu, r_true)
        src = "demonstrations" if result.n_trajectories is not None else "expert occupancy"
        expert_basis = (
            f"exact value of the stationary policy estimated from the {src} "
            "(π(a|s) ∝ discounted state–action counts)"
        )
        reach = _reach(dyn, pi_e, h, mu)
        if np.any(unseen & (reach > 1e-12)):
            notes.append(
                f"the estimated expert policy reaches {int(np.sum(unseen & (reach > 1e-12)))} "
                f"state(s) the {src} never acted in (discounted mass "
                f"{float(reach[unseen].sum()):.3g}); it acts uniformly there — pass "
                "expert_policy= for the expert's exact value"
            )
    elif fitted_start and sa is not None:
        expert_return = float(np.sum(np.where(mdp.terminal[:, None], 0.0, sa) * r_true))
        expert_basis = "Σ ω_E·r of the exact expert occupancy given to maxent"
    elif fitted_start and np.allclose(r_true, r_true[:, :1]):
        expert_return = float(np.where(mdp.terminal, 0.0, result.expert_occupancy) @ r_true[:, 0])
        expert_basis = "Σ ω_E·r of the exact expert state occupancy given to maxent"
    else:
        expert_return = math.nan
        expert_basis = "unknown"
        notes.append(
            "expert return unknown: only its state occupancy is known (and the true reward "
            "depends on the action, or the returns start elsewhere); pass expert_policy="
        )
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
        start=start,
        expert_basis=expert_basis,
        expert_demo_return=expert_demo_return,
    )
