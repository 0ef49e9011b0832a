"""Maximum (causal) entropy IRL on tabular MDPs (Ziebart et al. 2008; Ziebart, Bagnell & Dey 2010).

The expert is modelled as the soft-optimal policy of an unknown reward ``r_θ``; ``θ`` maximizes
the (discounted, causal) log-likelihood of the demonstrations, i.e. minimizes (see
:mod:`rewardlab.irl.objective` for both fits and why the partition function matters)::

    f(θ) = log Z(θ) − θ·μ_E + (λ/2)·‖θ‖²,   log Z = Σ_s μ₀(s)·V_0(s; r_θ),   ∇f = μ_π − μ_E + λθ

with ``r_θ = Xθ`` for features ``X`` of shape ``(S, F)`` or ``(S, A, F)``, ``μ = Σ D·X`` feature
expectations and ``V_0`` from soft value iteration. ``μ_E − μ_π`` is the ascent direction of the
likelihood: expert minus learner feature expectations.

Convergence rule: stop at the first iterate with occupancy gap ``max_s |ω_π(s) − ω_E(s)| ≤
occupancy_tol`` (all states: discounted occupancy of non-terminal states, discounted arrival
probability of terminal states) or gradient norm ``‖∇f‖₂ ≤ grad_tol``; otherwise after
``max_iter`` updates (``converged=False``). With sampled demonstrations of a stochastic MDP no
policy may reproduce ``ω_E`` exactly: the likelihood fit then stops on the gradient, and the
occupancy and feature gaps it reports stay what they are (they measure the fit, not the gradient).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rewardlab.errors import InvalidParameterError
from rewardlab.irl.demos import Demonstrations, ExpertOccupancy
from rewardlab.irl.forward import Visitation
from rewardlab.irl.kernel import Dynamics
from rewardlab.irl.objective import Objective
from rewardlab.irl.optimize import Recorder, adam, lbfgs
from rewardlab.irl.result import IRLResult
from rewardlab.mdp.tabular import TabularMDP

__all__ = ["METHODS", "OPTIMIZERS", "maxent", "onehot_features"]

FloatArray = NDArray[np.float64]

METHODS = ("causal", "trajectory")
OPTIMIZERS = ("lbfgs", "adam")


def onehot_features(mdp: TabularMDP, *, per_action: bool = False) -> FloatArray:
    """One-hot features: ``(S, S)`` identity, or ``(S, A, S·A)`` with ``per_action=True``.

    With one-hot state features every state reward is representable, so MaxEnt IRL can match
    any feasible expert occupancy exactly.

    Example:
        >>> import rewardlab as rl
        >>> onehot_features(rl.mdp.gridworld(["S.G"], gamma=0.9)).shape
        (3, 3)
    """
    n_s, n_a = mdp.n_states, mdp.n_actions
    if per_action:
        return np.eye(n_s * n_a).reshape(n_s, n_a, n_s * n_a)
    return np.eye(n_s)


def _check_features(mdp: TabularMDP, features: ArrayLike | None) -> tuple[FloatArray, bool]:
    if features is None:
        return onehot_features(mdp), False
    x = np.asarray(features, dtype=np.float64)
    n_s, n_a = mdp.n_states, mdp.n_actions
    if x.ndim == 2 and x.shape[0] == n_s:
        per_action = False
    elif x.ndim == 3 and x.shape[:2] == (n_s, n_a):
        per_action = True
    else:
        raise InvalidParameterError(
            f"maxent: features must be state features (S, F) = ({n_s}, F) or state-action "
            f"features (S, A, F) = ({n_s}, {n_a}, F), got shape {x.shape}."
        )
    if x.shape[-1] == 0:
        raise InvalidParameterError("maxent: features have no columns (F = 0).")
    bad = np.argwhere(~np.isfinite(x))
    if bad.size:
        raise InvalidParameterError(
            f"maxent: features{tuple(int(i) for i in bad[0])} is not finite."
        )
    return x, per_action


def _expected_total(mdp: TabularMDP, horizon: int | None) -> float:
    g = mdp.gamma
    if horizon is None:
        return 1.0 / (1.0 - g)
    return float(horizon) if g == 1.0 else (1.0 - g**horizon) / (1.0 - g)


def _arrivals_from_state(mdp: TabularMDP, d: FloatArray, horizon: int | None) -> FloatArray:
    """Terminal arrivals of an infinite-horizon absorbing occupancy: ``(d − μ₀)/γ − d``."""
    g = mdp.gamma
    if horizon is not None or g <= 0.0:
        raise InvalidParameterError(
            "maxent: with terminal states, a state occupancy (S,) does not say how often each "
            "terminal state is entered; pass the (D, D_disc) of rl.irl.visitation, a state-action "
            "occupancy (S, A) or trajectories."
        )
    return (d - mdp.initial) / g - d


def _expert(
    mdp: TabularMDP, demos: Any, horizon: int | None, per_action: bool
) -> tuple[FloatArray, FloatArray | None, ExpertOccupancy | None]:
    """(ω_E, state-action occupancy or None, the trajectories' occupancy or None).

    ``ω_E`` is the discounted occupancy of non-terminal states and the discounted arrival
    probability of terminal states.
    """
    n_s, n_a = mdp.n_states, mdp.n_actions
    term = mdp.terminal
    occ: ExpertOccupancy | None = None
    per_step: FloatArray | None = None
    if isinstance(demos, (str, Path)):
        demos = Demonstrations.load(demos)
    if isinstance(demos, Visitation):
        per_step = None if demos.per_step is None else np.asarray(demos.per_step, np.float64)
        demos = demos.discounted
    if isinstance(demos, ExpertOccupancy):
        occ = demos
    elif isinstance(demos, Demonstrations):
        occ = demos.occupancy(mdp, horizon)
    elif isinstance(demos, Sequence) and not isinstance(demos, np.ndarray):
        if len(demos) == 0 or not all(
            isinstance(d, Sequence) and not isinstance(d, str) and len(d) == 2 for d in demos
        ):
            raise InvalidParameterError(
                "maxent: demos as a sequence must hold (states, actions) pairs, one per "
                "trajectory; or pass Demonstrations, a .npz path or an occupancy array."
            )
        occ = Demonstrations([d[0] for d in demos], [d[1] for d in demos]).occupancy(mdp, horizon)
    if occ is not None:
        return np.where(term, occ.arrival, occ.state), occ.state_action, occ
    arr = np.asarray(demos, dtype=np.float64)
    if arr.shape == (n_s,):
        if per_action:
            raise InvalidParameterError(
                "maxent: state-action features need a state-action occupancy (S, A) or "
                "trajectories with actions; got a state occupancy (S,)."
            )
        state, sa = arr, None
    elif arr.shape == (n_s, n_a):
        state, sa = arr.sum(axis=1), arr
    else:
        raise InvalidParameterError(
            f"maxent: an expert occupancy must be the discounted state occupancy (S,) = ({n_s},) "
            f"or state-action occupancy (S, A) = ({n_s}, {n_a}), got shape {arr.shape}."
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InvalidParameterError("maxent: the expert occupancy must be finite and >= 0.")
    total, want = float(state.sum()), _expected_total(mdp, horizon)
    tol = 1e-6 * max(1.0, want)
    if sa is None and abs(total - want) > tol:
        raise InvalidParameterError(
            f"maxent: the expert occupancy sums to {total:.6g}, but every policy's discounted "
            f"occupancy sums to {want:.6g} here (horizon={horizon}, gamma={mdp.gamma}). Pass "
            "D_disc = Σ_{t<H} γ^t D[t] as returned by rl.irl.visitation (terminal states "
            "included, without the final row D[H])."
        )
    if not term.any():
        return state, sa, None
    if sa is not None:
        live_sa = np.where(term[:, None], 0.0, sa)
        arrive = np.asarray(live_sa.reshape(-1) @ mdp.transitions)
    elif per_step is not None:
        if horizon is None or per_step.shape != (horizon + 1, n_s):
            raise InvalidParameterError(
                f"maxent: the occupancy's D has shape {per_step.shape}, expected "
                f"(H+1, S) = ({horizon}+1, {n_s}) for horizon={horizon}."
            )
        arrive = (mdp.gamma ** np.arange(horizon)) @ (per_step[1:] - per_step[:-1])
    else:
        arrive = _arrivals_from_state(mdp, state, horizon)
    return np.where(term, arrive, state), sa, None


def _initial(mdp: TabularMDP, initial: Any, empirical: FloatArray | None) -> FloatArray:
    if initial is None:
        initial = "demos" if empirical is not None else "mdp"
    if isinstance(initial, str):
        if initial == "mdp":
            return np.asarray(mdp.initial, dtype=np.float64)
        if initial == "demos":
            if empirical is None:
                raise InvalidParameterError(
                    "maxent: initial='demos' needs trajectories; with an occupancy use 'mdp'."
                )
            return empirical
        raise InvalidParameterError(
            f"maxent: initial must be 'demos', 'mdp' or an (S,) distribution, got {initial!r}."
        )
    mu = np.asarray(initial, dtype=np.float64)
    if mu.shape != (mdp.n_states,) or np.any(mu < 0) or abs(float(mu.sum()) - 1.0) > 1e-6:
        raise InvalidParameterError(
            f"maxent: initial must be a distribution of shape ({mdp.n_states},), got shape "
            f"{mu.shape}."
        )
    return mu


def _check_number(value: Any, name: str, *, positive: bool = False, integer: bool = False) -> None:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    if ok and integer:
        ok = float(value) == int(value)
    if ok:
        ok = math.isfinite(float(value)) and (float(value) > 0 if positive else float(value) >= 0)
    if not ok:
        kind = "an integer" if integer else "a number"
        bound = "> 0" if positive else ">= 0"
        raise InvalidParameterError(f"maxent: {name} must be {kind} {bound}, got {value!r}.")


def maxent(
    mdp: TabularMDP,
    features: ArrayLike | None,
    demos: Any,
    *,
    horizon: int | None = None,
    method: str = "causal",
    fit: str | None = None,
    l2: float = 0.0,
    optimizer: str = "lbfgs",
    learning_rate: float = 0.1,
    max_iter: int = 1000,
    occupancy_tol: float = 1e-4,
    grad_tol: float = 1e-6,
    initial: Any = None,
    init: ArrayLike | None = None,
    reward_model: str = "linear",
    hidden: Sequence[int] = (32,),
    seed: int = 0,
    epsilon: float = 1e-10,
    record_every: int | None = None,
) -> IRLResult:
    """Learn a reward from demonstrations by maximum (causal) entropy IRL.

    Args:
        mdp: the tabular MDP (its reward is ignored; γ and the terminal states are used).
        features: ``(S, F)`` state features or ``(S, A, F)`` state–action features; ``None``
            means one-hot states (:func:`onehot_features`).
        demos: :class:`~rewardlab.irl.Demonstrations`, a ``.npz`` path, a sequence of
            ``(states, actions)`` pairs, or the expert's discounted occupancy: ``(S,)`` states,
            ``(S, A)`` state–action, or the ``(D, D_disc)`` of :func:`rewardlab.irl.visitation`.
        horizon: ``H`` (finite) or ``None`` (discounted infinite horizon, γ < 1).
        method: ``"causal"`` — maximum causal entropy (Ziebart 2010), any dynamics;
            ``"trajectory"`` — maximum entropy over trajectories (Ziebart 2008),
            ``P(τ) ∝ exp(Σ_t γ^t r(s_t, a_t))``, deterministic dynamics and finite horizon only
            (with γ = 1 both give the same policy on deterministic MDPs).
        fit: ``"likelihood"`` — the exact discounted causal log-likelihood of the demonstrated
            steps (trajectories only; the default for them): stays bounded when sampled
            demonstrations of a stochastic MDP are not exactly reproducible; ``"occupancy"`` —
            match the expert's discounted occupancy ``D_E`` (the default for an occupancy, and
            the only fit of ``method="trajectory"``). See :mod:`rewardlab.irl.objective`.
        l2: λ ≥ 0 of the penalty ``(λ/2)‖θ‖²`` (keeps θ bounded when sampled demonstrations make
            ``D_E`` unreachable).
        optimizer: ``"lbfgs"`` (scipy L-BFGS-B; linear rewards) or ``"adam"``.
        learning_rate: Adam's step size.
        max_iter: maximum number of parameter updates.
        occupancy_tol: stop when the occupancy gap is at most this.
        grad_tol: stop when ``‖∇f‖₂`` is at most this.
        initial: the learner's start distribution: ``"demos"`` (the empirical start of the
            trajectories; the default for trajectories, since the likelihood conditions on
            ``s_0``), ``"mdp"`` (the default for occupancies) or an ``(S,)`` array.
        init: initial θ (default zeros; linear rewards).
        reward_model: ``"linear"`` (``r = Xθ``) or ``"mlp"`` (a small tanh network over the
            features, trained with Adam; needs ``torch``, extra ``torch``).
        hidden: hidden layer sizes of the ``"mlp"`` reward.
        seed: seed of the ``"mlp"`` initialization.
        epsilon: infinite horizon: accuracy of soft value iteration per evaluation.
        record_every: keep a reward snapshot every this many iterations for learning curves
            (default: every iteration while that stays under 5·10⁶ numbers, else about 50
            snapshots over ``max_iter``).

    Returns:
        :class:`~rewardlab.irl.IRLResult`: the learned ``reward`` table, ``weights``, the
        soft-optimal ``policy``, occupancies, convergence status and training history.

    Example:
        >>> import numpy as np
        >>> import rewardlab as rl
        >>> mdp = rl.mdp.gridworld(["S..", "...", "..G"], gamma=1.0, terminal_cells="")
        >>> true_r = np.zeros(mdp.n_states); true_r[-1] = 1.0
        >>> _, _, pi = rl.irl.soft_value_iteration(mdp, reward=true_r, horizon=6)
        >>> _, expert = rl.irl.visitation(mdp, pi)
        >>> res = rl.irl.maxent(mdp, None, expert, horizon=6)
        >>> res.converged, bool(res.occupancy_gap <= 1e-4)
        (True, True)
    """
    if not isinstance(mdp, TabularMDP):
        raise InvalidParameterError(f"maxent: mdp must be a rewardlab TabularMDP, got {mdp!r}.")
    if method not in METHODS:
        raise InvalidParameterError(f"maxent: method must be one of {METHODS}, got {method!r}.")
    if optimizer not in OPTIMIZERS:
        raise InvalidParameterError(
            f"maxent: optimizer must be one of {OPTIMIZERS}, got {optimizer!r}."
        )
    if reward_model not in ("linear", "mlp"):
        raise InvalidParameterError(
            f"maxent: reward_model must be 'linear' or 'mlp', got {reward_model!r}."
        )
    if horizon is not None:
        if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
            raise InvalidParameterError(
                f"maxent: horizon must be an integer >= 1 or None, got {horizon!r}."
            )
        horizon = int(horizon)
    elif mdp.gamma >= 1.0:
        raise InvalidParameterError(
            f"maxent: horizon=None (infinite, discounted) needs gamma < 1, got gamma={mdp.gamma}."
            " Pass a finite horizon or use mdp.with_gamma(0.99)."
        )
    _check_number(l2, "l2")
    _check_number(learning_rate, "learning_rate", positive=True)
    _check_number(max_iter, "max_iter", integer=True)
    _check_number(occupancy_tol, "occupancy_tol")
    _check_number(grad_tol, "grad_tol")
    _check_number(epsilon, "epsilon", positive=True)
    dyn = Dynamics(mdp)
    if method == "trajectory":
        if horizon is None:
            raise InvalidParameterError(
                "maxent: method='trajectory' (Ziebart 2008) needs a finite horizon; use "
                "method='causal' for the infinite horizon."
            )
        if not dyn.deterministic:
            raise InvalidParameterError(
                "maxent: method='trajectory' (Ziebart 2008) needs deterministic dynamics (one "
                "next state per (s, a)); on stochastic MDPs it is biased toward lucky outcomes. "
                "Use method='causal'."
            )
    x, per_action = _check_features(mdp, features)
    expert_omega, expert_sa, occ = _expert(mdp, demos, horizon, per_action)
    if fit is None:
        fit = "likelihood" if occ is not None and method == "causal" else "occupancy"
    if fit not in ("likelihood", "occupancy"):
        raise InvalidParameterError(
            f"maxent: fit must be 'likelihood' or 'occupancy', got {fit!r}."
        )
    if fit == "likelihood" and (occ is None or method != "causal"):
        raise InvalidParameterError(
            "maxent: fit='likelihood' needs trajectories (not an occupancy) and "
            "method='causal'; use fit='occupancy'."
        )
    mu0 = _initial(mdp, initial, None if occ is None else occ.initial)
    if initial is None:
        initial_source = "demos" if occ is not None else "mdp"
    else:
        initial_source = initial if isinstance(initial, str) else "given"
    objective = Objective(
        dyn,
        horizon=horizon,
        initial=mu0,
        expert_omega=expert_omega,
        expert_sa=expert_sa,
        per_action=per_action,
        trajectory=method == "trajectory",
        epsilon=epsilon,
        expert_per_step_sa=None if fit == "occupancy" or occ is None else occ.per_step_state_action,
    )
    n_iter = int(max_iter)
    table_size = int(np.prod(x.shape[:-1]))
    if record_every:
        every = int(record_every)
    else:
        every = 1 if table_size * (n_iter + 1) <= 5_000_000 else max(1, n_iter // 50)
    recorder = Recorder(every)
    start = time.perf_counter()
    common: dict[str, Any] = {
        "objective": objective,
        "x": x,
        "per_action": per_action,
        "l2": float(l2),
        "max_iter": n_iter,
        "occupancy_tol": float(occupancy_tol),
        "grad_tol": float(grad_tol),
        "recorder": recorder,
    }
    mlp: tuple[tuple[FloatArray, FloatArray], ...] | None = None
    weights: FloatArray | None
    if reward_model == "mlp":
        from rewardlab.irl.neural import train_mlp

        reward, mlp, tp, converged, iters, evals, message = train_mlp(
            **common,
            hidden=tuple(int(h) for h in hidden),
            learning_rate=float(learning_rate),
            seed=int(seed),
        )
        weights = None
    else:
        theta0 = np.zeros(x.shape[-1]) if init is None else np.array(init, dtype=np.float64)
        if theta0.shape != (x.shape[-1],):
            raise InvalidParameterError(
                f"maxent: init must have shape (F,) = ({x.shape[-1]},), got {theta0.shape}."
            )
        if optimizer == "lbfgs":
            weights, tp, converged, iters, evals, message = lbfgs(theta0, **common)
        else:
            weights, tp, converged, iters, evals, message = adam(
                theta0, learning_rate=float(learning_rate), **common
            )
        reward = x @ weights
    elapsed = time.perf_counter() - start
    return IRLResult(
        reward=reward,
        weights=weights,
        features=x,
        mdp=mdp,
        horizon=horizon,
        method=method,
        fit=fit,
        policy=tp.policy,
        occupancy=tp.occupancy,
        expert_occupancy=expert_omega,
        expert_state_action=expert_sa,
        initial=mu0,
        initial_source=initial_source,
        converged=converged,
        iterations=iters,
        evaluations=evals,
        message=message,
        history=recorder.history(reward),
        seconds=elapsed,
        n_trajectories=None if occ is None else occ.n_trajectories,
        mlp=mlp,
    )
