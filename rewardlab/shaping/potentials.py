"""Potential functions Φ for potential-based shaping.

A potential maps a batch of observations (leading env axis) and the step index ``t`` within the
episode to one float per env. State potentials ignore ``t``; time-dependent potentials
(Devlin & Kudenko, 2012) use it.

Example:
    >>> import numpy as np
    >>> phi = NegativeDistance(position=[0, 1], goal=[3.0, 4.0])
    >>> phi(np.array([[0.0, 0.0], [3.0, 4.0]]), np.zeros(2, dtype=int)).tolist()
    [-5.0, -0.0]
    >>> TablePotential([0.0, -1.0, -2.0])(np.array([2, 0]), np.zeros(2, dtype=int)).tolist()
    [-2.0, 0.0]
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rewardlab.checks import check_positive
from rewardlab.errors import EnvInterfaceError, InvalidParameterError
from rewardlab.terms.base import as_extractor

__all__ = [
    "NegativeDistance",
    "Potential",
    "StatePotential",
    "TablePotential",
    "TimePotential",
    "as_potential",
]


class Potential:
    """Base class: ``Φ(obs, t) -> (N,)``.

    ``time_dependent`` tells the linter and the docs whether ``t`` matters.
    """

    time_dependent: bool = False

    def __call__(self, obs: Any, t: np.ndarray) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__} must implement __call__(obs, t)")


class StatePotential(Potential):
    """A potential ``Φ(s)`` given as a function of the batched observation.

    The function receives observations with a leading env axis and returns one float per env.
    """

    def __init__(self, fn: Callable[[Any], Any]) -> None:
        if not callable(fn):
            raise InvalidParameterError(
                f"StatePotential: expected a function obs -> array (N,), got {fn!r}."
            )
        self.fn = fn

    def __call__(self, obs: Any, t: np.ndarray) -> Any:
        return self.fn(obs)

    def __repr__(self) -> str:
        return f"StatePotential({getattr(self.fn, '__qualname__', self.fn)})"


class TimePotential(Potential):
    """A time-dependent potential ``Φ(s, t)`` (Devlin & Kudenko, 2012).

    Shaping with it is ``F_t = γ·Φ(s_{t+1}, t+1) − Φ(s_t, t)``, which keeps the telescoping
    identity and so the optimal policy of the episodic task. ``fn(obs, t)`` receives the batched
    observation and the ``(N,)`` int array of step indices.
    """

    time_dependent = True

    def __init__(self, fn: Callable[[Any, np.ndarray], Any]) -> None:
        if not callable(fn):
            raise InvalidParameterError(
                f"TimePotential: expected a function (obs, t) -> array (N,), got {fn!r}."
            )
        self.fn = fn

    def __call__(self, obs: Any, t: np.ndarray) -> Any:
        return self.fn(obs, t)

    def __repr__(self) -> str:
        return f"TimePotential({getattr(self.fn, '__qualname__', self.fn)})"


class TablePotential(Potential):
    """A potential table over discrete observations: ``Φ(s) = values[s]``.

    Args:
        values: finite float array of shape ``(S,)``.
        terminal: optional bool mask ``(S,)`` of terminal states. rewardlab's shaping always uses
            ``Φ = 0`` on termination; if the table is non-zero there the linter reports it, because
            the same table used elsewhere (by a tabular solver, say) would break invariance.
    """

    def __init__(self, values: Any, terminal: Any = None) -> None:
        arr = np.asarray(values, dtype=np.float64)
        if arr.ndim != 1 or arr.size == 0:
            raise InvalidParameterError(
                f"TablePotential: values must be a non-empty 1-D array (S,), got shape {arr.shape}."
            )
        if not np.all(np.isfinite(arr)):
            raise InvalidParameterError(
                f"TablePotential: values[{int(np.argmax(~np.isfinite(arr)))}] is not finite."
            )
        self.values = arr
        self.terminal = None
        if terminal is not None:
            mask = np.asarray(terminal, dtype=bool)
            if mask.shape != arr.shape:
                raise InvalidParameterError(
                    f"TablePotential: terminal mask has shape {mask.shape}, values {arr.shape}."
                )
            self.terminal = mask

    def __call__(self, obs: Any, t: np.ndarray) -> Any:
        s = np.asarray(obs)
        if not np.issubdtype(s.dtype, np.integer):
            raise EnvInterfaceError(
                f"TablePotential needs integer state indices (a Discrete observation space), got "
                f"dtype {s.dtype}."
            )
        bad = (s < 0) | (s >= self.values.shape[0])
        if bad.any():
            i = int(np.argmax(bad.reshape(-1)))
            raise EnvInterfaceError(
                f"TablePotential: observation of env {i} is {int(s.reshape(-1)[i])}, outside the "
                f"table's {self.values.shape[0]} states."
            )
        return self.values[s]

    def __repr__(self) -> str:
        return f"TablePotential(n_states={self.values.shape[0]})"


class NegativeDistance(Potential):
    """Minus the (scaled) distance to a goal: ``Φ(s) = −scale · ‖x(s) − g(s)‖_ord``.

    Args:
        position: extractor of the agent's position from the batched observation (a function,
            an int index, or a list of indices).
        goal: the goal — a fixed array, or an extractor of a goal that is part of the
            observation (goal-conditioned tasks).
        ord: the norm (1 = Manhattan, 2 = Euclidean, ``np.inf`` = Chebyshev).
        scale: positive factor (scaling a potential keeps it a potential).
    """

    def __init__(self, position: Any, goal: Any, ord: float = 2, scale: float = 1.0) -> None:
        self.position = as_extractor(position, "NegativeDistance position")
        if callable(goal):
            self.goal: Callable[[Any], Any] | None = goal
            self.goal_value = None
        else:
            self.goal = None
            self.goal_value = np.asarray(goal, dtype=np.float64)
            if not np.all(np.isfinite(self.goal_value)):
                raise InvalidParameterError(f"NegativeDistance: goal {goal!r} is not finite.")
        if ord not in (1, 2, np.inf):
            raise InvalidParameterError(f"NegativeDistance: ord must be 1, 2 or inf, got {ord!r}.")
        self.ord = ord
        self.scale = check_positive(scale, "scale", "NegativeDistance")

    def __call__(self, obs: Any, t: np.ndarray) -> Any:
        x = np.asarray(self.position(obs), dtype=np.float64)
        g = self.goal(obs) if self.goal is not None else self.goal_value
        d = x - np.asarray(g, dtype=np.float64)
        if d.ndim == 1:  # one coordinate per env
            dist = np.abs(d)
        else:
            dist = np.linalg.norm(d.reshape(d.shape[0], -1), ord=self.ord, axis=1)
        return -self.scale * dist

    def __repr__(self) -> str:
        return f"NegativeDistance(ord={self.ord}, scale={self.scale})"


def as_potential(spec: Any) -> Potential:
    """Return ``spec`` as a :class:`Potential` (from a Potential, a function or a 1-D table)."""
    if isinstance(spec, Potential):
        return spec
    if callable(spec):
        return StatePotential(spec)
    if isinstance(spec, (list, tuple, np.ndarray)):
        return TablePotential(spec)
    raise InvalidParameterError(
        f"expected a potential: a function obs -> array (N,), a Potential (TablePotential, "
        f"NegativeDistance, TimePotential) or a 1-D table of values, got {spec!r}."
    )
