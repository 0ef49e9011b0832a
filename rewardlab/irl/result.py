"""The result of :func:`rewardlab.irl.maxent`: the learned reward and how training went."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rewardlab.mdp.tabular import TabularMDP

if TYPE_CHECKING:
    from rewardlab.irl.evaluate import Evaluation
    from rewardlab.terms.base import Term

__all__ = ["IRLResult", "TrainingHistory"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class TrainingHistory:
    """Per-iteration statistics (entry ``k`` is the iterate after ``k`` updates).

    Attributes:
        objective: ``f(θ_k)`` (negative expected causal log-likelihood, plus the L2 term).
        occupancy_gap: ``max_s |ω_π(s) − ω_E(s)|`` over all states (``ω``: the discounted
            occupancy of non-terminal states, the discounted arrival probability of terminal
            ones), the learner's ``ω_π`` from ``initial``.
        feature_gap: ``‖μ_π − μ_E‖∞`` of those same occupancies, ``μ = Σ_s ω(s)·x(s)`` (or over
            ``(s, a)`` for state–action features): with one-hot state features it equals
            ``occupancy_gap``. It is not the optimizer's gradient, which for ``fit="likelihood"``
            uses the learner restarted along the demonstrations (``grad_norm`` is its norm).
        grad_norm: ``‖∇f(θ_k)‖₂``.
        snapshot_iterations: iterations whose reward table was kept.
        snapshot_rewards: those reward tables, ``(K, S)`` or ``(K, S, A)``.
    """

    objective: FloatArray
    occupancy_gap: FloatArray
    feature_gap: FloatArray
    grad_norm: FloatArray
    snapshot_iterations: IntArray
    snapshot_rewards: FloatArray


@dataclass(frozen=True, eq=False)
class IRLResult:
    """A learned reward and the evidence about it.

    Attributes:
        reward: the learned reward table ``r(s)`` ``(S,)`` or ``r(s, a)`` ``(S, A)``; the entry
            of a terminal state is the reward for *entering* it (an episode takes no action
            there; see :meth:`transition_reward`).
        weights: ``θ`` of the linear reward ``r = Xθ``, ``(F,)``; ``None`` for an MLP reward.
        features: the features ``X`` used, ``(S, F)`` or ``(S, A, F)``.
        mdp: the MDP.
        horizon: ``H``, or ``None`` (discounted infinite horizon).
        method: ``"causal"`` or ``"trajectory"``.
        fit: ``"likelihood"`` or ``"occupancy"`` (see :mod:`rewardlab.irl.objective`).
        policy: the soft-optimal policy of ``reward`` (the model of the expert),
            ``(H, S, A)`` or ``(S, A)``.
        occupancy: its ``ω_π`` from ``initial`` ``(S,)``: the discounted occupancy of
            non-terminal states and the discounted probability of entering each terminal state.
        expert_occupancy: the expert's ``ω_E`` ``(S,)``, likewise.
        expert_state_action: the expert's state–action occupancy ``(S, A)`` when known.
        initial: the start distribution the learner was fitted and is evaluated from.
        initial_source: where ``initial`` came from: ``"demos"`` (the empirical distribution of
            the demonstrations' first states), ``"mdp"`` (the MDP's own initial distribution) or
            ``"given"`` (passed to :func:`~rewardlab.irl.maxent`).
        converged: whether the convergence rule was met (``message`` says which part).
        iterations: parameter updates performed.
        evaluations: objective evaluations (L-BFGS line searches take more than one per update).
        message: why training stopped.
        history: :class:`TrainingHistory`.
        seconds: wall time of training.
        n_trajectories: number of demonstrations (``None`` when given as an occupancy).
        mlp: ``((W, b), ...)`` of an MLP reward (tanh hidden layers), else ``None``.
    """

    reward: FloatArray
    weights: FloatArray | None
    features: FloatArray
    mdp: TabularMDP
    horizon: int | None
    method: str
    fit: str
    policy: FloatArray
    occupancy: FloatArray
    expert_occupancy: FloatArray
    expert_state_action: FloatArray | None
    initial: FloatArray
    converged: bool
    iterations: int
    evaluations: int
    message: str
    history: TrainingHistory
    seconds: float
    n_trajectories: int | None = None
    mlp: tuple[tuple[FloatArray, FloatArray], ...] | None = None
    initial_source: str = "given"

    @property
    def occupancy_gap(self) -> float:
        """Final ``max_s |ω_π(s) − ω_E(s)|`` over all states (see :class:`TrainingHistory`)."""
        return float(self.history.occupancy_gap[-1])

    @property
    def feature_gap(self) -> float:
        """Final ``‖μ_π − μ_E‖∞`` of the same occupancies (see :class:`TrainingHistory`)."""
        return float(self.history.feature_gap[-1])

    @property
    def per_action(self) -> bool:
        """True for a state–action reward ``(S, A)``."""
        return self.reward.ndim == 2

    def effective_reward(self) -> FloatArray:
        """``r(s, a)`` ``(S, A)`` with the entry rewards of terminal states folded in."""
        from rewardlab.irl.objective import effective_reward

        return effective_reward(self.mdp, self.reward)

    def transition_reward(self) -> FloatArray:
        """The learned reward as a dense ``R(s, a, s')`` ``(S, A, S)``."""
        from rewardlab.irl.objective import transition_reward

        return transition_reward(self.mdp, self.reward)

    def reward_table(self) -> FloatArray:
        """The table of :meth:`term` and :meth:`save_table`: ``reward`` itself, or — when the MDP
        has terminal states, whose entry rewards are read at ``s'`` — :meth:`transition_reward`."""
        if self.mdp.terminal.any():
            return self.transition_reward()
        return np.asarray(self.reward)

    def reward_of(self, features: ArrayLike) -> FloatArray:
        """The learned reward of arbitrary feature vectors ``(..., F)`` (linear or MLP)."""
        from rewardlab.irl.term import mlp_forward

        phi = np.asarray(features, dtype=np.float64)
        if self.weights is not None:
            return np.asarray(phi @ self.weights)
        assert self.mlp is not None
        return mlp_forward(self.mlp, phi)

    # ------------------------------------------------------------------------------------------
    def evaluate(
        self,
        true_reward: ArrayLike | None = None,
        *,
        curve_points: int = 20,
        epic_coverage: ArrayLike | str | None = "transitions",
        initial: ArrayLike | str | None = None,
        expert_policy: ArrayLike | None = None,
    ) -> Evaluation:
        """Compare the learned reward with the true one; see :func:`rewardlab.irl.evaluate`."""
        from rewardlab.irl.evaluate import evaluate

        return evaluate(
            self,
            true_reward,
            curve_points=curve_points,
            epic_coverage=epic_coverage,
            initial=initial,
            expert_policy=expert_policy,
        )

    def term(
        self,
        features: Callable[..., Any] | ArrayLike | None = None,
        *,
        index: Callable[[Any], Any] | None = None,
        uses_action: bool | None = None,
    ) -> Term:
        """The learned reward as a term for :class:`rewardlab.Reward` and :func:`rewardlab.wrap`.

        Without ``features``: a :class:`rewardlab.terms.TableReward` of :meth:`reward_table` over
        discrete observations (``index`` maps observations to state indices). With ``features`` —
        a function of the
        batched observation (and action, for state–action rewards) returning ``(N, F)``, or an
        ``(S, F)`` / ``(S, A, F)`` table — a :class:`rewardlab.irl.FeatureReward` applying the
        learned ``θ`` (or MLP) to the features, for observations that are not state indices.
        """
        from rewardlab.irl.term import FeatureReward
        from rewardlab.terms.task import TableReward

        if features is None:
            return TableReward(self.reward_table(), index=index)
        return FeatureReward(
            features,
            weights=self.weights,
            mlp=self.mlp,
            uses_action=self.per_action if uses_action is None else uses_action,
            entry_reward=bool(self.mdp.terminal.any()),
        )

    def save(self, path: str | Path) -> Path:
        """Write the learned reward to ``.npz`` (no pickles); :func:`load_reward_term` reads it."""
        from rewardlab.irl.term import save_reward_term

        return save_reward_term(path, self)

    def save_table(self, path: str | Path) -> Path:
        """Write :meth:`reward_table` as ``.npy``, usable as a ``table_reward`` in a TOML config."""
        p = Path(path)
        np.save(p, np.asarray(self.reward_table(), dtype=np.float64), allow_pickle=False)
        return p if p.suffix == ".npy" else p.with_name(p.name + ".npy")

    def summary(self) -> str:
        """A few lines on convergence and fit."""
        h = "infinite (discounted)" if self.horizon is None else str(self.horizon)
        kind = "MLP" if self.mlp is not None else f"linear, {self.features.shape[-1]} features"
        lines = [
            f"MaxEnt IRL ({self.method}, {self.fit} fit): {self.mdp.n_states} states, "
            f"{self.mdp.n_actions} "
            f"actions, horizon {h}, gamma {self.mdp.gamma}, {kind}",
            f"  {'converged' if self.converged else 'NOT converged'} after {self.iterations} "
            f"updates ({self.evaluations} evaluations, {self.seconds:.3g} s): {self.message}",
            f"  occupancy gap {self.occupancy_gap:.3g}, feature-expectation gap "
            f"{self.feature_gap:.3g}, gradient norm {float(self.history.grad_norm[-1]):.3g}",
        ]
        return "\n".join(lines)
