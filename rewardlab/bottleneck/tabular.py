"""The exact form on a tabular MDP: every value from the model, the reference from value iteration.

On a tabular MDP nothing needs to be sampled except the learner's seeds: each learned policy is
evaluated exactly under both rewards, and the reference is the **true-optimal policy** from value
iteration (among true-optimal policies, the one the proxy likes best). The proxy-optimal
policies' true value (:func:`rewardlab.verify.hackability`, Skalse et al. 2022) says what a
perfect optimizer of the proxy would get, which splits the learner's true regret in two:

``J*_true − J_true(π_L) = [J*_true − J_true(π*_proxy)] + [J_true(π*_proxy) − J_true(π_L)]``

for any proxy-optimal ``π*_proxy``: the first part is the reward's (a perfect optimizer of the
proxy may lose that much, and no amount of training removes it), the second the algorithm's. It
can be negative: a learner stopped early may be truly better than the worst proxy-optimal policy
(the boat race's learners often are, by a lap or two).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from rewardlab.bottleneck.verdict import DEFAULT_REL_MIN_EFFECT, BottleneckResult, bottleneck
from rewardlab.errors import InvalidParameterError
from rewardlab.mdp import (
    TabularMDP,
    optimal_action_sets,
    policy_evaluation,
    policy_model,
    value_iteration,
)
from rewardlab.stats import CONFIDENCE, N_BOOT
from rewardlab.verify.hackability import hackability

__all__ = ["policy_values", "tabular"]

FloatArray = npt.NDArray[np.float64]
#: Finite-horizon values of deterministic policies are computed densely, all policies at once,
#: up to this many entries of the ``(n, S, S)`` chain matrices (else one sparse chain at a time).
_DENSE_BATCH = 4_000_000


def policy_values(
    mdp: TabularMDP, policies: npt.ArrayLike, *, horizon: int | None = None
) -> FloatArray:
    """The exact value ``J(π) = μ·V^π`` of each policy under ``mdp``'s reward.

    ``horizon=None``: the discounted value, ``V^π = r_π + γ P_π V^π`` (:func:`policy_evaluation`).
    ``horizon=H``: the expected **undiscounted** sum of the first ``H`` rewards — what an episode
    of the env under a ``TimeLimit(H)`` returns on average: ``V_0 = 0``,
    ``V_{k+1} = r_π + P_π V_k`` with ``V_k = 0`` at terminal states, ``J = μ·V_H``.

    Args:
        mdp: the MDP with the reward to evaluate.
        policies: ``(n, S)`` int actions (e.g. the greedy policies of ``n`` seeds) or
            ``(n, S, A)`` action probabilities; a single ``(S,)`` policy is ``n = 1``.
        horizon: ``None`` or a positive int.

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import gridworld
        >>> mdp = gridworld(["S..G"], gamma=0.9)        # reward 1 on reaching G
        >>> policy_values(mdp, [[2, 2, 2, 2], [0, 0, 0, 0]], horizon=10).tolist()  # right, left
        [1.0, 0.0]
    """
    pis = np.asarray(policies)
    integer = np.issubdtype(pis.dtype, np.integer)
    if pis.ndim in (1, 2) and pis.shape[-1] == mdp.n_states and integer:
        pis = pis.reshape(-1, mdp.n_states)
    elif pis.ndim == 2 and pis.shape == (mdp.n_states, mdp.n_actions):
        pis = pis[None]
    shapes = ((mdp.n_states,), (mdp.n_states, mdp.n_actions))
    if pis.ndim not in (2, 3) or pis.shape[0] == 0 or pis.shape[1:] not in shapes:
        raise InvalidParameterError(
            f"bottleneck.tabular: policies must be (n, S) = (n, {mdp.n_states}) int actions or "
            f"(n, S, A) = (n, {mdp.n_states}, {mdp.n_actions}) probabilities, got shape "
            f"{np.shape(policies)}."
        )
    if horizon is not None and (
        isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1
    ):
        raise InvalidParameterError(
            f"bottleneck.tabular: horizon must be None (discounted) or a positive int, got "
            f"{horizon!r}."
        )
    live = ~mdp.terminal
    n_s, n_a = mdp.n_states, mdp.n_actions
    if horizon is not None and pis.ndim == 2 and pis.shape[0] * n_s * n_s <= _DENSE_BATCH:
        bad = np.argwhere((pis < 0) | (pis >= n_a))
        if bad.size:
            n, s = (int(i) for i in bad[0])
            raise InvalidParameterError(
                f"bottleneck.tabular: policy {n}: action {int(pis[n, s])} at state {s} is not in "
                f"[0, {n_a})."
            )
        rows = np.arange(n_s) * n_a + pis  # (n, S): the CSR row of (s, π_n(s))
        p_all = mdp.transitions.toarray()  # (S·A, S)
        p_pi = p_all[rows] * live[None, :, None]  # (n, S, S), no transition out of terminals
        r_pi = mdp.expected_reward[np.arange(n_s), pis] * live  # (n, S)
        vb = np.zeros(pis.shape)
        for _ in range(horizon):
            vb = r_pi + np.einsum("nst,nt->ns", p_pi, vb)
        return np.asarray(vb @ mdp.initial, dtype=np.float64)
    out = np.empty(pis.shape[0])
    for n, pi in enumerate(pis):
        try:
            if horizon is None:
                out[n] = float(mdp.initial @ policy_evaluation(mdp, pi))
                continue
            p_pi, r_pi = policy_model(mdp, pi)
        except InvalidParameterError as exc:
            raise InvalidParameterError(f"bottleneck.tabular: policy {n}: {exc}") from exc
        r_pi = np.where(live, r_pi, 0.0)
        v = np.zeros(mdp.n_states)
        for _ in range(horizon):
            v = np.where(live, r_pi + p_pi @ v, 0.0)
        out[n] = float(mdp.initial @ v)
    return out


def tabular(
    mdp: TabularMDP,
    proxy: Any,
    true: Any,
    learner_policies: npt.ArrayLike,
    *,
    horizon: int | None = None,
    min_effect: float | tuple[float, float] | None = None,
    rel_min_effect: float = DEFAULT_REL_MIN_EFFECT,
    tol: float = 1e-6,
    rng: np.random.Generator | None = None,
    n_boot: int = N_BOOT,
    confidence: float = CONFIDENCE,
) -> BottleneckResult:
    """:func:`rewardlab.bottleneck` with exact values: the learner's policies against the optimum.

    * Learner: ``J_proxy(π_n)`` and ``J_true(π_n)`` of each seed's policy, exactly
      (:func:`policy_values`).
    * Reference: ``π_ref``, the true-optimal policy (value iteration on ``true``, actions within
      ``tol`` of optimal) that maximizes the proxy among them (value iteration on ``proxy``
      restricted to those actions); its ``J_proxy`` and ``J_true`` exactly. It is the best
      behaviour the task has, so the comparison is against what a perfect learner with the
      right reward would do.
    * The verdict is :func:`bottleneck` with ``exact_reference=True`` (only the learner's seeds
      are resampled), and the same decision table.
    * ``result.exact`` adds the decomposition of the learner's true regret (discounted,
      Skalse et al. 2022, from :func:`rewardlab.verify.hackability`):
      ``reward_regret = J*_true − J_true(π*_proxy)`` (worst case over proxy-optimal
      policies: the regret no amount of training on this proxy removes), ``hackable``,
      ``true_optimum``, ``proxy_optimal_true_values`` (worst, best), and the learner's mean
      discounted regret ``learner_true_regret``.

    Args:
        mdp: transitions, γ, terminal states and initial distribution.
        proxy, true: rewards in any form :meth:`TabularMDP.with_reward` accepts.
        learner_policies: ``(n, S)`` int greedy actions (one row per seed) or ``(n, S, A)``.
        horizon: ``None`` scores every policy by its discounted value; ``H`` by its expected
            undiscounted ``H``-step return (an env with a ``TimeLimit(H)``). The reference
            policy is discounted-optimal either way.
        min_effect, rel_min_effect, rng, n_boot, confidence: as in :func:`bottleneck`.
        tol: tolerance of the optimal action sets.

    Example:
        >>> import numpy as np
        >>> import rewardlab as rl
        >>> mdp = rl.mdp.gridworld(["G.S.H"], gamma=0.9)   # left to G or right to H
        >>> true = np.zeros((5, 4)); true[1, 0] = 1.0      # stepping left onto G is what matters
        >>> proxy = np.zeros((5, 4))                       # the proxy is indifferent
        >>> walk_right = np.full((4, 5), 2)                # 4 seeds, all walk right to H
        >>> r = rl.bottleneck.tabular(mdp, proxy, true, walk_right)
        >>> r.verdict, r.exact["hackable"], round(r.true.point, 3)
        ('reward', True, -0.9)
    """
    where = "bottleneck.tabular"
    if not isinstance(mdp, TabularMDP):
        raise InvalidParameterError(
            f"{where}: mdp must be a rewardlab.mdp.TabularMDP, got {type(mdp).__name__}."
        )
    mp, mt = mdp.with_reward(proxy), mdp.with_reward(true)
    eps = tol * 1e-3
    true_opt = optimal_action_sets(value_iteration(mt, epsilon=eps).q, tol)
    ref_policy = value_iteration(mp, epsilon=eps, allowed=true_opt).policy
    lp = policy_values(mp, learner_policies, horizon=horizon)
    lt = policy_values(mt, learner_policies, horizon=horizon)
    rp = policy_values(mp, ref_policy, horizon=horizon)
    rt = policy_values(mt, ref_policy, horizon=horizon)
    result = bottleneck(
        lp,
        lt,
        rp,
        rt,
        exact_reference=True,
        min_effect=min_effect,
        rel_min_effect=rel_min_effect,
        rng=rng,
        n_boot=n_boot,
        confidence=confidence,
    )
    h = hackability(mdp, proxy=proxy, true=true, tol=tol)
    lt_disc = lt if horizon is None else policy_values(mt, learner_policies)
    result.exact.update(
        {
            "horizon": horizon,
            "reference_policy": ref_policy.astype(int).tolist(),
            "true_optimum": h.true_optimal_value,
            "proxy_optimal_true_values": [h.worst_true_value, h.best_true_value],
            "hackable": h.hackable,
            "reward_regret": h.regret,
            "learner_true_regret": float(h.true_optimal_value - lt_disc.mean()),
            "learner_values": {"proxy": lp.tolist(), "true": lt.tolist()},
        }
    )
    return result
