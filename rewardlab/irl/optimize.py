"""The optimizers of :func:`rewardlab.irl.maxent` and their convergence rule (private).

Convergence rule, checked at every iterate before any update: stop when the occupancy gap
``max_s |ω_π(s) − ω_E(s)| ≤ occupancy_tol`` or the gradient norm ``‖∇f‖₂ ≤ grad_tol``; otherwise
after ``max_iter`` updates, unconverged.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rewardlab.irl.objective import Objective, TablePass
from rewardlab.irl.result import TrainingHistory

FloatArray = NDArray[np.float64]


class Recorder:
    """Per-iteration statistics, plus reward snapshots every ``every`` iterations."""

    def __init__(self, every: int) -> None:
        self.every = every
        self.objective: list[float] = []
        self.gap: list[float] = []
        self.feature_gap: list[float] = []
        self.grad_norm: list[float] = []
        self.snap_iter: list[int] = []
        self.snap_reward: list[FloatArray] = []

    def add(
        self, value: float, tp: TablePass, fgap: float, gnorm: float, reward: FloatArray
    ) -> int:
        k = len(self.objective)
        self.objective.append(value)
        self.gap.append(tp.gap)
        self.feature_gap.append(fgap)
        self.grad_norm.append(gnorm)
        if k % self.every == 0:
            self.snap_iter.append(k)
            self.snap_reward.append(reward.copy())
        return k

    def history(self, final_reward: FloatArray) -> TrainingHistory:
        last = len(self.objective) - 1
        if not self.snap_iter or self.snap_iter[-1] != last:
            self.snap_iter.append(last)
            self.snap_reward.append(final_reward.copy())
        return TrainingHistory(
            objective=np.asarray(self.objective),
            occupancy_gap=np.asarray(self.gap),
            feature_gap=np.asarray(self.feature_gap),
            grad_norm=np.asarray(self.grad_norm),
            snapshot_iterations=np.asarray(self.snap_iter, dtype=np.int64),
            snapshot_rewards=np.stack(self.snap_reward),
        )


def _linear_eval(
    theta: FloatArray, objective: Objective, x: FloatArray, per_action: bool, l2: float
) -> tuple[float, FloatArray, TablePass, FloatArray, float]:
    """(f, ∇f, pass, reward, feature gap) at θ for ``r = Xθ`` (:meth:`Objective.feature_gap`)."""
    r = x @ theta
    tp = objective.table_pass(r)
    if per_action:
        mu_diff = np.einsum("sa,saf->f", tp.grad, x)
    else:
        mu_diff = tp.grad @ x
    value = tp.value + 0.5 * l2 * float(theta @ theta)
    grad = mu_diff + l2 * theta if l2 else mu_diff
    return value, grad, tp, r, objective.feature_gap(tp, x)


def stop_message(gap: float, gnorm: float, occupancy_tol: float, grad_tol: float) -> str | None:
    if gap <= occupancy_tol:
        return f"occupancy gap {gap:.3g} <= occupancy_tol {occupancy_tol:g}"
    if gnorm <= grad_tol:
        return f"gradient norm {gnorm:.3g} <= grad_tol {grad_tol:g}"
    return None


def adam(
    theta0: FloatArray,
    *,
    objective: Objective,
    x: FloatArray,
    per_action: bool,
    l2: float,
    max_iter: int,
    occupancy_tol: float,
    grad_tol: float,
    recorder: Recorder,
    learning_rate: float,
    beta1: float = 0.9,
    beta2: float = 0.999,
    eps: float = 1e-8,
) -> tuple[FloatArray, TablePass, bool, int, int, str]:
    """Adam (Kingma & Ba 2015) on ``f``; the convergence rule is checked before each update."""
    theta = theta0.copy()
    m = np.zeros_like(theta)
    v = np.zeros_like(theta)
    k = 0
    while True:
        value, grad, tp, r, fgap = _linear_eval(theta, objective, x, per_action, l2)
        gnorm = math.sqrt(float(grad @ grad))
        recorder.add(value, tp, fgap, gnorm, r)
        msg = stop_message(tp.gap, gnorm, occupancy_tol, grad_tol)
        if msg is not None:
            return theta, tp, True, k, k + 1, msg
        if k >= max_iter:
            return theta, tp, False, k, k + 1, f"max_iter={max_iter} updates reached"
        k += 1
        m *= beta1
        m += (1.0 - beta1) * grad
        v *= beta2
        v += (1.0 - beta2) * (grad * grad)
        denom = np.sqrt(v * (1.0 / (1.0 - beta2**k)))
        denom += eps
        theta -= (learning_rate / (1.0 - beta1**k)) * m / denom


class _Stop(Exception):
    pass


def lbfgs(
    theta0: FloatArray,
    *,
    objective: Objective,
    x: FloatArray,
    per_action: bool,
    l2: float,
    max_iter: int,
    occupancy_tol: float,
    grad_tol: float,
    recorder: Recorder,
) -> tuple[FloatArray, TablePass, bool, int, int, str]:
    """scipy's L-BFGS-B on ``f``; the convergence rule is checked at every accepted iterate."""
    from scipy.optimize import minimize

    cache: dict[bytes, tuple[float, FloatArray, TablePass, FloatArray, float]] = {}
    state: dict[str, Any] = {"evals": 0, "iters": 0, "msg": None, "best": None}

    def evaluate(theta: FloatArray) -> tuple[float, FloatArray, TablePass, FloatArray, float]:
        key = theta.tobytes()
        if key not in cache:
            if len(cache) > 8:
                cache.clear()
            state["evals"] += 1
            cache[key] = _linear_eval(theta, objective, x, per_action, l2)
        return cache[key]

    def fun(theta: FloatArray) -> tuple[float, FloatArray]:
        value, grad, _, _, _ = evaluate(theta)
        return value, grad

    def accept(theta: FloatArray) -> None:
        value, grad, tp, r, fgap = evaluate(theta)
        gnorm = float(np.sqrt(grad @ grad))
        recorder.add(value, tp, fgap, gnorm, r)
        state["best"] = (theta.copy(), tp)
        msg = stop_message(tp.gap, gnorm, occupancy_tol, grad_tol)
        if msg is not None:
            state["msg"] = msg
            raise _Stop

    def callback(xk: FloatArray) -> None:
        state["iters"] += 1
        accept(np.asarray(xk, dtype=np.float64))

    try:
        accept(theta0)
        if max_iter > 0:
            res = minimize(
                fun,
                theta0,
                jac=True,
                method="L-BFGS-B",
                callback=callback,
                options={"maxiter": max_iter, "gtol": 0.0, "ftol": 0.0, "maxcor": 20},
            )
            theta = np.asarray(res.x, dtype=np.float64)
            if state["best"] is None or not np.array_equal(state["best"][0], theta):
                accept(theta)
            reason = f"L-BFGS-B stopped: {res.message}"
        else:
            reason = "max_iter=0"
    except _Stop:
        theta, tp = state["best"]
        return theta, tp, True, state["iters"], state["evals"], state["msg"]
    theta, tp = state["best"]
    if state["iters"] >= max_iter:
        reason = f"max_iter={max_iter} updates reached"
    return theta, tp, False, state["iters"], state["evals"], reason
