"""Task terms: the env's own reward, a sparse success bonus, and a tabular reward table.

Example:
    >>> import numpy as np
    >>> from rewardlab.transition import Transition
    >>> tr = Transition.single(0, 1, 2, env_reward=0.5, terminated=True, truncated=False,
    ...                        info={"is_success": True})
    >>> EnvReward()(tr).tolist(), SuccessBonus(bonus=10.0)(tr).tolist()
    ([0.5], [10.0])
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from rewardlab.checks import check_finite
from rewardlab.errors import EnvInterfaceError, InvalidParameterError
from rewardlab.terms.base import Term
from rewardlab.transition import Transition, as_float_array

__all__ = ["EnvReward", "SuccessBonus", "TableReward"]


class EnvReward(Term):
    """The environment's own reward, unchanged: ``r_t = env_reward_t``.

    Note:
        Its bound is unknown to rewardlab (``bounded = None``); the raw value is also always
        reported in ``info["reward_env"]`` whatever the composition.
    """

    bounded = None

    def __call__(self, tr: Transition) -> np.ndarray:
        return tr.env_reward


class SuccessBonus(Term):
    """A sparse bonus paid on the steps where the task is achieved.

    ``r_t = bonus · 1[success_t]`` where ``success_t`` is ``bool(info[key])`` (absent ⇒ False) or,
    if ``predicate`` is given, ``predicate(transition)`` — a function returning a bool ``(N,)``
    array. With ``on_termination_only=True`` the bonus is paid only on steps that also terminate,
    which protects against infos that keep reporting success after the goal is reached.

    Args:
        key: the ``info`` key that signals success (default ``"is_success"``, as SB3 and
            Gymnasium-Robotics use).
        predicate: alternative to ``key``.
        bonus: the amount paid.
        on_termination_only: require ``terminated`` as well.
    """

    def __init__(
        self,
        key: str = "is_success",
        *,
        predicate: Callable[[Transition], Any] | None = None,
        bonus: float = 1.0,
        on_termination_only: bool = False,
    ) -> None:
        if predicate is not None and not callable(predicate):
            raise InvalidParameterError(
                f"SuccessBonus: predicate must be a callable f(transition) -> bool array, got "
                f"{predicate!r}."
            )
        if not isinstance(key, str) or not key:
            raise InvalidParameterError(f"SuccessBonus: key must be a non-empty str, got {key!r}.")
        self.key = key
        self.predicate = predicate
        self.bonus = check_finite(bonus, "bonus", "SuccessBonus")
        self.on_termination_only = bool(on_termination_only)

    def __call__(self, tr: Transition) -> np.ndarray:
        if self.predicate is not None:
            success = np.asarray(self.predicate(tr), dtype=bool)
            if success.shape != (tr.num_envs,):
                success = as_float_array(success, tr.num_envs, "SuccessBonus predicate") > 0
        else:
            vals = tr.info_array(self.key, default=0.0)
            success = np.nan_to_num(vals, nan=0.0) != 0.0
        if self.on_termination_only:
            success = success & tr.terminated
        return success * self.bonus

    def _params(self) -> dict[str, Any]:
        return {"key": self.key, "bonus": self.bonus}


class TableReward(Term):
    """A reward table over discrete observations: ``R(s)``, ``R(s, a)`` or ``R(s, a, s')``.

    ``r_t = table[s_t]``, ``table[s_t, a_t]`` or ``table[s_t, a_t, s_{t+1}]`` depending on the
    table's rank. Observations must be integer state indices (Gymnasium ``Discrete`` spaces), or
    ``index`` maps a batched observation to them. A state-only table ``R(s)`` is read at ``s_t``
    (the reward of *leaving* ``s_t``), matching the convention of tabular MDPs and of IRL.

    Args:
        table: float array of rank 1, 2 or 3, finite.
        index: optional function ``obs -> int (N,)`` mapping observations to state indices.

    Example:
        >>> from rewardlab.transition import Transition
        >>> TableReward([[0.0, 1.0], [2.0, 3.0]])(Transition.single(1, 0, 0, 0.0, False,
        ...                                                          False)).tolist()
        [2.0]
    """

    bounded = True

    def __init__(self, table: Any, *, index: Callable[[Any], Any] | None = None) -> None:
        arr = np.asarray(table, dtype=np.float64)
        if arr.ndim not in (1, 2, 3):
            raise InvalidParameterError(
                f"TableReward: table must have rank 1 (S,), 2 (S, A) or 3 (S, A, S), got shape "
                f"{arr.shape}."
            )
        if not np.all(np.isfinite(arr)):
            bad = np.argwhere(~np.isfinite(arr))[0].tolist()
            raise InvalidParameterError(
                f"TableReward: table holds a non-finite value at index {bad}; every entry must "
                "be finite."
            )
        if index is not None and not callable(index):
            raise InvalidParameterError(f"TableReward: index must be callable, got {index!r}.")
        self.table = arr
        self.index = index

    def _states(self, obs: Any, n: int, what: str) -> np.ndarray:
        raw = self.index(obs) if self.index is not None else obs
        s = np.asarray(raw)
        if s.shape != (n,) or not np.issubdtype(s.dtype, np.integer):
            raise EnvInterfaceError(
                f"TableReward: {what} must be integer state indices of shape ({n},), got dtype "
                f"{s.dtype} and shape {s.shape}. Use a Discrete observation space or pass "
                "index=fn mapping observations to state indices."
            )
        bad = (s < 0) | (s >= self.table.shape[0])
        if bad.any():
            i = int(np.argmax(bad))
            raise EnvInterfaceError(
                f"TableReward: {what} of env {i} is {int(s[i])}, outside the table's "
                f"{self.table.shape[0]} states."
            )
        return s

    def __call__(self, tr: Transition) -> np.ndarray:
        n = tr.num_envs
        s = self._states(tr.obs, n, "the observation")
        if self.table.ndim == 1:
            return self.table[s]
        a = np.asarray(tr.action)
        if a.shape != (n,) or not np.issubdtype(a.dtype, np.integer):
            raise EnvInterfaceError(
                f"TableReward: a table of shape {self.table.shape} needs integer (Discrete) "
                f"actions of shape ({n},), got dtype {a.dtype} and shape {a.shape}."
            )
        if ((a < 0) | (a >= self.table.shape[1])).any():
            i = int(np.argmax((a < 0) | (a >= self.table.shape[1])))
            raise EnvInterfaceError(
                f"TableReward: action of env {i} is {int(a[i])}, outside the table's "
                f"{self.table.shape[1]} actions."
            )
        if self.table.ndim == 2:
            return self.table[s, a]
        s2 = self._states(tr.next_obs, n, "the next observation")
        return self.table[s, a, s2]

    def _params(self) -> dict[str, Any]:
        return {"shape": self.table.shape}
