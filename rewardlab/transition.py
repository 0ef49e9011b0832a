"""The batch of transitions that every reward term reads.

A term is a function of a :class:`Transition`: a batch of ``N`` transitions ``(s, a, s')`` with a
leading env axis (``N = 1`` for a single Gymnasium env). Wrappers build it; terms only read it.

``terminated`` and ``truncated`` are kept apart. ``next_obs`` is always the *real* next observation
``s'`` of the transition: at the end of an episode it is the final observation (never the reset
observation of the next episode), whatever the env's autoreset convention.

Example:
    >>> import numpy as np
    >>> tr = Transition.single(obs=np.zeros(2), action=np.ones(2), next_obs=np.ones(2),
    ...                        env_reward=1.0, terminated=False, truncated=False, info={"x": 3})
    >>> tr.num_envs, tr.next_obs.shape, tr.info_array("x").tolist()
    (1, (1, 2), [3.0])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from rewardlab.errors import EnvInterfaceError

__all__ = ["FALSE1", "TRUE1", "InfoView", "Transition", "batch1", "step_index1", "take_rows"]

#: Read-only ``(1,)`` flags for single-env batches (shared, so they must never be written).
TRUE1 = np.ones(1, dtype=bool)
FALSE1 = np.zeros(1, dtype=bool)
TRUE1.flags.writeable = False
FALSE1.flags.writeable = False

_STEPS = np.arange(4096, dtype=np.int64)
_STEPS.flags.writeable = False


def step_index1(t: int) -> np.ndarray:
    """The read-only int64 ``(1,)`` array ``[t]`` (a view of a shared range: no allocation).

    Example:
        >>> step_index1(3).tolist(), step_index1(5000).tolist()
        ([3], [5000])
    """
    if t < 4096:
        return _STEPS[t : t + 1]
    out = np.array([t], dtype=np.int64)
    out.flags.writeable = False
    return out


def batch1(x: Any) -> Any:
    """Add a leading env axis of size 1 to an observation or action (arrays, dicts, tuples).

    Example:
        >>> batch1(np.arange(3)).shape, batch1(2).shape, batch1({"a": np.zeros(2)})["a"].shape
        ((1, 3), (1,), (1, 2))
    """
    if isinstance(x, np.ndarray):
        return x[None]
    if isinstance(x, (int, float, np.generic)):
        return np.array([x])
    if isinstance(x, Mapping):
        return {k: batch1(v) for k, v in x.items()}
    if isinstance(x, tuple):
        return tuple(batch1(v) for v in x)
    return np.asarray(x)[None]


def take_rows(batch: Any, rows: np.ndarray, values: Sequence[Any]) -> Any:
    """Return a copy of ``batch`` whose rows ``rows`` are replaced by ``values`` (one per row).

    Used to put the real final observations of finished episodes in place of the reset
    observations that vector envs return.
    """
    if isinstance(batch, Mapping):
        return {k: take_rows(batch[k], rows, [v[k] for v in values]) for k in batch}
    if isinstance(batch, tuple):
        return tuple(take_rows(b, rows, [v[j] for v in values]) for j, b in enumerate(batch))
    out = np.array(batch, copy=True)
    for i, v in zip(rows.tolist(), values, strict=True):
        out[i] = v
    return out


class InfoView:
    """Uniform per-env access to ``info`` in the three conventions rewardlab wraps.

    * ``"single"``: one ``dict`` (a single Gymnasium env);
    * ``"vector"``: Gymnasium's vector convention, a dict of arrays with ``"_key"`` masks;
    * ``"list"``: SB3's list of one dict per env.

    In Gymnasium's SAME_STEP autoreset mode the info of a finished episode's last step is in
    ``info["final_info"]``; pass it as ``final`` with its mask so terms see the info of the
    transition they score, not the reset info.
    """

    __slots__ = ("_final", "_final_mask", "_info", "kind", "num_envs")

    def __init__(
        self,
        info: Any,
        kind: str,
        num_envs: int,
        final: Mapping[str, Any] | None = None,
        final_mask: np.ndarray | None = None,
    ) -> None:
        self._info = info
        self.kind = kind
        self.num_envs = num_envs
        self._final = final
        self._final_mask = final_mask

    @property
    def raw(self) -> Any:
        """The info object exactly as the env returned it."""
        return self._info

    def get(self, i: int) -> Mapping[str, Any]:
        """The info dict of env ``i`` (built on demand for the vector convention)."""
        if self.kind == "single":
            return self._info
        if self.kind == "list":
            return self._info[i]
        src = self._info
        if self._final is not None and self._final_mask is not None and self._final_mask[i]:
            src = self._final
        return {
            k: v[i]
            for k, v in src.items()
            if not k.startswith("_") and (f"_{k}" not in src or src[f"_{k}"][i])
        }

    def array(self, key: str, default: float = np.nan) -> np.ndarray:
        """Values of ``key`` for every env as a float64 array (``default`` where absent)."""
        out = np.full(self.num_envs, default, dtype=np.float64)
        if self.kind == "single":
            if key in self._info:
                out[0] = self._info[key]
            return out
        if self.kind == "list":
            for i, d in enumerate(self._info):
                if key in d:
                    out[i] = d[key]
            return out
        for src, rows in self._sources():
            if key in src:
                mask = src.get(f"_{key}", np.ones(self.num_envs, dtype=bool)) & rows
                out[mask] = np.asarray(src[key], dtype=np.float64)[mask]
        return out

    def present(self, key: str) -> np.ndarray:
        """Boolean mask of the envs whose info holds ``key``."""
        if self.kind == "single":
            return np.array([key in self._info])
        if self.kind == "list":
            return np.array([key in d for d in self._info])
        out = np.zeros(self.num_envs, dtype=bool)
        for src, rows in self._sources():
            if key in src:
                out |= src.get(f"_{key}", np.ones(self.num_envs, dtype=bool)) & rows
        return out

    def _sources(self) -> list[tuple[Mapping[str, Any], np.ndarray]]:
        if self._final is None or self._final_mask is None:
            return [(self._info, np.ones(self.num_envs, dtype=bool))]
        return [(self._info, ~self._final_mask), (self._final, self._final_mask)]


class Transition:
    """A batch of ``N`` transitions ``(s_t, a_t, s_{t+1})``, one per env. Read-only by convention.

    Attributes:
        obs: ``s_t``, batched with a leading env axis (an array, or a dict/tuple of arrays).
        action: ``a_t``, batched.
        next_obs: the real ``s_{t+1}`` (the final observation when the episode ended).
        env_reward: the env's own reward, float64 ``(N,)``.
        terminated: ``(N,)`` bool — the MDP reached a terminal state (its value is 0).
        truncated: ``(N,)`` bool — the episode was cut (time limit); ``s_{t+1}`` is not terminal.
        infos: per-env access to ``info`` (:class:`InfoView`).
        t: ``(N,)`` int, index of this step within its episode (0 for the first step).
        prev_action: ``a_{t-1}`` batched, meaningful where ``has_prev``; ``None`` if the wrapper
            does not track it (no term needs it).
        valid: ``(N,)`` bool; False on Gymnasium NEXT_STEP autoreset steps, which carry no
            transition and receive no reward.
        all_valid: ``valid.all()``, precomputed.
        any_terminated: ``terminated.any()``, precomputed.
    """

    __slots__ = (
        "action",
        "all_valid",
        "any_terminated",
        "env_reward",
        "infos",
        "next_obs",
        "obs",
        "prev_action",
        "t",
        "terminated",
        "truncated",
        "valid",
    )

    def __init__(
        self,
        obs: Any,
        action: Any,
        next_obs: Any,
        env_reward: np.ndarray,
        terminated: np.ndarray,
        truncated: np.ndarray,
        infos: InfoView,
        t: np.ndarray,
        prev_action: Any,
        valid: np.ndarray,
        all_valid: bool | None = None,
        any_terminated: bool | None = None,
    ) -> None:
        self.obs = obs
        self.action = action
        self.next_obs = next_obs
        self.env_reward = env_reward
        self.terminated = terminated
        self.truncated = truncated
        self.infos = infos
        self.t = t
        self.prev_action = prev_action
        self.valid = valid
        if all_valid is None:
            all_valid = bool(valid.all())
        if any_terminated is None:
            any_terminated = bool(terminated.any())
        self.all_valid = all_valid
        self.any_terminated = any_terminated

    @property
    def has_prev(self) -> np.ndarray:
        """``(N,)`` bool: whether ``a_{t-1}`` exists (False on the first step of an episode)."""
        return self.t > 0

    @property
    def num_envs(self) -> int:
        """The batch size ``N``."""
        return int(self.env_reward.shape[0])

    def info_array(self, key: str, default: float = np.nan) -> np.ndarray:
        """``info[key]`` for every env as float64 ``(N,)``; ``default`` where it is absent."""
        return self.infos.array(key, default)

    @classmethod
    def single(
        cls,
        obs: Any,
        action: Any,
        next_obs: Any,
        env_reward: float,
        terminated: bool,
        truncated: bool,
        info: Mapping[str, Any] | None = None,
        t: int | None = None,
        prev_action: Any = None,
    ) -> Transition:
        """Build a batch of one transition from unbatched values (handy in tests and notebooks).

        ``t`` defaults to 1 when ``prev_action`` is given (a previous step exists), else 0.
        """
        if t is None:
            t = 0 if prev_action is None else 1
        return cls(
            obs=batch1(obs),
            action=batch1(action),
            next_obs=batch1(next_obs),
            env_reward=np.array([float(env_reward)]),
            terminated=np.array([bool(terminated)]),
            truncated=np.array([bool(truncated)]),
            infos=InfoView(dict(info or {}), "single", 1),
            t=np.array([t]),
            prev_action=None if prev_action is None else batch1(prev_action),
            valid=np.ones(1, dtype=bool),
        )


def as_float_array(value: Any, num_envs: int, what: str) -> np.ndarray:
    """Coerce a term's output to float64 ``(N,)``, or raise naming the shapes.

    A scalar is accepted only for ``N == 1``; anything else must already have shape ``(N,)``.
    """
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == (num_envs,):
        return arr
    if arr.ndim == 0 and num_envs == 1:
        return arr.reshape(1)
    from rewardlab.errors import TermShapeError

    raise TermShapeError(
        f"{what} returned an array of shape {arr.shape}; expected ({num_envs},), one value per "
        "env. Return one float per env (e.g. reduce the last axis with .sum(-1) or index [..., 0])."
    )


def require_box_like(x: Any, what: str) -> np.ndarray:
    """Return ``x`` as a float array with a leading env axis, or raise for dict/tuple spaces."""
    if isinstance(x, (Mapping, tuple)):
        raise EnvInterfaceError(
            f"{what} needs array observations/actions, got a {type(x).__name__}. "
            "Pass an extractor function that selects the array you mean."
        )
    return np.asarray(x, dtype=np.float64)
