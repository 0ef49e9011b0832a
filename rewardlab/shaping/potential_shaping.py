"""Potential-based reward shaping (Ng, Harada & Russell, 1999), correct at episode boundaries.

``F(s_t, a_t, s_{t+1}) = γ·Φ(s_{t+1}, t+1) − Φ(s_t, t)``, with

* ``Φ(s_{t+1}) := 0`` when the step **terminated** — the value of a terminal state is 0, and a
  non-zero terminal potential breaks invariance for γ < 1 because its weight ``γ^T`` depends on
  when the episode ends;
* ``Φ(s_{t+1})`` of the **real final observation** when the step was **truncated** (time limit):
  the learner bootstraps from that state, so it must carry its potential; the reset observation
  of the next episode is never used;
* no shaping at all on Gymnasium's NEXT_STEP autoreset steps, which carry no transition.

With these rules the discounted shaped return of any episode telescopes:
``Σ_{t<T} γ^t F_t = −Φ(s_0)`` if it terminated, and ``γ^T·Φ(s_T) − Φ(s_0)`` if truncated at T.
Hence ``Q*_shaped(s, a) = Q*(s, a) − Φ(s)`` and ``V*_shaped(s) = V*(s) − Φ(s)`` — note the minus
sign — and the greedy policies are identical. The proof is this telescoping sum over a
trajectory, not "both actions differ by the same F" (F depends on the action through s').

γ must equal the learner's discount; ``rl.lint`` checks it.

Example:
    >>> import numpy as np
    >>> from rewardlab.transition import Transition, step_index1
    >>> shaping = PotentialShaping(lambda obs: obs[:, 0], gamma=0.99)
    >>> tr = Transition.single(np.array([-1.0]), 0, np.array([-0.5]), 0.0, False, False)
    >>> round(float(shaping(tr)[0]), 10)   # 0.99·(−0.5) − (−1.0) = 0.505, not 0.495
    0.505
    >>> tr = Transition.single(np.array([-1.0]), 0, np.array([-0.5]), 0.0, True, False)
    >>> float(shaping(tr)[0])               # terminated: Φ(s') = 0
    1.0
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from rewardlab.checks import check_gamma
from rewardlab.errors import TermShapeError
from rewardlab.shaping.potentials import Potential, StatePotential, as_potential
from rewardlab.terms.base import Term
from rewardlab.transition import Transition, step_index1

if TYPE_CHECKING:
    from rewardlab.shaping.advice import LookAheadAdvice

__all__ = ["PotentialCache", "PotentialShaping", "shaping_reward", "shaping_reward1"]

_FLOAT64 = np.dtype(np.float64)


def shaping_reward(phi_t: Any, phi_tp1: Any, terminated_t: Any, gamma: float) -> Any:
    """``F_t = γ·Φ(s_{t+1})·[not terminated_t] − Φ(s_t)``: the one definition of the formula.

    The same expression serves both loop shapes: float64 ``(N,)`` arrays (``terminated_t`` a bool
    array, or the plain ``False`` when no env terminated) and Python floats for a single env
    (``terminated_t`` a bool). A terminal next potential is replaced by 0 (not multiplied by 0),
    so a non-finite potential at a terminal state does not leak into the reward.

    Example:
        >>> shaping_reward(np.array([-1.0]), np.array([-0.5]), np.array([False]), 0.99).tolist()
        [0.505]
        >>> shaping_reward(-1.0, -0.5, True, 0.99)
        1.0
    """
    if terminated_t is True or terminated_t is False:
        return shaping_reward1(phi_t, phi_tp1, terminated_t, gamma)
    return gamma * np.where(terminated_t, 0.0, phi_tp1) - phi_t


def shaping_reward1(phi_t: float, phi_tp1: float, terminated_t: bool, gamma: float) -> float:
    """:func:`shaping_reward` on floats: ``F_t = γ·(0 if terminated_t else Φ(s_{t+1})) − Φ(s_t)``.

    The scalar loop shape of the same formula; plain Python that numba also compiles (the reward
    pipeline's fused kernel, :mod:`rewardlab.pipeline_numba`, calls it per env).

    Example:
        >>> shaping_reward1(-1.0, -0.5, False, 0.99), shaping_reward1(-1.0, float("nan"), True, 0.9)
        (0.505, 1.0)
    """
    return gamma * (0.0 if terminated_t else phi_tp1) - phi_t


class PotentialCache:
    """Per-env memory of ``Φ(s_{t+1})`` so it is reused as ``Φ(s_t)`` on the next step.

    Each observation's potential is therefore evaluated once, when it is first seen. This halves
    the cost of shaping and makes the telescoping identity exact even for a potential that changes
    during training (a learned value function): every state keeps the potential it was given when
    it was reached (dynamic shaping, Devlin & Kudenko, 2012).
    """

    __slots__ = ("all_ok", "ok", "values")

    def __init__(self, num_envs: int) -> None:
        self.values = np.zeros(num_envs)
        self.ok = np.zeros(num_envs, dtype=bool)
        self.all_ok = False

    def invalidate(self, mask: np.ndarray | None = None) -> None:
        """Forget the cached potentials of the envs in ``mask`` (all if None)."""
        if mask is None:
            self.ok[:] = False
        else:
            np.copyto(self.ok, False, where=mask)
        self.all_ok = False


class PotentialShaping(Term):
    """The potential-based shaping term ``F = γ·Φ(s') − Φ(s)`` (see the module docstring).

    Args:
        potential: a function of the batched observation ``obs -> (N,)``, a
            :class:`~rewardlab.shaping.potentials.Potential` (``TimePotential`` for ``Φ(s, t)``,
            ``TablePotential``, ``NegativeDistance``), or a 1-D table over discrete states.
        gamma: the discount of the shaping; it **must equal the learner's discount** — with any
            other value the shaped return no longer telescopes and the optimal policy can change.

    Note:
        Scaling the term by a weight ``w`` (``rl.Reward(..., weights={"shaping": w})``) is shaping
        with ``w·Φ``: still potential-based. Adding any non-potential term is not.

    Note:
        The term's name belongs to the :class:`~rewardlab.Reward` that holds it (one term object
        may serve several rewards under different names); the Reward or pipeline that evaluates
        it names it in error messages.
    """

    potential_based = True
    bounded = True

    def __init__(self, potential: Any, gamma: float) -> None:
        self.potential = potential
        self._gamma = check_gamma(gamma, "PotentialShaping")

    @property
    def gamma(self) -> float:
        """The shaping's discount γ, fixed at construction (read-only: the reward pipeline's
        fused step packs it once; build a new term for another γ)."""
        return self._gamma

    @staticmethod
    def look_ahead(potential: Any, gamma: float) -> LookAheadAdvice:
        """Look-ahead advice with a state–action potential ``Φ(s, a)`` (Wiewiora et al., 2003).

        ``F = γ·Φ(s', a') − Φ(s, a)`` needs the next action, so it is not a term of this
        kind: this returns a :class:`~rewardlab.shaping.advice.LookAheadAdvice`, and the agent
        must act on ``Q_shaped(s, a) + Φ(s, a)`` (see :mod:`rewardlab.shaping.advice`).
        """
        from rewardlab.shaping.advice import LookAheadAdvice

        return LookAheadAdvice(potential, gamma)

    @property
    def potential(self) -> Potential:
        """Φ, as a :class:`~rewardlab.shaping.potentials.Potential` (it may be replaced)."""
        return self._potential

    @potential.setter
    def potential(self, potential: Any) -> None:
        self._potential: Potential = as_potential(potential)
        # A plain state potential ignores t: call its function directly and skip building t.
        pot = self._potential
        self._state_fn = pot.fn if type(pot) is StatePotential else None

    @property
    def needs_step_index(self) -> bool:
        """Whether Φ is evaluated with the episode step ``t`` (every potential but a plain state
        function ``Φ(s)``, which is called without building ``t``)."""
        return self._state_fn is None

    @property
    def state_function(self) -> Callable[[Any], Any] | None:
        """The plain function ``Φ(s)`` of a state potential (called as is; check its values with
        :meth:`potential_values`), or None for any other potential (use :meth:`evaluate`)."""
        return self._state_fn

    def evaluate(self, obs: Any, t: np.ndarray, num_envs: int) -> np.ndarray:
        """``Φ(obs, t)`` as float64 ``(N,)``; raises :class:`TermShapeError` on a wrong shape.

        No name is stored or given here: one term object may sit in several rewards under
        different names, and the Reward or pipeline that evaluates it adds its name and where
        (:func:`rewardlab.reward.report_term_failure`).
        """
        fn = self._state_fn
        return self.potential_values(
            fn(obs) if fn is not None else self._potential(obs, t), num_envs
        )

    def potential_values(self, phi: Any, num_envs: int) -> np.ndarray:
        """What the potential returned, as float64 ``(N,)`` (a float64 array of that shape is
        returned as is); raises :class:`TermShapeError` on a wrong shape."""
        if type(phi) is not np.ndarray:
            phi = np.asarray(phi, dtype=np.float64)
        elif phi.dtype is not _FLOAT64:  # float32 observations give float32 potentials
            phi = phi.astype(_FLOAT64)  # a third of np.asarray's cost; the same values
        if phi.shape != (num_envs,):
            raise TermShapeError(
                f"the potential {self.potential!r} returned shape {phi.shape}; "
                f"expected ({num_envs},), one value per env (observations have a leading env "
                "axis: index with obs[..., i], reduce with .sum(-1))."
            )
        return phi

    def evaluate_next(
        self, next_obs: Any, t: np.ndarray, valid: np.ndarray, all_valid: bool
    ) -> np.ndarray:
        """``Φ(s_{t+1}, t+1)`` for a batch: at ``t + 1`` where ``valid``, at 0 on autoreset steps
        (``next_obs`` is then the reset observation); ``t`` is not built for a state potential."""
        if self._state_fn is not None:  # Φ(s) ignores t
            t_next = t
        else:
            t_next = t + 1 if all_valid else np.where(valid, t + 1, 0)
        return self.evaluate(next_obs, t_next, t.shape[0])

    def __call__(self, tr: Transition) -> np.ndarray:
        """Shaping for a batch, evaluating both potentials (no cache)."""
        n = tr.num_envs
        phi_t = self.evaluate(tr.obs, tr.t, n)
        phi_tp1 = self.evaluate(tr.next_obs, tr.t + 1, n)
        return np.where(tr.valid, shaping_reward(phi_t, phi_tp1, tr.terminated, self._gamma), 0.0)

    def step(self, tr: Transition, cache: PotentialCache) -> tuple[np.ndarray, np.ndarray]:
        """Shaping for a batch using and refreshing ``cache``; returns ``(F, Φ(s_t))``.

        ``Φ(s_t)`` comes from the cache where the previous step of the same episode left it;
        ``Φ(s_{t+1})`` is evaluated and stored for the next step. On NEXT_STEP autoreset steps
        (``valid`` False) ``F = 0`` and the reset observation's ``Φ(s_0, 0)`` is stored.
        """
        n = tr.num_envs
        phi_t = cache.values
        if not cache.all_ok:
            # Φ(s_t) is needed only where the transition is real; after a NEXT_STEP autoreset
            # the reset step refreshes the cache with Φ(s_0) without evaluating the final obs.
            need = ~cache.ok & tr.valid
            if np.count_nonzero(need):
                phi_t = np.where(need, self.evaluate(tr.obs, tr.t, n), phi_t)
        phi_tp1 = self.evaluate_next(tr.next_obs, tr.t, tr.valid, tr.all_valid)
        terminated = tr.terminated if tr.any_terminated else False
        f = shaping_reward(phi_t, phi_tp1, terminated, self._gamma)
        if not tr.all_valid:
            np.copyto(f, 0.0, where=~tr.valid)  # f is a fresh array
        cache.values = phi_tp1
        if not cache.all_ok:
            cache.ok[:] = True
            cache.all_ok = True
        return f, phi_t

    def step_one(
        self, obs: Any, next_obs: Any, t: int, terminated: bool, cache: PotentialCache
    ) -> float:
        """:meth:`step` for a batch of one env (``valid``), returning ``F`` as a Python float.

        ``obs`` and ``next_obs`` are batched (leading axis 1), ``t`` the episode step (an
        ``int``) and ``terminated`` a bool. The same cache and the same formula
        (:func:`shaping_reward`) on Python floats: the single-env loop shape of the reward
        pipeline, which needs no :class:`~rewardlab.transition.Transition` for it.
        """
        if cache.all_ok:
            phi_t = cache.values.item()
        else:
            if cache.ok[0]:
                phi_t = cache.values.item()
            else:
                phi_t = self.evaluate(obs, step_index1(t), 1).item()
            cache.ok[0] = True
            cache.all_ok = True
        fn = self._state_fn
        if fn is None:
            phi_tp1 = self.evaluate(next_obs, step_index1(t + 1), 1)
        else:  # Φ(s) ignores t
            phi_tp1 = fn(next_obs)
            if type(phi_tp1) is not np.ndarray or phi_tp1.dtype is not _FLOAT64:
                phi_tp1 = self.potential_values(phi_tp1, 1)
            elif phi_tp1.shape != (1,):
                phi_tp1 = self.potential_values(phi_tp1, 1)
        cache.values = phi_tp1
        return shaping_reward1(phi_t, phi_tp1.item(), terminated, self._gamma)

    def _params(self) -> dict[str, Any]:
        return {"potential": self.potential, "gamma": self.gamma}
