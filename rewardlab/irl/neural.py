"""A small neural reward over features for MaxEnt IRL (needs ``torch``: extra ``torch``).

``r_θ(s) = MLP_θ(φ(s))`` (tanh hidden layers, linear output; float64); at a terminal state it is
the reward for entering it (:func:`rewardlab.irl.objective.effective_reward`).
The objective is the same likelihood as for a linear reward; by the chain rule
``∇_θ f = Σ_s (D_π(s) − D_E(s))·∇_θ r_θ(s) + λθ``, so each Adam step backpropagates the surrogate
``Σ_s (D_π − D_E)(s)·r_θ(s)`` with ``D_π − D_E`` held fixed (computed exactly by the tabular
forward passes). ``f`` is no longer convex in θ: the result depends on the seed.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rewardlab.errors import InvalidParameterError, require_extra
from rewardlab.irl.objective import Objective, TablePass

FloatArray = NDArray[np.float64]


def train_mlp(
    *,
    objective: Objective,
    x: FloatArray,
    per_action: bool,
    l2: float,
    max_iter: int,
    occupancy_tol: float,
    grad_tol: float,
    recorder: Any,
    hidden: tuple[int, ...],
    learning_rate: float,
    seed: int,
) -> tuple[
    FloatArray,
    tuple[tuple[FloatArray, FloatArray], ...],
    TablePass,
    bool,
    int,
    int,
    str,
]:
    """Adam on the MLP parameters; the convergence rule is checked before each update."""
    torch: Any = require_extra("torch", "torch", "rewardlab.irl.maxent(reward_model='mlp')")
    if any(h < 1 for h in hidden):
        raise InvalidParameterError(f"maxent: hidden layer sizes must be >= 1, got {hidden}.")
    from rewardlab.irl.optimize import stop_message

    shape = x.shape[:-1]
    n_f = x.shape[-1]
    gen = torch.Generator().manual_seed(int(seed))
    sizes = (n_f, *hidden, 1)
    params = []
    for fan_in, fan_out in itertools.pairwise(sizes):
        bound = 1.0 / math.sqrt(fan_in)
        w = (torch.rand(fan_in, fan_out, generator=gen, dtype=torch.float64) * 2 - 1) * bound
        b = (torch.rand(fan_out, generator=gen, dtype=torch.float64) * 2 - 1) * bound
        params += [w.requires_grad_(), b.requires_grad_()]
    phi = torch.as_tensor(x.reshape(-1, n_f), dtype=torch.float64)
    opt = torch.optim.Adam(params, lr=learning_rate)

    def forward() -> Any:
        h = phi
        for i in range(0, len(params) - 2, 2):
            h = torch.tanh(h @ params[i] + params[i + 1])
        return (h @ params[-2] + params[-1])[:, 0]

    k = 0
    while True:
        opt.zero_grad()
        r_t = forward()
        r = r_t.detach().numpy().reshape(shape).copy()
        tp = objective.table_pass(r)
        weight = torch.as_tensor(tp.grad.reshape(-1))
        sq = sum((p * p).sum() for p in params)
        loss = (weight * r_t).sum() + 0.5 * l2 * sq
        loss.backward()
        gnorm = math.sqrt(sum(float((p.grad * p.grad).sum()) for p in params))
        value = tp.value + 0.5 * l2 * float(sq.detach())
        recorder.add(value, tp, objective.feature_gap(tp, x), gnorm, r)
        msg = stop_message(tp.gap, gnorm, occupancy_tol, grad_tol)
        done = msg is not None or k >= max_iter
        if done:
            layers = tuple(
                (
                    params[i].detach().numpy().copy(),
                    params[i + 1].detach().numpy().copy(),
                )
                for i in range(0, len(params), 2)
            )
            if msg is None:
                return r, layers, tp, False, k, k + 1, f"max_iter={max_iter} updates reached"
            return r, layers, tp, True, k, k + 1, msg
        opt.step()
        k += 1
