"""Hypothesis strategies for the fuzz suite: reward, study and array files, valid and mutated.

Valid documents are built as Python data (so a test knows what they must load as), written as
TOML (:func:`to_toml`, enough of TOML for these documents) or YAML, and then optionally mutated
in structure (a value replaced by any TOML value, a key dropped or added) or in bytes (a slice
deleted or duplicated, bytes inserted or flipped, the file truncated).
"""

from __future__ import annotations

import io
import json
import math
from typing import Any

import numpy as np
from hypothesis import strategies as st

# ----------------------------------------------------------------------------------- writers ---


def _toml_scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string for every JSON string
    if isinstance(value, list):
        return "[" + ", ".join(_toml_scalar(v) for v in value) + "]"
    if isinstance(value, dict):
        items = (f"{json.dumps(k)} = {_toml_scalar(v)}" for k, v in value.items())
        return "{" + ", ".join(items) + "}"
    raise TypeError(value)


def to_toml(doc: dict[str, Any]) -> str:
    """TOML text for ``doc``: top-level scalars first, then one ``[a.b]`` table per nested dict."""
    lines: list[str] = []
    tables: list[tuple[str, dict[str, Any]]] = []
    for key, value in doc.items():
        if isinstance(value, dict) and value and all(isinstance(k, str) for k in value):
            tables.append((json.dumps(key), value))
        else:
            lines.append(f"{json.dumps(key)} = {_toml_scalar(value)}")
    while tables:
        name, table = tables.pop(0)
        lines.append(f"[{name}]")
        for key, value in table.items():
            nested = isinstance(value, dict) and value
            if nested and all(isinstance(v, dict) for v in value.values()):
                tables.append((f"{name}.{json.dumps(key)}", value))
            else:
                lines.append(f"{json.dumps(key)} = {_toml_scalar(value)}")
    return "\n".join(lines) + "\n"


def to_yaml(doc: dict[str, Any]) -> str:
    import yaml

    return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)


# --------------------------------------------------------------------------------- any value ---

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
positive = st.floats(min_value=1e-3, max_value=1e3)
numbers_list = st.lists(finite, min_size=1, max_size=6)

toml_scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["no", "yes", "true", "0", "", "env_reward", "math:pi", "nope:x", "a.npy"]),
)
toml_values = st.recursive(
    toml_scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.text(min_size=1, max_size=6), inner, max_size=3),
    ),
    max_leaves=8,
)

# ------------------------------------------------------------------------------ reward files ---


@st.composite
def term_specs(draw: st.DrawFn) -> dict[str, Any]:
    """One valid term table of a built-in type."""
    kind = draw(
        st.sampled_from(
            [
                "env_reward", "action_cost", "alive_bonus", "success_bonus", "table_reward",
                "potential_table", "potential_distance", "forward_progress", "region_penalty",
            ]
        )
    )  # fmt: skip
    if kind == "env_reward":
        return {"type": "env_reward"}
    if kind == "action_cost":
        return {"type": "action_cost", "scale": draw(positive)}
    if kind == "alive_bonus":
        return {"type": "alive_bonus", "bonus": draw(finite)}
    if kind == "success_bonus":
        return {
            "type": "success_bonus",
            "bonus": draw(finite),
            "on_termination_only": draw(st.booleans()),
        }
    if kind == "table_reward":
        return {"type": "table_reward", "table": draw(numbers_list)}
    if kind == "potential_table":
        return {
            "type": "potential_shaping",
            "gamma": draw(st.floats(min_value=0.0, max_value=1.0)),
            "potential": {"type": "table", "values": draw(numbers_list)},
        }
    if kind == "potential_distance":
        return {
            "type": "potential_shaping",
            "gamma": draw(st.floats(min_value=0.0, max_value=1.0)),
            "potential": {"type": "negative_distance", "position": 0, "goal": [draw(finite)]},
        }
    if kind == "forward_progress":
        return {"type": "forward_progress", "position": 0, "scale": draw(finite)}
    low = draw(finite)
    return {"type": "region_penalty", "position": 0, "low": [low], "high": [low + draw(positive)]}


@st.composite
def reward_docs(draw: st.DrawFn) -> dict[str, Any]:
    """A valid reward document: 1–3 terms, each with a weight."""
    names = draw(
        st.lists(
            st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8),
            min_size=1,
            max_size=3,
            unique=True,
        )
    )
    terms = {}
    for name in names:
        spec = draw(term_specs())
        spec["weight"] = draw(finite)
        terms[name] = spec
    return {"terms": terms}


# ------------------------------------------------------------------------------- study files ---


