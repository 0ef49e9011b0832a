"""One JSON convention for every ``to_dict()`` and JSON file rewardlab writes.

:func:`to_jsonable` is used by verify, diagnose, the detectors' findings, the study's spec, series
and summary, and the HTML report, so a number means the same thing in all of them:

- numpy scalars and arrays become Python numbers and lists; tuples become lists; mapping keys
  become strings; objects with ``to_dict()`` and dataclass instances become dicts;
- **non-finite floats (NaN, +inf, −inf) become ``None``** (JSON ``null``): JSON has no infinity,
  and ``null`` parses everywhere. Where an infinity carries meaning, the record states it in a
  field of its own (e.g. ``InvarianceReport.shaped_unbounded`` beside a ``null`` regret);
- ``None``, ``bool``, ``int``, ``str`` are kept; anything else becomes ``str(x)``.

The result always passes ``json.dumps(..., allow_nan=False)``; :func:`dumps` does exactly that.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np

__all__ = ["dumps", "to_jsonable"]


def to_jsonable(x: Any) -> Any:
    """A JSON-ready copy of ``x`` (the conventions are in the module docstring).

    Example:
        >>> import math
        >>> import numpy as np
        >>> to_jsonable({"a": np.float64(1.5), "b": (np.int64(2), math.inf), 3: np.array([1.0])})
        {'a': 1.5, 'b': [2, None], '3': [1.0]}
    """
    if x is None or isinstance(x, str):
        return x
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, Mapping):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if hasattr(x, "to_dict") and callable(x.to_dict):
        return to_jsonable(x.to_dict())
    if is_dataclass(x) and not isinstance(x, type):
        return {f.name: to_jsonable(getattr(x, f.name)) for f in fields(x)}
    return str(x)


def dumps(x: Any, **kwargs: Any) -> str:
    """``json.dumps(to_jsonable(x), allow_nan=False, **kwargs)``.

    Example:
        >>> dumps({"regret": float("inf"), "ok": True})
        '{"regret": null, "ok": true}'
    """
    return json.dumps(to_jsonable(x), allow_nan=False, **kwargs)
