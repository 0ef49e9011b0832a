"""Auxiliary ("helper") terms: effort, smoothness, safety, progress, alive bonus.

Each is a small pure function of the transition batch; its formula is in its docstring. Each is
logged separately in ``info["reward_terms"]`` so that its effect can be validated with and without
it.

Example:
    >>> import numpy as np
    >>> from rewardlab.transition import Transition
    >>> tr = Transition.single(np.zeros(2), np.array([0.5, -1.0]), np.ones(2), 0.0, False,
    ...                        False, prev_action=np.array([0.5, 0.0]))
    >>> ActionCost(scale=0.1)(tr).tolist(), ActionSmoothness(scale=1.0)(tr).tolist()
    ([-0.125], [-1.0])
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rewardlab.checks import check_finite, check_positive
from rewardlab.errors import EnvInterfaceError, InvalidParameterError
from rewardlab.terms.base import Term, as_extractor
from rewardlab.transition import Transition, as_float_array

__all__ = [
    "ActionCost",
    "ActionSmoothness",
    "AliveBonus",
    "ForwardProgress",
    "ProgressBonus",
    "RegionPenalty",
    "SafetyPenalty",
]


def _continuous_actions(action: Any, n: int, where: str) -> np.ndarray:
    if isinstance(action, (dict, tuple)):
        raise EnvInterfaceError(f"{where} needs Box actions, got a {type(action).__name__}.")
    a = np.asarray(action)
    if a.dtype.kind != "f":
        raise EnvInterfaceError(
            f"{where} needs continuous (float) actions, got dtype {a.dtype}. An effort cost on "
            "discrete action indices is meaningless; give ActionCost(costs=[...]) the effort of "
            "each action, or use a TableReward over (s, a)."
        )
    return a.reshape(n, -1)


class ActionCost(Term):
    """Effort cost: ``r_t = −scale · ‖a_t‖₂²`` for continuous actions.

    For discrete actions pass ``costs``, the effort of each action index:
    ``r_t = −scale · costs[a_t]`` (LunarLander's fuel: NOOP free, main engine dearer).
    Bounded when the action space is bounded (the usual ``Box`` case).

    Args:
        scale: positive weight.
        costs: per-action effort for ``Discrete`` actions (finite, ≥ 0).
    """

    def __init__(self, scale: float = 1.0, costs: Any = None) -> None:
        self._scale = check_positive(scale, "scale", "ActionCost")
        self._costs: np.ndarray | None = None
        if costs is not None:
            arr = np.array(costs, dtype=np.float64)  # a copy: made read-only below
            if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or (arr < 0).any():
                raise InvalidParameterError(
                    f"ActionCost: costs must be a non-empty 1-D list of finite values >= 0 (one "
                    f"per discrete action), got {costs!r}."
                )
            arr.flags.writeable = False
            self._costs = arr
            self._neg_costs = -self._scale * arr
            self._neg_costs.flags.writeable = False
            self._neg_costs_list: list[float] = self._neg_costs.tolist()

    # read-only: the table −scale·costs is computed once, for the batched, single-env and fused
    # loop shapes alike; build a new ActionCost for another scale or table
    @property
    def scale(self) -> float:
        """The multiplier of the effort, fixed at construction."""
        return self._scale

    @property
    def costs(self) -> np.ndarray | None:
        """The per-action effort table (read-only array), or None for continuous actions."""
        return self._costs

    def action_table(self) -> np.ndarray:
        """The term's value for each discrete action, ``−scale·costs[a]`` (read-only array)."""
        if self._costs is None:
            raise InvalidParameterError(
                "ActionCost.action_table: this ActionCost has no costs= table (continuous "
                "actions: the term is −scale·‖a‖²)."
            )
        return self._neg_costs

    def __call__(self, tr: Transition) -> np.ndarray:
        if self.costs is not None:
            a = np.asarray(tr.action)
            if a.shape != (tr.num_envs,) or a.dtype.kind not in "iu":
                raise EnvInterfaceError(
                    f"ActionCost with costs= needs discrete actions of shape ({tr.num_envs},), "
                    f"got dtype {a.dtype} and shape {a.shape}."
                )
            # The lookup raises for a >= len(costs); negatives (which would wrap) are checked
            # without a reduction (cheaper than a.min() on a hot path).
            try:
                out = self._neg_costs[a]
                if not (a.item() < 0 if a.shape[0] == 1 else np.count_nonzero(a < 0)):
                    return out
            except IndexError:
                pass
            bad = (a < 0) | (a >= self.costs.size)
            i = int(np.argmax(bad))
            raise EnvInterfaceError(
                f"ActionCost: action {int(a[i])} of env {i} has no entry in costs (length "
                f"{self.costs.size})."
            )
        a = _continuous_actions(tr.action, tr.num_envs, "ActionCost")
        return np.add.reduce(a * a, axis=1) * -self.scale

    def cost_one(self, action: Any) -> float | None:
        """The term for one env's discrete action (a plain ``int`` or batched ``(1,)``), a float.

        The single-env loop shape of the reward pipeline: the same table ``−scale·costs[a]``
        (the values of ``__call__``, as floats). Returns None where that shortcut does not apply
        (no ``costs``, not an integer ``(1,)`` array, an index outside the table): the caller
        then evaluates the term on a :class:`~rewardlab.transition.Transition`, which checks
        the action and raises the error that names it.
        """
        if self._costs is None:
            return None
        if type(action) is int:
            a = action
        elif type(action) is np.ndarray and action.shape == (1,) and action.dtype.kind in "iu":
            a = action.item()
        else:
            return None
        if 0 <= a < len(self._neg_costs_list):
            return self._neg_costs_list[a]
        return None

    def _params(self) -> dict[str, Any]:
        return {"scale": self.scale}


class ActionSmoothness(Term):
    """Penalty on the change of action: ``r_t = −scale · ‖a_t − a_{t−1}‖₂²`` (0 on the first step).

    Note:
        This term is **non-Markovian** unless ``a_{t−1}`` is part of the observation: the same
        ``(s_t, a_t)`` earns different rewards depending on the previous action, which the policy
        cannot see. Wrap the env in :class:`rewardlab.wrappers.PreviousActionObservation` to append
        it; the linter flags the term otherwise.
    """

    markovian = False

    def __init__(self, scale: float = 1.0) -> None:
        self.scale = check_positive(scale, "scale", "ActionSmoothness")

    def __call__(self, tr: Transition) -> np.ndarray:
        n = tr.num_envs
        if tr.prev_action is None:
            return np.zeros(n)
        a = _continuous_actions(tr.action, n, "ActionSmoothness")
        d = a - _continuous_actions(tr.prev_action, n, "ActionSmoothness")
        return np.where(tr.has_prev, -self.scale * np.einsum("ij,ij->i", d, d), 0.0)

    def _params(self) -> dict[str, Any]:
        return {"scale": self.scale}


class SafetyPenalty(Term):
    """Penalty for clearance below a margin: ``r_t = −scale · max(0, margin − c(s_{t+1}))``.

    ``c`` is the clearance (distance to the nearest obstacle, say), given as a function of the
    batched next observation, an observation index, or an ``info`` key (a ``str``).

    Args:
        clearance: function ``next_obs -> (N,)``, an int index into the observation, or the name
            of an ``info`` key.
        margin: the clearance below which the penalty starts (> 0).
        scale: penalty per unit of clearance violated.
    """

    def __init__(self, clearance: Any, margin: float, scale: float = 1.0) -> None:
        self.info_key = clearance if isinstance(clearance, str) else None
        self.clearance = None if self.info_key else as_extractor(clearance, "SafetyPenalty")
        self.margin = check_positive(margin, "margin", "SafetyPenalty")
        self.scale = check_positive(scale, "scale", "SafetyPenalty")

    def __call__(self, tr: Transition) -> np.ndarray:
        if self.info_key is not None:
            c = tr.info_array(self.info_key)
            missing = np.isnan(c) & tr.valid
            if missing.any():
                raise EnvInterfaceError(
                    f"SafetyPenalty: info key {self.info_key!r} is missing for env "
                    f"{int(np.argmax(missing))}; the env must report it on every step."
                )
        else:
            assert self.clearance is not None
            c = as_float_array(self.clearance(tr.next_obs), tr.num_envs, "SafetyPenalty clearance")
        return -self.scale * np.maximum(0.0, self.margin - c)

    def _params(self) -> dict[str, Any]:
        return {"margin": self.margin, "scale": self.scale}


class RegionPenalty(Term):
    """Penalty for leaving an allowed box: ``r_t = −penalty · 1[x(s_{t+1}) ∉ [low, high]]``.

    ``x`` is a position extractor (function, index or list of indices); the test is per
    coordinate, any coordinate outside counts.
    """

    def __init__(self, position: Any, low: Any, high: Any, penalty: float = 1.0) -> None:
        self.position = as_extractor(position, "RegionPenalty")
        self.low = np.asarray(low, dtype=np.float64)
        self.high = np.asarray(high, dtype=np.float64)
        if self.low.shape != self.high.shape or not np.all(self.low < self.high):
            raise InvalidParameterError(
                f"RegionPenalty: need low < high elementwise with equal shapes, got low={low!r}, "
                f"high={high!r}."
            )
        self.penalty = check_positive(penalty, "penalty", "RegionPenalty")

    def __call__(self, tr: Transition) -> np.ndarray:
        x = np.asarray(self.position(tr.next_obs), dtype=np.float64).reshape(tr.num_envs, -1)
        outside = np.any((x < self.low.reshape(1, -1)) | (x > self.high.reshape(1, -1)), axis=1)
        return -self.penalty * outside

    def _params(self) -> dict[str, Any]:
        return {"low": self.low.tolist(), "high": self.high.tolist(), "penalty": self.penalty}


class ForwardProgress(Term):
    """Forward progress (velocity): ``r_t = scale · (x(s_{t+1}) − x(s_t)) / dt``.

    The locomotion reward of MuJoCo-style tasks. It is *not* bounded in general (fast gaits,
    simulator glitches), so the linter asks for a bound: pass ``max_speed`` to clip
    ``(x' − x)/dt`` to ``[−max_speed, max_speed]``.

    Note:
        Unlike :class:`ProgressBonus`, a progress term that is a difference ``x(s') − x(s)`` is a
        potential difference with ``Φ = scale·x/dt`` and ``γ = 1`` — but only with ``γ = 1``;
        with ``γ < 1`` it favours moving forward *early*, which is what locomotion wants.
    """

    bounded = False

    def __init__(
        self, position: Any = 0, scale: float = 1.0, dt: float = 1.0, max_speed: float | None = None
    ) -> None:
        self.position = as_extractor(position, "ForwardProgress")
        self.scale = check_finite(scale, "scale", "ForwardProgress")
        self.dt = check_positive(dt, "dt", "ForwardProgress")
        self.max_speed = (
            None if max_speed is None else check_positive(max_speed, "max_speed", "ForwardProgress")
        )
        self.bounded = self.max_speed is not None

    def __call__(self, tr: Transition) -> np.ndarray:
        n = tr.num_envs
        x0 = as_float_array(self.position(tr.obs), n, "ForwardProgress position")
        x1 = as_float_array(self.position(tr.next_obs), n, "ForwardProgress position")
        v = (x1 - x0) / self.dt
        if self.max_speed is not None:
            v = np.clip(v, -self.max_speed, self.max_speed)
        return self.scale * v

    def _params(self) -> dict[str, Any]:
        return {"scale": self.scale, "dt": self.dt, "max_speed": self.max_speed}


class AliveBonus(Term):
    """A per-step bonus while the agent is alive/healthy: ``r_t = bonus · 1[healthy_t]``.

    ``healthy_t`` is ``healthy(s_{t+1})`` when a predicate is given (e.g. an upright test of the
    torso angle), else ``¬terminated_t``.

    Note:
        A positive alive bonus rewards long episodes: in tasks that should end quickly (goal
        reaching) it teaches the agent to avoid the goal. Use it only when surviving is the task.
    """

    def __init__(self, bonus: float = 1.0, healthy: Any = None) -> None:
        self.bonus = check_finite(bonus, "bonus", "AliveBonus")
        if healthy is not None and not callable(healthy):
            raise InvalidParameterError(
                f"AliveBonus: healthy must be a function next_obs -> bool (N,), got {healthy!r}."
            )
        self.healthy = healthy

    def __call__(self, tr: Transition) -> np.ndarray:
        if self.healthy is None:
            ok = ~tr.terminated
        else:
            ok = np.asarray(self.healthy(tr.next_obs), dtype=bool).reshape(tr.num_envs)
        return ok * self.bonus

    def _params(self) -> dict[str, Any]:
        return {"bonus": self.bonus}


class ProgressBonus(Term):
    """The naive progress bonus: ``r_t = bonus · 1[d(s_{t+1}) < d(s_t)]``. **Not potential-based.**

    Offered because people write it, and because demos need a realistic hackable term. Moving
    away costs nothing, so a loop "step back, step closer" earns ``bonus`` every two steps
    forever: the optimal policy under this term may never reach the goal. The linter always flags
    it; the fix is :class:`rewardlab.PotentialShaping` with ``Φ(s) = −d(s)``, whose reward for any
    loop sums to 0 (for γ = 1) or less.

    Args:
        distance: function of the batched observation returning the distance to the goal
            ``(N,)``.
        bonus: paid each step the distance strictly shrinks.
    """

    def __init__(self, distance: Any, bonus: float = 0.5) -> None:
        if not callable(distance):
            raise InvalidParameterError(
                f"ProgressBonus: distance must be a function obs -> (N,), got {distance!r}."
            )
        self.distance = distance
        self.bonus = check_finite(bonus, "bonus", "ProgressBonus")

    def __call__(self, tr: Transition) -> np.ndarray:
        n = tr.num_envs
        d0 = as_float_array(self.distance(tr.obs), n, "ProgressBonus distance")
        d1 = as_float_array(self.distance(tr.next_obs), n, "ProgressBonus distance")
        return (d1 < d0) * self.bonus

    def _params(self) -> dict[str, Any]:
        return {"bonus": self.bonus}