@st.composite
def study_docs(draw: st.DrawFn) -> dict[str, Any]:
    """A valid study document on FrozenLake with the tabular trainer."""
    every = draw(st.integers(min_value=10, max_value=500))
    doc: dict[str, Any] = {
        "name": draw(st.text("abcxyz-", min_size=1, max_size=8)),
        "gamma": draw(st.floats(min_value=0.5, max_value=0.999)),
        "seeds": draw(st.integers(min_value=1, max_value=4)),
        "budget": every * draw(st.integers(min_value=1, max_value=4)),
        "env": {"id": "FrozenLake-v1", "kwargs": {"is_slippery": draw(st.booleans())}},
        "trainer": {"name": "tabular_q", "learning_rate": draw(st.floats(0.01, 1.0))},
        "evaluation": {"every": every, "episodes": draw(st.integers(1, 20))},
        "true_metric": {"kind": "env_reward"},
        "variants": {"sparse": {"reward": {"terms": {"task": {"type": "env_reward"}}}}},
    }
    if draw(st.booleans()):
        doc["variants"]["clipped"] = {
            "reward": {"terms": {"task": {"type": "env_reward"}}},
            "clip": [-1.0, 1.0],
        }
    return doc


# ------------------------------------------------------------------------------- mutations ---


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, (*prefix, i))
    return out


def _copy(doc: Any) -> Any:
    return json.loads(json.dumps(doc, allow_nan=True))


@st.composite
def mutated_docs(draw: st.DrawFn, docs: st.SearchStrategy[dict[str, Any]]) -> dict[str, Any]:
    """A valid document with 1–3 structural mutations (replace, drop or add a key)."""
    doc = _copy(draw(docs))
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        paths = [p for p in _paths(doc) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for part in path[:-1]:
            parent = parent[part]
        action = draw(st.sampled_from(["replace", "replace", "drop", "add"]))
        if action == "replace":
            parent[path[-1]] = draw(toml_values)
        elif action == "drop":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=6))] = draw(toml_values)
        else:
            parent.append(draw(toml_values))
    return doc


SNIPPETS = [
    b"!!int abc", b"!!float x", b"!!python/object/apply:os.system [ls]", b"*undefined",
    b"&a [*a]", b"2020-13-45", b"1979-05-27T07:32:00Z", b"07:32:00", b"!!set {a}",
    b"!!binary AAAA", b"0b" + b"1" * 5000, b"9" * 5000, b"[" * 200, b"{a = 1, a = 2}",
    b"<<: *x", b"? [1]\n: 2", b"\x00", b"\xff\xfe", b'"\\ud800"', b"nan", b"-inf", b"\t",
]  # fmt: skip
"""Fragments that TOML and YAML parsers treat specially, inserted by :func:`mutated_bytes`."""


@st.composite
def mutated_bytes(draw: st.DrawFn, data: bytes) -> bytes:
    """``data`` with 1–3 byte-level corruptions (random bytes or :data:`SNIPPETS`)."""
    buf = bytearray(data)
    for _ in range(draw(st.integers(min_value=1, max_value=3))):
        n = len(buf)
        op = draw(st.sampled_from(["truncate", "delete", "insert", "flip", "duplicate", "snippet"]))
        i = draw(st.integers(min_value=0, max_value=max(n - 1, 0)))
        j = draw(st.integers(min_value=i, max_value=max(n, i)))
        if op == "truncate":
            del buf[i:]
        elif op == "delete":
            del buf[i:j]
        elif op == "insert":
            buf[i:i] = draw(st.binary(min_size=1, max_size=8))
        elif op == "flip" and n:
            buf[i] = draw(st.integers(min_value=0, max_value=255))
        elif op == "duplicate":
            buf[j:j] = buf[i:j]
        elif op == "snippet":
            buf[i:i] = draw(st.sampled_from(SNIPPETS))
    return bytes(buf)


# ----------------------------------------------------------------------------------- arrays ---

DTYPES = ["<f8", ">f8", "<f4", "<i8", ">i4", "u1", "?", "<c16", "<U3", "O", "V4"]


@st.composite
def arrays(draw: st.DrawFn, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Small arrays of numeric and non-numeric dtypes, with NaN and inf among the floats."""
    dtype = np.dtype(draw(st.sampled_from(DTYPES)))
    if shape is None:
        shape = tuple(draw(st.lists(st.integers(0, 4), min_size=0, max_size=3)))
    n = math.prod(shape)
    if dtype.kind == "f" or dtype.kind == "c":
        values = draw(st.lists(st.floats(allow_nan=True, width=32), min_size=n, max_size=n))
    elif dtype.kind == "U":
        values = draw(st.lists(st.text(max_size=3), min_size=n, max_size=n))
    elif dtype.kind == "O":
        values = draw(st.lists(st.integers(), min_size=n, max_size=n))
    elif dtype.kind == "V":
        return np.zeros(shape, dtype=dtype)
    else:
        info = np.iinfo(dtype) if dtype.kind in "iu" else None
        lo, hi = (int(info.min), int(info.max)) if info else (0, 1)
        values = draw(st.lists(st.integers(lo, hi), min_size=n, max_size=n))
    arr = np.array(values, dtype=dtype).reshape(shape)
    return np.asfortranarray(arr) if draw(st.booleans()) else arr


def npy_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=arr.dtype.hasobject)
    return buf.getvalue()


def npz_bytes(arrays_by_name: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays_by_name)
    return buf.getvalue()
