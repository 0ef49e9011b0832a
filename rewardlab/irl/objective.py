"""The MaxEnt IRL objective on a tabular MDP: value, gradient and occupancy gap of a reward table.

The expert is modelled as the soft-optimal policy ``π_r`` of a reward ``r`` (a table over states or
state–action pairs). Two fits, the same in expectation (Ziebart et al. 2010):

``fit="occupancy"`` — match the expert's discounted occupancy ``D_E``::

    f(r) = log Z(r) − Σ D_E·r,        log Z(r) = Σ_s μ₀(s)·V_0(s; r),     ∂f/∂r = D_π − D_E

``log Z`` (``V_0`` from soft value iteration) is the partition function of the causally
conditioned trajectory distribution. ``f`` is convex and, whenever some policy reproduces ``D_E``,
bounded below by the expert's causal entropy (weak duality: ``log Z(r) ≥ H(π_E) + Σ D_E·r``). An
occupancy estimated from sampled trajectories of a *stochastic* MDP generally violates the flow
constraints ``D[t+1] = P_πᵀ D[t]`` (the sampled next states are not exactly ``P``): then no policy
reproduces it, ``f`` is unbounded below and ``r`` diverges unless L2-regularized.

``fit="likelihood"`` — the negative discounted causal log-likelihood of the demonstrated steps::

    f(r) = −Σ_t γ^t Σ_{s,a} D_E[t](s,a) · log π_r[t](a|s),   ∂f/∂r = D̃_π − D_E

where ``D̃_π`` is the learner's occupancy restarted along the demonstrations: ``D̃[0] = D_E[0]``,
``D̃[t+1] = P_{π_t}ᵀ D̃[t] + ρ_{t+1}``, ``ρ_{t+1} = D_E[t+1] − Σ_{s,a} D_E[t](s,a)·P(·|s,a)`` (the
part of the demonstrated state distribution that the dynamics did not predict). It is bounded
below by 0 and equals ``fit="occupancy"`` when ``D_E`` obeys the dynamics exactly (ρ = 0).

Both gradients are learner minus expert occupancies; with a linear reward ``r = Xθ`` that is
``∇_θ f = μ_π − μ_E``, learner minus expert feature expectations.

Note:
    The loss "agent return − expert return", ``Σ (D_π − D_E)·r`` with the agent's ``π`` held
    fixed, has the same gradient but no partition function: it is linear in ``r`` and so
    unbounded below (scale ``r`` along ``D_E − D_π``) unless the occupancies already agree.
    ``log Z`` is what makes MaxEnt IRL a likelihood with a minimum.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from rewardlab.irl.kernel import Dynamics
from rewardlab.mdp.tabular import TabularMDP

FloatArray = NDArray[np.float64]


@dataclass
class TablePass:
    """One forward/backward pass for a reward table."""

    value: float  #: ``f(r)`` (see the module doc)
    grad: FloatArray  #: ``∂f/∂r``, shaped like the reward table
    occupancy: FloatArray  #: the learner's ``ω`` ``(S,)`` (occupancy; arrivals at terminal states)
    policy: FloatArray  #: soft-optimal policy ``(H, S, A)`` or ``(S, A)``
    gap: float  #: ``max_s |ω_π(s) − ω_E(s)|`` over all states
    #: the learner's ``ω_π(s, a)`` ``(S, A)`` from ``initial`` (terminal rows ``ω_π(s)/A``), for
    #: state–action rewards; ``None`` for state rewards
    occupancy_sa: FloatArray | None = None


def effective_reward(mdp: TabularMDP, r: FloatArray) -> FloatArray:
    """``r_eff(s, a)`` ``(S, A)`` of an IRL reward table ``r`` ``(S,)`` or ``(S, A)``.

    ``r_eff(s, a) = r(s[, a]) + Σ_{s' terminal} P(s'|s,a)·r(s')`` at non-terminal ``s`` and 0 at
    terminal ``s``: the entry of a terminal state is the reward for *entering* it (averaged over
    actions for an ``(S, A)`` table), collected with the transition like ``R(s, a, s')`` in
    :class:`~rewardlab.mdp.TabularMDP` — so IRL can learn "reaching the goal is good" although
    an episode takes no action in its terminal states.

    Example:
        >>> import numpy as np
        >>> from rewardlab.mdp import TabularMDP
        >>> P = np.zeros((2, 1, 2)); P[0, 0] = [0.5, 0.5]; P[1, 0, 1] = 1.0
        >>> mdp = TabularMDP(P, np.zeros((2, 1)), 0.9, terminal=[1])
        >>> effective_reward(mdp, np.array([1.0, 4.0])).tolist()   # 1 + 0.5·4
        [[3.0], [0.0]]
    """
    n_s, n_a = mdp.n_states, mdp.n_actions
    table = np.asarray(r, dtype=np.float64)
    r_sa = table if table.ndim == 2 else np.repeat(table[:, None], n_a, axis=1)
    term = mdp.terminal
    if not term.any():
        return np.array(r_sa)
    arr = np.where(term, r_sa.mean(axis=1), 0.0)
    out = np.asarray(mdp.transitions @ arr).reshape(n_s, n_a) + r_sa
    out[term] = 0.0
    return out


def transition_reward(mdp: TabularMDP, r: FloatArray) -> FloatArray:
    """The IRL reward table as a dense ``R(s, a, s')`` ``(S, A, S)``: ``r(s[, a])`` plus, when
    ``s'`` is terminal, its entry reward ``r(s')``; 0 out of terminal states (see
    :func:`effective_reward`)."""
    n_a = mdp.n_actions
    table = np.asarray(r, dtype=np.float64)
    r_sa = table if table.ndim == 2 else np.repeat(table[:, None], n_a, axis=1)
    term = mdp.terminal
    arr = np.where(term, r_sa.mean(axis=1), 0.0)
    out = r_sa[:, :, None] + arr[None, None, :]
    out[term] = 0.0
    return np.asarray(out)


class Objective:
    """``f`` and ``∂f/∂r`` for one MDP, horizon and expert (see the module doc).

    Args:
        dyn: the dynamics.
        horizon: ``H`` or ``None``.
        initial: the learner's start distribution ``μ₀``.
        expert_omega: the expert's ``ω_E`` ``(S,)``: discounted occupancy of non-terminal states,
            discounted arrival probability of terminal states.
        expert_sa: the expert's discounted state–action occupancy ``(S, A)`` (non-terminal rows
            used), needed for state–action rewards with ``fit="occupancy"``.
        per_action: the reward table is ``(S, A)`` (else ``(S,)``).
        trajectory: Ziebart (2008) trajectory distribution instead of the causal one.
        epsilon: infinite horizon: soft value iteration accuracy.
        expert_per_step_sa: ``D_E[t](s, a)`` ``(T, S, A)`` for ``fit="likelihood"``.
    """

    def __init__(
        self,
        dyn: Dynamics,
        *,
        horizon: int | None,
        initial: FloatArray,
        expert_omega: FloatArray,
        expert_sa: FloatArray | None,
        per_action: bool,
        trajectory: bool = False,
        epsilon: float = 1e-10,
        expert_per_step_sa: FloatArray | None = None,
    ) -> None:
        self.dyn = dyn
        self.horizon = horizon
        self.initial = initial
        self.per_action = per_action
        self.trajectory = trajectory
        self.epsilon = epsilon
        n_a = dyn.n_actions
        term = dyn.terminal
        self._term_idx = np.flatnonzero(term)
        if dyn.has_terminal:
            # P(s'|s,a) into terminal states s', rows of terminal states zeroed: (S·A, n_term)
            cols = dyn.transitions[:, self._term_idx].tocsr()
            rows_term = np.repeat(term, n_a)
            self._p_arrive = sp.csr_matrix(sp.diags((~rows_term).astype(np.float64)) @ cols)
        self.expert_omega = np.asarray(expert_omega, dtype=np.float64)
        self._warm_v: FloatArray | None = None
        self._warm_d: FloatArray | None = None
        self.likelihood = expert_per_step_sa is not None
        if expert_per_step_sa is not None:
            self._setup_likelihood(np.asarray(expert_per_step_sa, dtype=np.float64))
        else:
            self._target_state = self.expert_omega
            if per_action:
                if expert_sa is None:
                    raise ValueError("state-action rewards need the expert's (S, A) occupancy")
                self._target_sa = self._expert_sa_table(expert_sa)
        #: the expert's ``ω_E(s, a)`` (terminal rows ``ω_E(s)/A``) that feature gaps compare with
        self.expert_omega_sa = (
            self._expert_sa_table(expert_sa) if per_action and expert_sa is not None else None
        )

    def _expert_sa_table(self, expert_sa: FloatArray) -> FloatArray:
        live, term = self.dyn.live, self.dyn.terminal
        tgt = np.where(live[:, None], np.asarray(expert_sa, dtype=np.float64), 0.0)
        tgt[term] = (self.expert_omega[term] / self.dyn.n_actions)[:, None]
        return np.asarray(tgt)

    def feature_gap(self, tp: TablePass, x: FloatArray) -> float:
        """``‖μ_π − μ_E‖∞``, ``μ = Σ_s ω(s)·x(s)`` (``Σ_{s,a} ω(s, a)·x(s, a)`` for state–action
        features): the learner's own occupancy from ``initial`` against the expert's — the same
        ``ω_π`` and ``ω_E`` as the occupancy gap, so with one-hot state features the two gaps are
        equal.

        Note:
            This is not the optimizer's gradient. With ``fit="likelihood"`` the gradient is
            ``μ̃_π − μ_E`` with the learner *restarted along the demonstrations* (see the module
            doc); it vanishes at the optimum even when no policy reproduces the demonstrated
            occupancy (sampled demonstrations of a stochastic MDP), while this gap does not.
        """
        if self.per_action:
            if tp.occupancy_sa is None or self.expert_omega_sa is None:
                raise ValueError("state-action features need both state-action occupancies")
            mu = np.einsum("sa,saf->f", tp.occupancy_sa - self.expert_omega_sa, x)
        else:
            mu = (tp.occupancy - self.expert_omega) @ x
        return float(np.abs(mu).max()) if mu.size else 0.0

    def _setup_likelihood(self, e: FloatArray) -> None:
        """Sources ``ρ_t``, log-likelihood weights ``γ^t D_E[t](s,a)`` and the gradient target."""
        dyn = self.dyn
        live, term = dyn.live, dyn.terminal
        n_t = e.shape[0]
        e_as = np.ascontiguousarray(e.transpose(0, 2, 1)) * live  # (T, A, S), acting steps only
        m = e_as.sum(axis=1)  # (T, S): demonstrated state distribution of acting steps
        disc = dyn.gamma ** np.arange(n_t, dtype=np.float64)
        w_bar = np.einsum("t,tas->as", disc, e_as)  # discounted expert (A, S) occupancy
        if self.horizon is None:
            # stationary values: every step's predicted next-state mass is subtracted, the last too
            self._w = w_bar
            self._w_state = w_bar.sum(axis=0)
            self._rho_bar = disc @ m - dyn.gamma * dyn.push(w_bar)
        else:
            rho = np.zeros((self.horizon + 1, dyn.n_states))
            rho[: min(n_t, self.horizon)] = m[: self.horizon]
            for t in range(1, min(n_t, self.horizon)):
                rho[t] -= dyn.push(e_as[t - 1])
            self._rho = rho
            self._w = disc[:, None, None] * e_as
            self._w_state = self._w.sum(axis=1)
        # gradient target: the expert's occupancy, and its *predicted* arrivals (see module doc)
        arrive = dyn.push(w_bar)
        target = np.where(live, w_bar.sum(axis=0), arrive)
        self._target_state = target
        if self.per_action:
            tgt = np.ascontiguousarray(w_bar.T)
            tgt[term] = (target[term] / dyn.n_actions)[:, None]
            self._target_sa = tgt

    def effective_reward(self, r: FloatArray) -> FloatArray:
        """``r_eff(s, a)`` of a reward table: ``r(s[, a])`` at non-terminal ``s`` plus the expected
        arrival reward ``Σ_{s' terminal} P(s'|s,a)·r(s')`` (0 at terminal ``s``).

        A terminal state's entry of the table is the reward for entering it, collected with the
        transition, as ``R(s, a, s')`` in :class:`~rewardlab.mdp.TabularMDP`. Returns ``(S, A)``
        or, for a state table without terminal states, ``(S, 1)``.
        """
        dyn = self.dyn
        if not dyn.has_terminal:
            return r if self.per_action else r[:, None]
        live = dyn.live
        arr = r[self._term_idx] if not self.per_action else r[self._term_idx].mean(axis=1)
        extra = np.asarray(self._p_arrive @ arr).reshape(dyn.n_states, dyn.n_actions)
        base = r * live[:, None] if self.per_action else (r * live)[:, None]
        return np.asarray(base + extra)

    def _omega(self, d_live_disc: FloatArray, arrive: FloatArray) -> FloatArray:
        if not self.dyn.has_terminal:
            return d_live_disc
        return np.where(self.dyn.live, d_live_disc, arrive)

    def table_pass(self, r: FloatArray) -> TablePass:
        """Evaluate a reward table ``r`` — ``(S,)`` or ``(S, A)``."""
        dyn, h = self.dyn, self.horizon
        r_sa = self.effective_reward(r)
        term = dyn.has_terminal
        if h is None:
            v, q, pi, _ = dyn.soft_infinite(r_sa, values=self._warm_v, epsilon=self.epsilon)
            self._warm_v = v
            d_disc = dyn.visitation_infinite(pi, self.initial, warm=self._warm_d)
            self._warm_d = d_disc
            omega = self._omega(d_disc, self._arrivals_inf(d_disc, pi) if term else d_disc)
            if self.likelihood:
                value = -(np.vdot(self._w, q.T) - float(self._w_state @ v))
                g_disc = dyn.visitation_infinite(pi, self._rho_bar)
                g_omega = self._omega(g_disc, self._arrivals_inf(g_disc, pi) if term else g_disc)
            else:
                value = float(self.initial @ v)
                g_disc, g_omega = d_disc, omega
            g_sa = g_disc[:, None] * pi if self.per_action else None
            omega_sa = d_disc[:, None] * pi if self.per_action else None
        else:
            vs, qs, pi = dyn.soft_backward(r_sa, h, trajectory=self.trajectory)
            d, d_disc = dyn.visitation(pi, h, self.initial)
            disc = dyn.discounts(h)
            omega = self._omega(d_disc, disc @ (d[1:] - d[:-1]) if term else d_disc)
            if self.likelihood:
                q_as = qs.transpose(0, 2, 1)
                value = -(np.vdot(self._w, q_as) - np.vdot(self._w_state, vs))
                g_d = self._restarted(pi, h)
                g_disc = disc @ g_d[:h]
                arrive = disc @ (g_d[1:] - g_d[:-1] - self._rho[1:]) if term else g_disc
                g_omega = self._omega(g_disc, arrive)
            else:
                value = float(self.initial @ vs[0])
                g_d, g_disc, g_omega = d, d_disc, omega
            g_sa = dyn.state_action(g_d, pi, h) if self.per_action else None
            omega_sa = dyn.state_action(d, pi, h) if self.per_action else None
        if omega_sa is not None:
            omega_sa = np.array(omega_sa)
            if term:
                omega_sa[dyn.terminal] = (omega[dyn.terminal] / dyn.n_actions)[:, None]
        if self.per_action:
            assert g_sa is not None
            if term:
                g_sa[dyn.terminal] = (g_omega[dyn.terminal] / dyn.n_actions)[:, None]
            grad = g_sa - self._target_sa
            if not self.likelihood:
                value -= float(np.sum(self._target_sa * r))
        else:
            grad = g_omega - self._target_state
            if not self.likelihood:
                value -= float(self._target_state @ r)
        diff = omega - self.expert_omega
        gap = float(np.abs(diff).max()) if diff.size else 0.0
        return TablePass(float(value), grad, omega, pi, gap, omega_sa)

    def _arrivals_inf(self, d: FloatArray, pi: FloatArray) -> FloatArray:
        """``Σ_t γ^t`` (mass entering each state from non-terminal states at step ``t``)."""
        dyn = self.dyn
        return dyn.push((d * dyn.live) * pi.T)

    def _restarted(self, pi: FloatArray, horizon: int) -> FloatArray:
        """``D̃`` of the likelihood fit: the learner restarted along the demonstrations."""
        dyn = self.dyn
        d = np.empty((horizon + 1, dyn.n_states))
        rho = self._rho
        d[0] = rho[0]
        pit3 = pi.transpose(0, 2, 1)
        for t in range(horizon):
            d[t + 1] = dyn.push(d[t] * pit3[t])
            d[t + 1] += rho[t + 1]
        return d
