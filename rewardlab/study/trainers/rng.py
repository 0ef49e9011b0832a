"""A counter-based random stream per run: SplitMix64 (Steele, Lea & Flood, 2014).

The ``n``-th uniform of the stream with key ``k`` is

``u(k, n) = ⌊mix(k + (n + 1)·φ) / 2^11⌋ · 2^-53``,  ``φ = 0x9E3779B97F4A7C15``,

where ``mix`` is SplitMix64's finalizer (two xor-shift-multiply rounds, the constants of
Stafford's "Mix13"); arithmetic is modulo 2^64. This is exactly SplitMix64's output sequence for
the seed ``k``. Because a draw is a pure function of ``(key, counter)``:

* every run (one reward variant, one seed) owns its stream, whatever else shares its batch;
* the numpy path (vectorized across runs, and across a block of counters at once) and the compiled
  path produce bit-identical numbers — both do the same integer arithmetic;
* a result never depends on the process, the backend or the order in which runs execute.

Keys come from :func:`stream_key`, a BLAKE2b hash of a label (never Python's salted ``hash``).

Example:
    >>> import numpy as np
    >>> k = stream_key("example", 0)
    >>> u = uniform(np.array([k], dtype=np.uint64), 0)
    >>> u.shape, bool(0.0 <= u[0] < 1.0)
    ((1,), True)
    >>> bool(uniform(np.array([k], np.uint64), 5)[0] == uniform_block(np.array([k], np.uint64),
    ...      0, 6)[0, 5])
    True
"""

from __future__ import annotations

import hashlib

import numpy as np

__all__ = [
    "GOLDEN",
    "MIX1",
    "MIX2",
    "UNIT",
    "mix64",
    "stream_key",
    "subkeys",
    "uniform",
    "uniform_block",
]

#: SplitMix64's increment, ⌊2^64/ϕ⌋ (odd).
GOLDEN = 0x9E3779B97F4A7C15
#: The finalizer's multipliers.
MIX1 = 0xBF58476D1CE4E5B9
MIX2 = 0x94D049BB133111EB
#: 2^-53: maps the top 53 bits to [0, 1).
UNIT = 1.0 / 9007199254740992.0

_MASK = (1 << 64) - 1
_S30, _S27, _S31, _S11 = (np.uint64(k) for k in (30, 27, 31, 11))
_M1, _M2 = np.uint64(MIX1), np.uint64(MIX2)


def stream_key(*parts: object) -> int:
    """A 64-bit key from a label: BLAKE2b (8-byte digest) of ``"/".join(map(str, parts))``.

    Example:
        >>> stream_key("rewardlab", 1) == stream_key("rewardlab", 1) != stream_key("rewardlab", 2)
        True
    """
    label = "/".join(str(p) for p in parts).encode("utf-8")
    return int.from_bytes(hashlib.blake2b(label, digest_size=8).digest(), "little")


def mix64(z: np.ndarray) -> np.ndarray:
    """SplitMix64's finalizer on a ``uint64`` array (modulo 2^64)."""
    z = z.astype(np.uint64, copy=True)
    z ^= z >> _S30
    z *= _M1
    z ^= z >> _S27
    z *= _M2
    z ^= z >> _S31
    return z


def _offset(counter: int) -> np.uint64:
    return np.uint64(((counter + 1) * GOLDEN) & _MASK)


def uniform(keys: np.ndarray, counter: int) -> np.ndarray:
    """``u(k, counter)`` for every key of a ``uint64`` array: float64 in ``[0, 1)``."""
    z = mix64(keys + _offset(counter))
    return (z >> _S11).astype(np.float64) * UNIT


def uniform_block(keys: np.ndarray, start: int, count: int) -> np.ndarray:
    """``u(k, start + j)`` for every key ``k`` and ``j < count``, shape ``(len(keys), count)``."""
    offs = (np.arange(start + 1, start + count + 1, dtype=np.uint64) * np.uint64(GOLDEN))[None, :]
    z = mix64(keys[:, None] + offs)
    return (z >> _S11).astype(np.float64) * UNIT


def subkeys(keys: np.ndarray, count: int) -> np.ndarray:
    """``count`` derived keys per key (``mix(k + (i+1)·φ)``), shape ``(len(keys), count)``.

    Evaluation gives episode ``i`` its own stream this way.
    """
    offs = (np.arange(1, count + 1, dtype=np.uint64) * np.uint64(GOLDEN))[None, :]
    return mix64(keys[:, None] + offs)
