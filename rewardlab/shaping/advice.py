"""Look-ahead advice: shaping with a state–action potential (Wiewiora, Cottrell & Elkan, 2003).

``F_t = γ·Φ(s_{t+1}, a_{t+1}) − Φ(s_t, a_t)``, with

* ``Φ(s_{t+1}, a_{t+1}) := 0`` when the step **terminated** (the episode has no next action);
* on **truncation**, ``Φ`` of the real final observation and of the action the policy *would*
  take there (the learner bootstraps from ``Q(s_T, a_T)``);
* ``a_{t+1}`` is the action of the policy whose Q-values the learner bootstraps from: the
  behaviour action for SARSA-style learners, the corrected greedy action (below) for Q-learning.

What it guarantees (the derivation, for any policy π choosing ``a_{t+1}``): the shaped return
from ``(s_0, a_0)`` telescopes to ``G − Φ(s_0, a_0)`` (plus ``γ^T·Φ(s_T, a_T)`` if truncated at
T), so ``Q^π_shaped(s, a) = Q^π(s, a) − Φ(s, a)``; at the optimum
``Q*_shaped(s, a) = Q*(s, a) − Φ(s, a)``. Unlike state potentials, ``Φ(s, a)`` differs between
the actions of one state, so **the greedy policy on Q_shaped is not the original optimal
policy**: the agent must act on ``Q_shaped(s, a) + Φ(s, a)`` (:func:`corrected_greedy`), which
equals ``Q*(s, a)`` at the fixed point. Without the correction there is no guarantee — it picks
``argmax_a [Q*(s, a) − Φ(s, a)]``, penalizing exactly the advised actions.

Note:
    What is *not* guaranteed: (1) the uncorrected greedy policy (``rl.verify.advice_invariance``
    shows a counterexample and its regret); (2) anything for a learner that bootstraps from a
    different action than the ``a_{t+1}`` used in ``F`` (e.g. Q-learning's ``max_b Q(s', b)``
    with ``F`` built from the ε-greedy behaviour action); (3) anything about learning speed;
    (4) policy-gradient learners: their advantage ``Q_shaped − V_shaped`` is shifted by
    ``−(Φ(s, a) − E_π Φ(s, ·))``, which needs the analogous correction on the advantage.
    Exploration is free to pick any action: with SARSA-style ``a_{t+1}`` (the action actually
    taken next) the agent learns ``Q^π − Φ`` for its own behaviour policy π, and the correction
    recovers ``Q^π`` — what unshaped SARSA would learn.

Example:
    >>> import numpy as np
    >>> advice = LookAheadAdvice(lambda obs, a: obs[:, 0] * (a == 1), gamma=0.99)
    >>> s, a = np.array([[-1.0]]), np.array([1])
    >>> s2, a2 = np.array([[-0.5]]), np.array([1])
    >>> advice.shaping(s, a, s2, a2, terminated=np.array([False])).round(10).tolist()
    [0.505]
    >>> advice.shaping(s, a, s2, a2, terminated=np.array([True])).tolist()  # Φ = 0 at the end
    [1.0]
    >>> corrected_greedy(np.array([[1.0, 0.6]]), np.array([[0.0, 0.5]])).tolist()
    [1]
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rewardlab.checks import check_gamma
from rewardlab.errors import EnvInterfaceError, InvalidParameterError, TermShapeError

__all__ = [
    "LookAheadAdvice",
    "StateActionPotential",
    "StateActionTable",
    "advice_reward",
    "as_state_action_potential",
    "corrected_greedy",
]


def advice_reward(phi_sa_t: Any, phi_sa_tp1: Any, terminated_t: Any, gamma: float) -> Any:
    """``F_t = γ·Φ(s_{t+1}, a_{t+1})·[not terminated_t] − Φ(s_t, a_t)`` (Wiewiora et al., 2003).

    Float64 ``(N,)`` arrays (``terminated_t`` a bool array) or Python floats (a bool). A terminal
    next potential is replaced by 0 (not multiplied by 0), so a non-finite value there does not
    leak into the reward.

    Example:
        >>> advice_reward(np.array([-1.0]), np.array([-0.5]), np.array([False]), 0.99).tolist()
        [0.505]
        >>> advice_reward(-1.0, 7.0, True, 0.99)
        1.0
    """
    if terminated_t is True:
        phi_sa_tp1 = 0.0
    elif terminated_t is not False:
        phi_sa_tp1 = np.where(terminated_t, 0.0, phi_sa_tp1)
    return gamma * phi_sa_tp1 - phi_sa_t


def corrected_greedy(q: Any, phi: Any) -> np.ndarray:
    """``π(s) = argmax_a [Q_shaped(s, a) + Φ(s, a)]``: the action look-ahead advice requires.

    ``q`` and ``phi`` have the same shape ``(..., A)`` (an ``(S, A)`` table each, or a batch of
    observations' Q-values and potentials). Ties go to the lowest action index. With ``q`` the
    shaped optimal Q (``Q* − Φ``) this is the original optimal policy.

    Example:
        >>> corrected_greedy([[1.0, 0.6]], [[0.0, 0.5]]).tolist()  # 1.0 + 0 < 0.6 + 0.5
        [1]
    """
    qa = np.asarray(q, dtype=np.float64)
    pa = np.asarray(phi, dtype=np.float64)
    if qa.shape != pa.shape or qa.ndim == 0:
        raise TermShapeError(
            f"corrected_greedy: q has shape {qa.shape} and phi {pa.shape}; both must be (..., A), "
            "the same shape (phi[s, a] = Φ(s, a) for every action)."
        )
    return np.asarray(np.argmax(qa + pa, axis=-1), dtype=np.int64)


class StateActionPotential:
    """``Φ(s, a)`` from a function of the batched observation and action: ``fn(obs, action)``.

    The function receives observations and actions with a leading env axis and returns one
    float per env.
    """

    def __init__(self, fn: Callable[[Any, Any], Any]) -> None:
        if not callable(fn):
            raise InvalidParameterError(
                f"StateActionPotential: expected a function (obs, action) -> array (N,), got "
                f"{fn!r}."
            )
        self.fn = fn

    def __call__(self, obs: Any, action: Any) -> Any:
        return self.fn(obs, action)

    def __repr__(self) -> str:
        return f"StateActionPotential({getattr(self.fn, '__qualname__', self.fn)})"


class StateActionTable(StateActionPotential):
    """A table ``Φ(s, a) = values[s, a]`` (shape ``(S, A)``) for discrete states and actions."""

    def __init__(self, values: Any) -> None:
        arr = np.asarray(values, dtype=np.float64)
        if arr.ndim != 2 or arr.size == 0:
            raise InvalidParameterError(
                f"StateActionTable: values must be a non-empty (S, A) array, got shape {arr.shape}."
            )
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            s, a = (int(x) for x in bad[0])
            raise InvalidParameterError(
                f"StateActionTable: values[{s}, {a}] = {arr[s, a]!r} is not finite."
            )
        self.values = arr
        super().__init__(self._lookup)

    def _lookup(self, obs: Any, action: Any) -> Any:
        s, a = np.asarray(obs), np.asarray(action)
        n_s, n_a = self.values.shape
        for what, x, n in (("observation", s, n_s), ("action", a, n_a)):
            if not np.issubdtype(x.dtype, np.integer):
                raise EnvInterfaceError(
                    f"StateActionTable needs integer {what}s (Discrete spaces), got dtype "
                    f"{x.dtype}."
                )
            bad = (x < 0) | (x >= n)
            if bad.any():
                i = int(np.argmax(bad.reshape(-1)))
                raise EnvInterfaceError(
                    f"StateActionTable: {what} of env {i} is {int(x.reshape(-1)[i])}, outside "
                    f"the table's {n} {what}s (shape {self.values.shape})."
                )
        return self.values[s, a]

    def __repr__(self) -> str:
        return f"StateActionTable(shape={self.values.shape})"


def as_state_action_potential(spec: Any) -> StateActionPotential:
    """``spec`` as a :class:`StateActionPotential` (a function ``(obs, action)`` or a table)."""
    if isinstance(spec, StateActionPotential):
        return spec
    if callable(spec):
        return StateActionPotential(spec)
    if isinstance(spec, (list, tuple, np.ndarray)):
        return StateActionTable(spec)
    raise InvalidParameterError(
        f"expected a state-action potential: a function (obs, action) -> array (N,) or an (S, A) "
        f"table, got {spec!r}."
    )


class LookAheadAdvice:
    """Look-ahead advice ``F = γ·Φ(s', a') − Φ(s, a)`` (see the module docstring).

    Not a :class:`~rewardlab.terms.base.Term`: ``F_t`` needs ``a_{t+1}``, which no env wrapper
    knows when step ``t`` returns. Use it in the learner's update (:meth:`shaping` from
    ``(s, a, s', a')``), or through :class:`rewardlab.wrappers.advice.AdviceEnv` /
    :class:`~rewardlab.wrappers.advice.VectorAdviceEnv`, which deliver each ``F_t`` one step late
    in ``info``; act with :meth:`act` (or :func:`corrected_greedy`).

    Args:
        potential: ``Φ(s, a)``: a function ``(obs, action) -> (N,)`` over batches with a leading
            env axis, a :class:`StateActionPotential`, or an ``(S, A)`` table.
        gamma: the shaping discount; it **must equal the learner's discount**.
    """

    def __init__(self, potential: Any, gamma: float) -> None:
        self.potential = as_state_action_potential(potential)
        self.gamma = check_gamma(gamma, "LookAheadAdvice")

    def phi(self, obs: Any, action: Any) -> np.ndarray:
        """``Φ(obs, action)`` as float64 ``(N,)``, N the leading axis of ``action``."""
        act = np.asarray(action)
        n = act.shape[0] if act.ndim else 1
        phi = np.asarray(self.potential(obs, action), dtype=np.float64)
        if phi.shape != (n,):
            raise TermShapeError(
                f"LookAheadAdvice: the potential {self.potential!r} returned shape {phi.shape}; "
                f"expected ({n},), one value per env (obs and action have a leading env axis)."
            )
        return phi

    def shaping(
        self, obs: Any, action: Any, next_obs: Any, next_action: Any, terminated: Any
    ) -> np.ndarray:
        """``F`` for a batch of ``(s, a, s', a')`` (the learner-side form), float64 ``(N,)``.

        ``terminated`` (bool ``(N,)``) sets ``Φ(s', a') = 0``; ``next_action`` is then ignored
        (pass any valid action). On truncation pass the action the policy takes at the real
        final observation.
        """
        term = np.asarray(terminated, dtype=bool)
        phi_t = self.phi(obs, action)
        phi_tp1 = self.phi(next_obs, next_action)
        if term.shape != phi_t.shape:
            raise TermShapeError(
                f"LookAheadAdvice.shaping: terminated has shape {term.shape}, expected "
                f"{phi_t.shape} (one flag per transition)."
            )
        return np.asarray(advice_reward(phi_t, phi_tp1, term, self.gamma), dtype=np.float64)

    def action_potentials(self, obs: Any, n_actions: int) -> np.ndarray:
        """``Φ(obs, a)`` for every discrete action ``a < n_actions``: float64 ``(N, A)``."""
        if isinstance(n_actions, bool) or not isinstance(n_actions, (int, np.integer)):
            raise InvalidParameterError(
                f"LookAheadAdvice.action_potentials: n_actions must be an int >= 1, got "
                f"{n_actions!r}."
            )
        if n_actions < 1:
            raise InvalidParameterError(
                f"LookAheadAdvice.action_potentials: n_actions must be >= 1, got {n_actions}."
            )
        n = len(obs) if not isinstance(obs, dict) else len(next(iter(obs.values())))
        cols = [self.phi(obs, np.full(n, a, dtype=np.int64)) for a in range(int(n_actions))]
        return np.stack(cols, axis=1)

    def act(self, q_shaped: Any, obs: Any) -> np.ndarray:
        """The corrected greedy action ``argmax_a [Q_shaped(obs, a) + Φ(obs, a)]``, int ``(N,)``.

        ``q_shaped`` is the learner's ``(N, A)`` Q-values (learned with this advice).
        """
        q = np.asarray(q_shaped, dtype=np.float64)
        if q.ndim != 2:
            raise TermShapeError(
                f"LookAheadAdvice.act: q_shaped must be (N, A), got shape {q.shape}."
            )
        return corrected_greedy(q, self.action_potentials(obs, q.shape[1]))

    def __repr__(self) -> str:
        return f"LookAheadAdvice(potential={self.potential!r}, gamma={self.gamma})"
