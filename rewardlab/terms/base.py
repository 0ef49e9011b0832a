"""The reward-term interface and helpers shared by the built-in terms.

A term maps a batch of transitions (:class:`rewardlab.transition.Transition`) to one float per
env. Terms are pure: any per-env state they need (the previous action, the step index) is provided
by the wrapper in the transition, so one term object can serve many envs and wrappers.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from rewardlab.errors import InvalidParameterError
from rewardlab.transition import Transition, as_float_array

__all__ = ["Extractor", "FunctionTerm", "Term", "as_extractor"]

Extractor = Callable[[Any], np.ndarray]


class Term:
    """Base class of reward terms.

    Subclasses implement :meth:`__call__` returning float64 ``(N,)``. Class attributes describe the
    term to the linter:

    * ``markovian`` — the value depends only on ``(s, a, s')`` (False for action smoothness);
    * ``bounded`` — the per-step value has a known finite bound (``None``: unknown, e.g. the env's
      own reward);
    * ``potential_based`` — the term is a potential difference ``γΦ(s') − Φ(s)``.
    """

    markovian: bool = True
    bounded: bool | None = True
    potential_based: bool = False

    def __call__(self, tr: Transition) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__} must implement __call__(transition)")

    def __repr__(self) -> str:
        params = ", ".join(f"{k}={v!r}" for k, v in self._params().items())
        return f"{type(self).__name__}({params})"

    def _params(self) -> dict[str, Any]:
        return {}


class FunctionTerm(Term):
    """Wrap a plain function ``f(transition) -> (N,)`` as a term.

    Args:
        fn: the function; it receives the batched :class:`Transition`.
        markovian: whether ``fn`` depends only on ``(s, a, s')``.
        bounded: whether its values have a known finite bound (``None`` if unknown).

    Example:
        >>> import numpy as np
        >>> from rewardlab.transition import Transition
        >>> term = FunctionTerm(lambda tr: -np.abs(tr.next_obs[:, 0]))
        >>> term(Transition.single(np.zeros(1), 0, np.array([2.0]), 0.0, False, False)).tolist()
        [-2.0]
    """

    def __init__(
        self,
        fn: Callable[[Transition], Any],
        *,
        markovian: bool = True,
        bounded: bool | None = None,
    ) -> None:
        if not callable(fn):
            raise InvalidParameterError(
                f"FunctionTerm: expected a callable f(transition) -> array of shape (N,), got "
                f"{fn!r}."
            )
        self.fn = fn
        self.markovian = markovian
        self.bounded = bounded

    def __call__(self, tr: Transition) -> np.ndarray:
        return as_float_array(self.fn(tr), tr.num_envs, f"function {self.fn!r}")

    def _params(self) -> dict[str, Any]:
        return {"fn": getattr(self.fn, "__qualname__", self.fn)}


def as_extractor(spec: Any, what: str) -> Extractor:
    """Turn ``spec`` into a function of a batched observation.

    ``spec`` may be a callable (used as is), an int (``obs[..., i]``) or a sequence of ints
    (``obs[..., [i, j]]``) — the last two make extractors writable in TOML/YAML files.

    Example:
        >>> import numpy as np
        >>> as_extractor(1, "position")(np.array([[3.0, 4.0]])).tolist()
        [4.0]
        >>> as_extractor([0, 1], "position")(np.array([[3.0, 4.0]])).tolist()
        [[3.0, 4.0]]
    """
    if callable(spec):
        return spec
    if isinstance(spec, (int, np.integer)) and not isinstance(spec, bool):
        idx = int(spec)
        return lambda obs: np.asarray(obs, dtype=np.float64)[..., idx]
    if (
        isinstance(spec, Sequence)
        and not isinstance(spec, str)
        and len(spec) > 0
        and all(isinstance(i, (int, np.integer)) and not isinstance(i, bool) for i in spec)
    ):
        idxs = [int(i) for i in spec]
        return lambda obs: np.asarray(obs, dtype=np.float64)[..., idxs]
    raise InvalidParameterError(
        f"{what}: expected a function of the batched observation, an int index or a list of int "
        f"indices into the last observation axis, got {spec!r}."
    )
