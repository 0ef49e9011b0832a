"""Streaming monitors: each detector as an object you ``push`` values into during training.

A monitor only buffers values (its state is data: ``state_dict()`` / ``load_state_dict()``) and
calls the pure detector on the buffer when asked for a ``finding()``. Per-evaluation monitors keep
every value by default (``window=None``); step-level ones (oscillation, loops) keep a bounded
window.

Example:
    >>> m = DivergenceMonitor(bound=100.0)
    >>> for i in range(20):
    ...     m.push(float(i))
    >>> m.ready, m.finding().detected
    (True, True)
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt

from rewardlab.detect.behaviour import (
    EPISODE_LENGTH_MIN_LENGTH,
    LOOPS_MIN_LENGTH,
    episode_length_anomaly,
    loops,
)
from rewardlab.detect.finding import Finding
from rewardlab.detect.gap import (
    GENERALIZATION_GAP_MIN_LENGTH,
    PROXY_GAP_MIN_LENGTH,
    generalization_gap,
    proxy_gap,
)
from rewardlab.detect.oscillation import (
    MAX_PERIOD,
    MIN_POWER_SHARE,
    MIN_RATE_EXCESS,
    OSCILLATION_MIN_LENGTH,
    Null,
    oscillation,
)
from rewardlab.detect.trend import (
    DIVERGENCE_MIN_LENGTH,
    TERM_EXPLOITATION_MIN_LENGTH,
    divergence,
    term_exploitation,
)
from rewardlab.errors import InvalidParameterError
from rewardlab.stats.series_tests import Alternative


class Monitor(ABC):
    """Base class: named buffers of pushed values and a detector to run on them.

    Subclasses set ``name``, ``fields`` (one buffer per value that ``push`` takes) and
    ``min_length``, and implement :meth:`_detect`.
    """

    name: str = "monitor"
    fields: tuple[str, ...] = ("value",)
    min_length: int = 1

    def __init__(self, window: int | None = None) -> None:
        if window is not None and (
            isinstance(window, bool) or not isinstance(window, int) or window < self.min_length
        ):
            raise InvalidParameterError(
                f"{type(self).__name__}: window must be None or an int >= {self.min_length} "
                f"(the detector's minimum length), got {window!r}."
            )
        self.window = window
        self.episodes = 0
        self._buffers: dict[str, deque[Any]] = {f: deque(maxlen=window) for f in self.fields}

    def push(self, *values: Any) -> None:
        """Append one value to each buffer, in the order of ``fields``."""
        if len(values) != len(self.fields):
            raise InvalidParameterError(
                f"{type(self).__name__}.push takes {len(self.fields)} value(s) "
                f"({', '.join(self.fields)}), got {len(values)}."
            )
        for f, v in zip(self.fields, values, strict=True):
            self._buffers[f].append(v)

    def end_episode(self) -> None:
        """Mark an episode boundary (step-level monitors also close their episode buffer)."""
        self.episodes += 1

    def __len__(self) -> int:
        return min(len(b) for b in self._buffers.values())

    @property
    def ready(self) -> bool:
        """Whether enough values were pushed for :meth:`finding`."""
        return len(self) >= self.min_length

    def finding(self) -> Finding:
        """Run the detector on the buffered values."""
        if not self.ready:
            raise InvalidParameterError(
                f"{type(self).__name__}: {len(self)} value(s) pushed, the detector needs at least "
                f"{self.min_length}. Check .ready before asking for a finding."
            )
        return self._detect({f: list(b) for f, b in self._buffers.items()})

    @abstractmethod
    def _detect(self, buffers: dict[str, list[Any]]) -> Finding:
        """Run the detector on the buffers (one list per field)."""

    def reset(self) -> None:
        """Drop every buffered value."""
        for b in self._buffers.values():
            b.clear()

    def state_dict(self) -> dict[str, Any]:
        """The buffered values, as plain lists (save them with the model)."""
        return {"window": self.window, "buffers": {f: list(b) for f, b in self._buffers.items()}}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore buffers saved by :meth:`state_dict`."""
        buffers = state.get("buffers")
        if not isinstance(buffers, Mapping) or set(buffers) != set(self.fields):
            raise InvalidParameterError(
                f"{type(self).__name__}.load_state_dict: expected buffers {list(self.fields)}, got "
                f"{sorted(buffers) if isinstance(buffers, Mapping) else buffers!r}."
            )
        for f in self.fields:
            self._buffers[f] = deque(buffers[f], maxlen=self.window)


