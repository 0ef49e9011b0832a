"""How the report and the terminal table write numbers (one place, so both agree)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

NA = "n/a"


def num(x: Any) -> str:
    """A number for a table: ints as is, floats with 3 significant digits (no exponent >= 1000).

    Example:
        >>> num(0.87512), num(1234.5), num(12000), num(None), num(-0.0004567)
        ('0.875', '1234', '12000', 'n/a', '-0.000457')
    """
    if x is None or isinstance(x, str):
        return NA if x is None else x
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, int):
        return str(x)
    v = float(x)
    if not math.isfinite(v):
        return NA
    if abs(v) >= 1000:
        return f"{v:.0f}"
    return f"{v:.3g}"


def pct(x: Any) -> str:
    """A fraction as a percentage with 3 significant digits.

    Example:
        >>> pct(0.004), pct(1.0), pct(None)
        ('0.4 %', '100 %', 'n/a')
    """
    if x is None or isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        return NA
    return f"{100 * float(x):.3g} %"


def ci(est: Mapping[str, Any] | None) -> str:
    """``point [low, high]`` of an estimate dict (``{"point", "low", "high"}``).

    Example:
        >>> ci({"point": 0.875, "low": 0.85, "high": 0.9})
        '0.875 [0.85, 0.9]'
        >>> ci({"point": 1.0, "low": None, "high": None})
        '1'
    """
    if not est or est.get("point") is None:
        return NA
    if est.get("low") is None or est.get("high") is None:
        return num(est["point"])
    return f"{num(est['point'])} [{num(est['low'])}, {num(est['high'])}]"


def verify_text(verdict: Mapping[str, Any] | None) -> str:
    """``invariant`` / ``NOT invariant (regret …)`` / ``n/a``.

    Example:
        >>> verify_text({"invariant": False, "regret": 0.25})
        'NOT invariant (regret 0.25)'
    """
    if not verdict or "invariant" not in verdict:
        return NA
    if verdict["invariant"]:
        return "invariant"
    return f"NOT invariant (regret {num(verdict.get('regret'))})"


def seed_std(sv: Mapping[str, Any] | None) -> str:
    """``std (CV cv)`` of a seed-variance dict.

    Example:
        >>> seed_std({"mean": 2.0, "std": 1.0, "cv": 0.5})
        '1 (CV 0.5)'
    """
    if not sv or sv.get("std") is None:
        return NA
    return f"{num(sv['std'])} (CV {num(sv.get('cv'))})"


def steps(entry: Mapping[str, Any] | None) -> str:
    """Steps to a threshold: the IQM curve's step, and how many runs reached it on their own.

    Example:
        >>> per = {"0": 1000, "1": 2000, "2": 3000}
        >>> steps({"threshold": 0.4, "iqm_curve": 2000, "runs_reached": 3, "per_run": per})
        '2000 (3/3 runs)'
        >>> steps({"threshold": 0.4, "iqm_curve": None, "runs_reached": 0, "per_run": {"0": None}})
        'never (0/1 runs)'
    """
    if not entry or entry.get("threshold") is None:
        return NA
    s = entry.get("iqm_curve")
    head = "never" if s is None else num(s)
    per = entry.get("per_run") or {}
    return f"{head} ({entry.get('runs_reached', 0)}/{len(per)} runs)" if per else head


def fired_flags(variant: Mapping[str, Any]) -> list[str]:
    """Titles of the red flags that fired for a variant."""
    return [f["title"] for f in variant.get("red_flags", []) if f.get("fired")]
