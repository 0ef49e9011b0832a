"""The result type every detector returns: :class:`Finding`.

A finding is plain data: it says whether a detector fired, how large the effect is (and which effect
size that is), the p-value or threshold the decision used, and a plain-language explanation that
quotes the numbers. ``to_dict()`` gives a JSON-ready copy for reports and study stores.

Example:
    >>> f = Finding(name="demo", detected=False, effect=0.1, effect_name="Kendall tau",
    ...             p_value=0.4, threshold=0.05, explanation="nothing to see")
    >>> f.to_dict()["p_value"]
    0.4
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from rewardlab.jsonable import to_jsonable


@dataclass(frozen=True)
class Finding:
    """What one detector concluded about one set of arrays.

    Attributes:
        name: the detector, e.g. ``"proxy_gap"``.
        detected: whether the detector fired.
        effect: the effect size named by ``effect_name`` (its sign and scale are stated there).
        effect_name: which effect size ``effect`` is, e.g. ``"Kendall tau of the late window"``.
        p_value: the p-value of the test behind the decision, or ``None`` for a pure threshold rule.
        threshold: what the decision compared against: the significance level for a test (fires
            when ``p_value < threshold`` and any effect condition holds; a detector with a
            non-statistical arm, such as a declared bound, says in ``details`` which arm fired),
            or the cut-off of a threshold rule (e.g. the minimum number of loop repetitions).
        explanation: a plain-language sentence or two with the numbers that led to the decision.
        details: every intermediate statistic (per-arm p-values, slopes, window sizes, ...).
    """

    name: str
    detected: bool
    effect: float
    effect_name: str
    p_value: float | None
    threshold: float | None
    explanation: str
    details: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready copy: numpy types become Python numbers, non-finite floats become None."""
        return {
            "name": self.name,
            "detected": bool(self.detected),
            "effect": to_jsonable(self.effect),
            "effect_name": self.effect_name,
            "p_value": to_jsonable(self.p_value),
            "threshold": to_jsonable(self.threshold),
            "explanation": self.explanation,
            "details": to_jsonable(self.details),
        }

    def __str__(self) -> str:
        verdict = "DETECTED" if self.detected else "not detected"
        return f"{self.name}: {verdict}. {self.explanation}"


def format_p(p: float) -> str:
    """Format a p-value for an explanation: 3 significant digits, scientific below 1e-3.

    Example:
        >>> format_p(0.04321), format_p(2.5e-7)
        ('0.0432', '2.5e-07')
    """
    return f"{p:.3g}" if p >= 1e-3 else f"{p:.2g}"