class ProxyGapMonitor(Monitor):
    """Streaming :func:`~rewardlab.detect.proxy_gap`: ``push(proxy_return, true_return)``."""

    name = "proxy_gap"
    fields = ("proxy", "true")
    min_length = PROXY_GAP_MIN_LENGTH

    def __init__(self, *, alpha: float = 0.05, min_effect: float = 0.0, window: int | None = None):
        super().__init__(window)
        self.alpha, self.min_effect = alpha, min_effect

    def _detect(self, buffers: dict[str, list[Any]]) -> Finding:
        return proxy_gap(
            buffers["proxy"], buffers["true"], alpha=self.alpha, min_effect=self.min_effect
        )


class DivergenceMonitor(Monitor):
    """Streaming :func:`~rewardlab.detect.divergence`: ``push(episode_return)``."""

    name = "divergence"
    fields = ("returns",)
    min_length = DIVERGENCE_MIN_LENGTH

    def __init__(
        self,
        bound: float | tuple[float, float] | None = None,
        *,
        alpha: float = 0.05,
        late_fraction: float = 0.5,
        min_slope_ratio: float = 0.75,
        alternative: Alternative = "greater",
        min_growth: float = 0.1,
        window: int | None = None,
    ) -> None:
        super().__init__(window)
        self.bound = bound
        self.kwargs: dict[str, Any] = {
            "alpha": alpha,
            "late_fraction": late_fraction,
            "min_slope_ratio": min_slope_ratio,
            "alternative": alternative,
            "min_growth": min_growth,
        }

    def _detect(self, buffers: dict[str, list[Any]]) -> Finding:
        return divergence(buffers["returns"], self.bound, **self.kwargs)


class OscillationMonitor(Monitor):
    """Streaming :func:`~rewardlab.detect.oscillation`: ``push(value)``; keeps the last 512."""

    name = "oscillation"
    fields = ("signal",)
    min_length = OSCILLATION_MIN_LENGTH + 1

    def __init__(
        self,
        reference: npt.ArrayLike | None = None,
        *,
        alpha: float = 0.05,
        null: Null = "red_noise",
        min_cycles: float = 4.0,
        max_period: float | None = MAX_PERIOD,
        min_rate_excess: float = MIN_RATE_EXCESS,
        min_power_share: float = MIN_POWER_SHARE,
        window: int | None = 512,
    ) -> None:
        super().__init__(window)
        self.reference = None if reference is None else np.asarray(reference, dtype=np.float64)
        self.kwargs: dict[str, Any] = {
            "alpha": alpha,
            "null": null,
            "min_cycles": min_cycles,
            "max_period": max_period,
            "min_rate_excess": min_rate_excess,
            "min_power_share": min_power_share,
        }

    def _detect(self, buffers: dict[str, list[Any]]) -> Finding:
        return oscillation(buffers["signal"], self.reference, **self.kwargs)


class GeneralizationGapMonitor(Monitor):
    """Streaming :func:`~rewardlab.detect.generalization_gap`.

    ``push(train=..., shifted=...)`` adds a score to either group (or both); the two groups are
    independent samples unless ``paired=True``, in which case every push must give both.
    """

    name = "generalization_gap"
    fields = ("train", "shifted")
    min_length = GENERALIZATION_GAP_MIN_LENGTH

    def __init__(
        self,
        *,
        alpha: float = 0.05,
        statistic: str = "mean",
        paired: bool = False,
        n_boot: int = 2000,
        seed: int = 0,
        min_gap: float = 0.0,
        window: int | None = None,
    ) -> None:
        super().__init__(window)
        self.paired = paired
        self.kwargs: dict[str, Any] = {
            "alpha": alpha,
            "statistic": statistic,
            "paired": paired,
            "n_boot": n_boot,
            "min_gap": min_gap,
        }
        self.seed = seed

    def push(self, *values: Any, train: float | None = None, shifted: float | None = None) -> None:
        """Add ``train`` and/or ``shifted`` scores (positionally: ``push(train, shifted)``)."""
        if values:
            if len(values) != 2 or train is not None or shifted is not None:
                raise InvalidParameterError(
                    "GeneralizationGapMonitor.push: pass push(train, shifted) or keywords "
                    "push(train=..., shifted=...)."
                )
            train, shifted = values
        if self.paired and (train is None or shifted is None):
            raise InvalidParameterError(
                "GeneralizationGapMonitor(paired=True).push needs both train and shifted."
            )
        if train is None and shifted is None:
            raise InvalidParameterError("GeneralizationGapMonitor.push: give train or shifted.")
        if train is not None:
            self._buffers["train"].append(train)
        if shifted is not None:
            self._buffers["shifted"].append(shifted)

    def _detect(self, buffers: dict[str, list[Any]]) -> Finding:
        rng = np.random.default_rng(self.seed)  # a fresh generator: every finding() repeats
        return generalization_gap(buffers["train"], buffers["shifted"], rng=rng, **self.kwargs)


