"""A reward as a weighted sum of named terms.

``r_t = Σ_i w_i · term_i(s_t, a_t, s_{t+1})``; every term's *unweighted* value is kept and reported
(``info["reward_terms"]``), so each can be watched and validated on its own.

Example:
    >>> import numpy as np
    >>> import rewardlab as rl
    >>> from rewardlab.transition import Transition
    >>> reward = rl.Reward({"task": rl.terms.EnvReward(), "effort": rl.terms.ActionCost(0.5)},
    ...                    weights={"effort": 2.0})
    >>> tr = Transition.single(np.zeros(1), np.array([1.0]), np.zeros(1), 3.0, False, False)
    >>> total, values = reward.evaluate(tr)
    >>> total.tolist(), {k: v.tolist() for k, v in values.items()}
    ([2.0], {'task': [3.0], 'effort': [-0.5]})
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np

from rewardlab.errors import (
    InvalidParameterError,
    RewardlabError,
    TermEvaluationError,
    UnknownTermError,
)
from rewardlab.shaping.potential_shaping import PotentialShaping
from rewardlab.terms.base import FunctionTerm, Term
from rewardlab.transition import Transition, as_float_array

__all__ = ["NONFINITE_POLICIES", "Reward", "evaluate_term", "report_term_failure"]

NONFINITE_POLICIES = ("raise", "warn", "zero")


class Reward(Mapping[str, Term]):
    """A reward made of named, weighted terms.

    Args:
        terms: ``{name: term}``; a term is a :class:`rewardlab.terms.Term` or a plain function
            ``f(transition) -> (N,)``. Order is kept (it is the logging order).
        weights: ``{name: weight}`` for some or all terms; missing weights are 1. Every name must
            be a term's name.
        on_nonfinite: what to do when a term produces NaN or ±inf at a step — ``"raise"`` (the
            default: a :class:`~rewardlab.errors.NonFiniteRewardError` naming the term, env index
            and step), ``"warn"`` (warn and use 0 for that term there) or ``"zero"`` (use 0
            silently; the count is in ``RewardPipeline.nonfinite_count``).

    A ``Reward`` is a read-only mapping from names to terms.
    """

    def __init__(
        self,
        terms: Mapping[str, Any],
        weights: Mapping[str, float] | None = None,
        *,
        on_nonfinite: str = "raise",
    ) -> None:
        if not isinstance(terms, Mapping) or len(terms) == 0:
            raise InvalidParameterError(
                f"Reward: terms must be a non-empty dict {{name: term}}, got {terms!r}. Example: "
                "rl.Reward({'task': rl.terms.EnvReward()})."
            )
        self._terms: dict[str, Term] = {}
        for name, term in terms.items():
            if not isinstance(name, str) or not name.isidentifier():
                raise InvalidParameterError(
                    f"Reward: term names must be identifiers (letters, digits, _), got {name!r}; "
                    "they become log keys such as reward_terms/<name>."
                )
            if isinstance(term, Term):
                self._terms[name] = term
            elif callable(term):
                self._terms[name] = FunctionTerm(term)
            else:
                raise InvalidParameterError(
                    f"Reward: term {name!r} must be a rewardlab term or a function "
                    f"f(transition) -> array (N,), got {term!r}."
                )
        self._weights = {name: 1.0 for name in self._terms}
        for name, w in (weights or {}).items():
            if name not in self._terms:
                raise UnknownTermError(
                    f"Reward: weights names {name!r}, which is not a term; the terms are "
                    f"{list(self._terms)}. Fix the name or add the term."
                )
            if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w):
                raise InvalidParameterError(
                    f"Reward: the weight of term {name!r} must be a finite number, got {w!r}."
                )
            self._weights[name] = float(w)
        if on_nonfinite not in NONFINITE_POLICIES:
            raise InvalidParameterError(
                f"Reward: on_nonfinite must be one of {NONFINITE_POLICIES}, got {on_nonfinite!r}."
            )
        self.on_nonfinite = on_nonfinite
        self._wvec = np.array([self._weights[k] for k in self._terms])

    # -- mapping interface -------------------------------------------------------------------
    def __getitem__(self, name: str) -> Term:
        try:
            return self._terms[name]
        except KeyError:
            raise UnknownTermError(
                f"no term named {name!r}; the terms are {list(self._terms)}"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._terms)

    def __len__(self) -> int:
        return len(self._terms)

    @property
    def weights(self) -> dict[str, float]:
        """A copy of ``{name: weight}`` for every term."""
        return dict(self._weights)

    @property
    def names(self) -> list[str]:
        """Term names, in order."""
        return list(self._terms)

    def with_weights(self, **weights: float) -> Reward:
        """A copy with some weights replaced (e.g. ``reward.with_weights(effort=0.0)``)."""
        return Reward(self._terms, {**self._weights, **weights}, on_nonfinite=self.on_nonfinite)

    def without(self, *names: str) -> Reward:
        """A copy without the named terms (for "with and without" ablations)."""
        for n in names:
            self[n]  # raises UnknownTermError naming the known terms
        kept = {k: v for k, v in self._terms.items() if k not in names}
        return Reward(kept, {k: self._weights[k] for k in kept}, on_nonfinite=self.on_nonfinite)

    def shaping_terms(self) -> dict[str, PotentialShaping]:
        """The potential-based shaping terms, by name."""
        return {k: t for k, t in self._terms.items() if isinstance(t, PotentialShaping)}

    def __repr__(self) -> str:
        parts = [f"{name}={self._weights[name]:g}×{term!r}" for name, term in self._terms.items()]
        return "Reward(" + ", ".join(parts) + ")"

    # -- evaluation --------------------------------------------------------------------------
    def evaluate(
        self,
        tr: Transition,
        compute: Callable[[str, Term, Transition], np.ndarray] | None = None,
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Return ``(total, {name: value})`` for a batch, values unweighted, float64 ``(N,)``.

        ``compute(name, term, transition)`` overrides how a term is evaluated (the wrappers use it
        to give shaping terms their per-env potential cache). Rows with ``valid`` False are 0.
        Non-finite values are handled by ``on_nonfinite`` only inside the wrappers' pipeline;
        here they propagate.
        """
        total, matrix = self.evaluate_matrix(tr, compute)
        return total, dict(zip(self._terms, matrix, strict=True))

    def evaluate_matrix(
        self,
        tr: Transition,
        compute: Callable[[str, Term, Transition], np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Like :meth:`evaluate` but returns the term values as one fresh ``(K, N)`` matrix.

        Row ``k`` is the ``k``-th term (in :attr:`names` order). ``total = w @ matrix``. Keeping
        the values in one matrix makes the per-step cost of masking, weighting and summing
        independent of the number of terms.
        """
        matrix = np.empty((len(self._terms), tr.num_envs))
        for k, (name, term) in enumerate(self._terms.items()):
            matrix[k] = evaluate_term(name, term, tr, compute)
        if not tr.all_valid:  # set, not multiply: terms may be NaN on autoreset steps
            np.copyto(matrix, 0.0, where=~tr.valid)
        return np.dot(self._wvec, matrix), matrix


def evaluate_term(
    name: str,
    term: Term,
    tr: Transition,
    compute: Callable[[str, Term, Transition], np.ndarray] | None = None,
) -> np.ndarray:
    """Term ``name``'s float64 ``(N,)`` values on ``tr`` (``compute(name, term, tr)`` if given).

    The one place a term is called: a raising term becomes the error of
    :func:`report_term_failure`, and a value of another type or shape is checked and converted
    by :func:`~rewardlab.transition.as_float_array` (which names the term).
    """
    n = tr.num_envs
    try:
        v = term(tr) if compute is None else compute(name, term, tr)
    except Exception as err:  # costs nothing while no term raises
        failure = report_term_failure(name, term, tr, err)
        if failure is err:
            raise
        raise failure from err
    if type(v) is not np.ndarray or v.shape != (n,):
        v = as_float_array(v, n, f"term {name!r}")
    return v


def report_term_failure(name: str, term: Term, tr: Transition, err: Exception) -> Exception:
    """The error to raise when term ``name`` raised ``err`` on the batch ``tr``.

    A rewardlab error keeps its type, its message prefixed with the term and where; any other
    exception becomes a :class:`~rewardlab.errors.TermEvaluationError` naming the term, the env
    index (for a batch of several envs evaluated at once, the batch and its episode steps) and
    the episode step. The caller re-raises ``err`` itself when it is returned, and raises anything
    else ``from err`` so the original traceback stays.
    """
    n = tr.num_envs
    steps = np.asarray(tr.t).tolist()
    if n == 1:
        at = f"env 0, episode step {steps[0]}"
    else:
        shown = steps if n <= 8 else f"{min(steps)} to {max(steps)}"
        at = f"the batch of {n} envs evaluated at once (episode steps {shown})"
    what = f"term {name!r}"
    if isinstance(err, RewardlabError):  # its message already says what is wrong
        first = str(err.args[0]) if err.args else ""
        err.args = (f"{what} at {at}: {first}", *err.args[1:])
        return err
    if isinstance(term, PotentialShaping):
        what += f" (potential {term.potential!r})"
    return TermEvaluationError(
        f"{what} raised {type(err).__name__} at {at}: {err}. Fix the term or its inputs; the "
        "original exception and its traceback are chained above."
    )