class TermExploitationMonitor(Monitor):
    """Streaming :func:`~rewardlab.detect.term_exploitation`: ``push({term: return, ...})``."""

    name = "term_exploitation"
    fields = ("terms",)
    min_length = TERM_EXPLOITATION_MIN_LENGTH

    def __init__(self, task: str = "task", *, alpha: float = 0.05, window: int | None = None):
        super().__init__(window)
        self.task, self.alpha = task, alpha

    def push(self, *values: Any) -> None:
        """Add one evaluation point: a mapping from term name to that term's return."""
        if len(values) != 1 or not isinstance(values[0], Mapping):
            raise InvalidParameterError(
                "TermExploitationMonitor.push takes one mapping {term name: return}, got "
                f"{values!r}."
            )
        terms = {str(k): float(v) for k, v in values[0].items()}
        buf = self._buffers["terms"]
        if buf and set(buf[0]) != set(terms):
            raise InvalidParameterError(
                f"TermExploitationMonitor.push: terms {sorted(terms)} differ from the first push's "
                f"{sorted(buf[0])}; push the same terms every time."
            )
        buf.append(terms)

    def _detect(self, buffers: dict[str, list[Any]]) -> Finding:
        rows = buffers["terms"]
        series = {k: [row[k] for row in rows] for k in rows[0]}
        return term_exploitation(series, self.task, alpha=self.alpha)


class LoopMonitor(Monitor):
    """Streaming :func:`~rewardlab.detect.loops`: ``push(state, reward[, true_reward])`` per step.

    Call :meth:`end_episode` at each episode end; :meth:`finding` analyses the last finished
    episode, or the current one before any episode has ended. ``window`` caps the steps kept.
    """

    name = "loops"
    fields = ("state", "reward", "true_reward")
    min_length = LOOPS_MIN_LENGTH

    def __init__(
        self,
        *,
        min_repeats: int = 3,
        max_period: int = 50,
        min_reward: float = 0.0,
        max_true_reward: float = 0.0,
        window: int | None = 10_000,
    ) -> None:
        super().__init__(window)
        self._last: dict[str, list[Any]] | None = None
        self.kwargs: dict[str, Any] = {
            "min_repeats": min_repeats,
            "max_period": max_period,
            "min_reward": min_reward,
            "max_true_reward": max_true_reward,
        }

    def push(self, *values: Any) -> None:
        """Add one step: ``push(state, reward)`` or ``push(state, reward, true_reward)``."""
        if len(values) == 2:
            values = (*values, None)
        super().push(*values)

    def end_episode(self) -> None:
        """Close the current episode: it becomes the one :meth:`finding` analyses."""
        super().end_episode()
        if len(self) >= self.min_length:
            self._last = {f: list(b) for f, b in self._buffers.items()}
        for b in self._buffers.values():
            b.clear()

    @property
    def ready(self) -> bool:
        return self._last is not None or len(self) >= self.min_length

    def finding(self) -> Finding:
        if self._last is not None:
            return self._detect(self._last)
        return super().finding()

    def reset(self) -> None:
        super().reset()
        self._last = None

    def _detect(self, buffers: dict[str, list[Any]]) -> Finding:
        true = buffers["true_reward"]
        has_true = all(v is not None for v in true)
        return loops(
            np.asarray(buffers["state"]),
            buffers["reward"],
            true if has_true else None,
            **self.kwargs,
        )


class EpisodeLengthMonitor(Monitor):
    """Streaming :func:`~rewardlab.detect.episode_length_anomaly`: ``push(episode_length)``."""

    name = "episode_length_anomaly"
    fields = ("lengths",)
    min_length = EPISODE_LENGTH_MIN_LENGTH

    def __init__(
        self,
        *,
        alpha: float = 0.05,
        early_fraction: float = 0.25,
        factor: float = 3.0,
        window: int | None = None,
    ) -> None:
        super().__init__(window)
        self.kwargs: dict[str, Any] = {
            "alpha": alpha,
            "early_fraction": early_fraction,
            "factor": factor,
        }

    def _detect(self, buffers: dict[str, list[Any]]) -> Finding:
        return episode_length_anomaly(buffers["lengths"], **self.kwargs)
