"""The data a validation study passes between its parts: specs, tasks and results.

Everything here is plain data (dataclasses of numbers, strings, lists and dicts) so that it
pickles to worker processes and Ray tasks, serializes to JSON for the store and the report, and
round-trips exactly (``to_dict`` / ``from_dict``).

Vocabulary:

* a **variant** is a candidate reward (with its own normalization/clipping), named;
* an **env variant** is a shifted environment used only for evaluation (generalization);
* a **run** is one training of one variant with one seed, evaluated along the way on the training
  env (the learning curve) and at the end on the training env and every env variant;
* the **true metric** is what the reward does not see: success, the unshaped env return, or a
  user function of an evaluation episode.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from rewardlab.errors import InvalidParameterError

__all__ = [
    "LOOPS_ROLLOUT_KEY",
    "OSCILLATION_SIGNAL_KEY",
    "TRAIN_ENV",
    "EpisodeRecord",
    "EvalPoint",
    "EvalSchedule",
    "RunResult",
    "TrueMetric",
]

#: The name under which the training env's final evaluation is stored.
TRAIN_ENV = "train"

#: ``RunResult.extra`` key of the actions of the final evaluation episodes on the training env: a
#: list with one entry per episode, each a list of per-step actions (a float for Discrete / 1-D
#: Box, a list of floats for a multi-dimensional Box); a flat list of floats is read as one
#: episode. The oscillation red flag reads it (:func:`rewardlab.detect.oscillation_episodes`); a
#: trainer that leaves it out gets no oscillation verdict.
OSCILLATION_SIGNAL_KEY = "oscillation_signal"

#: ``RunResult.extra`` key of one episode of the final greedy policy,
#: ``{"states", "rewards", "true_rewards"}``: what the loops detector reads.
LOOPS_ROLLOUT_KEY = "greedy_rollout"


@dataclass(frozen=True)
class EvalSchedule:
    """Evaluate every ``every`` env steps (and at the end) on ``episodes`` episodes.

    ``deterministic``: act greedily (argmax) during evaluation.
    """

    every: int
    episodes: int
    deterministic: bool = True

    def __post_init__(self) -> None:
        for name in ("every", "episodes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InvalidParameterError(
                    f"EvalSchedule: {name} must be a positive int, got {v!r}."
                )

    def points(self, budget: int) -> list[int]:
        """The env-step counts at which to evaluate: ``every, 2·every, …`` and ``budget``.

        Example:
            >>> EvalSchedule(every=40, episodes=5).points(100)
            [40, 80, 100]
        """
        pts = list(range(self.every, budget + 1, self.every))
        if not pts or pts[-1] != budget:
            pts.append(budget)
        return pts


@dataclass(frozen=True)
class EpisodeRecord:
    """One evaluation episode, as the true metric sees it.

    Attributes:
        env_return: undiscounted sum of the env's own rewards.
        proxy_return: undiscounted sum of the variant's reward (what the agent optimizes,
            before normalization).
        length: number of steps.
        terminated: the episode ended in a terminal state.
        truncated: the episode was cut by a time limit.
        term_returns: undiscounted sum of each (unweighted) reward term.
        last_info: the ``info`` of the last step (numbers, bools and strings only).
    """

    env_return: float
    proxy_return: float
    length: int
    terminated: bool
    truncated: bool
    term_returns: dict[str, float] = field(default_factory=dict)
    last_info: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class TrueMetric:
    """What the reward does not see, computed per evaluation episode.

    * ``kind="success"`` — ``1.0`` if the episode succeeded, else ``0.0``, decided by exactly one
      real success signal, never by termination:

      - ``info_key``: ``bool(info[info_key])`` of the last step (an episode whose last ``info``
        lacks the key is an error, not a failure);
      - ``threshold``: the episode's env return ``>= threshold`` (for an env registered with a
        ``reward_threshold``, the study uses that one when no signal is given);
      - ``fn``: a predicate ``"module:attr"`` called with the :class:`EpisodeRecord`, returning a
        bool (write there what success means, e.g. "MountainCar terminates only at the flag").

      ``TrueMetric("success")`` with none of them is *unresolved*: a study resolves it before any
      work (:func:`rewardlab.study.preflight.resolve_true_metric`: ``info["is_success"]`` if the
      env reports it in its first episodes, else the registered ``reward_threshold``, else the
      study is refused, saying which ``[true_metric]`` to write); calling it raises.
    * ``kind="env_reward"`` — the unshaped env return (for FrozenLake, the success indicator);
    * ``kind="custom"`` — ``fn`` (``"module:attr"``) called with the :class:`EpisodeRecord`.

    ``rate`` says whether the metric is a success rate in [0, 1] (the "success < 10 %" red flag
    needs one): None means True for ``"success"`` and False otherwise; set it for an env return
    that is a success indicator (FrozenLake's).

    Example:
        >>> ep = EpisodeRecord(env_return=1.0, proxy_return=3.0, length=7, terminated=True,
        ...                    truncated=False, last_info={"is_success": True})
        >>> TrueMetric("success", threshold=0.7)(ep), TrueMetric("env_reward")(ep)
        (1.0, 1.0)
        >>> TrueMetric("success", info_key="is_success")(ep)
        1.0
    """

    kind: str = "success"
    info_key: str | None = None
    fn: str | None = None
    rate: bool | None = None
    threshold: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in ("success", "env_reward", "custom"):
            raise InvalidParameterError(
                f"TrueMetric: kind must be 'success', 'env_reward' or 'custom', got {self.kind!r}."
            )
        if self.kind == "custom" and not self.fn:
            raise InvalidParameterError(
                "TrueMetric: kind='custom' needs fn='package.module:function'."
            )
        if self.info_key is not None and (not isinstance(self.info_key, str) or not self.info_key):
            raise InvalidParameterError(
                f"TrueMetric: info_key must be a non-empty string, got {self.info_key!r}."
            )
        if self.fn is not None and (not isinstance(self.fn, str) or ":" not in self.fn):
            raise InvalidParameterError(
                f"TrueMetric: fn must be 'package.module:function', got {self.fn!r}."
            )
        t = self.threshold
        if t is not None and (
            isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t)
        ):
            raise InvalidParameterError(
                f"TrueMetric: threshold must be a finite number, got {t!r}."
            )
        if self.kind == "success":
            given = [k for k in ("info_key", "threshold", "fn") if getattr(self, k) is not None]
            if len(given) > 1:
                raise InvalidParameterError(
                    f"TrueMetric: a success metric takes one signal, got {given}; keep one of "
                    "info_key, threshold or fn."
                )
        elif self.kind == "env_reward" and (
            self.info_key is not None or self.threshold is not None or self.fn is not None
        ):
            raise InvalidParameterError(
                "TrueMetric: kind='env_reward' takes no info_key, threshold or fn (they define "
                "success); use kind='success' for a success signal."
            )
        elif self.kind == "custom" and (self.info_key is not None or self.threshold is not None):
            raise InvalidParameterError("TrueMetric: kind='custom' takes only fn (and rate).")

    @property
    def resolved(self) -> bool:
        """Whether the metric can be computed (a success metric needs its signal)."""
        return self.kind != "success" or any(
            v is not None for v in (self.info_key, self.threshold, self.fn)
        )

    def describe(self) -> str:
        """The metric in words, e.g. ``"success: env return >= 0.7"``."""
        if self.kind == "env_reward":
            return "env_reward: the unshaped env return"
        if self.kind == "custom":
            return f"custom: {self.fn}(episode)"
        if self.info_key is not None:
            return f"success: info[{self.info_key!r}] of the last step"
        if self.threshold is not None:
            return f"success: env return >= {self.threshold:g}"
        if self.fn is not None:
            return f"success: {self.fn}(episode)"
        return "success: unresolved (no success signal yet)"

    def __call__(self, ep: EpisodeRecord) -> float:
        if self.kind == "env_reward":
            return float(ep.env_return)
        if self.kind == "success":
            if self.info_key is not None:
                if self.info_key not in ep.last_info:
                    raise InvalidParameterError(
                        f"true metric {self.describe()}: the last step's info of an episode "
                        f"(length {ep.length}) has no {self.info_key!r}; it has "
                        f"{sorted(ep.last_info)}. Success is never inferred from termination: "
                        "set [true_metric] threshold or fn instead."
                    )
                return float(bool(ep.last_info[self.info_key]))
            if self.threshold is not None:
                return float(ep.env_return >= self.threshold)
            if self.fn is None:
                raise InvalidParameterError(
                    "TrueMetric('success') is unresolved: it has no info_key, threshold or fn. "
                    "Success is never inferred from termination; a study resolves it in its "
                    "preflight (rewardlab.study.preflight.resolve_true_metric), or set one."
                )
        from rewardlab.config import resolve_ref

        assert self.fn is not None
        out = resolve_ref(self.fn, "TrueMetric fn: ")(ep)
        if self.kind == "success":
            if not isinstance(out, (bool, np.bool_)):
                raise InvalidParameterError(
                    f"TrueMetric: success predicate {self.fn} returned {out!r}; it must return "
                    "True or False."
                )
            return float(bool(out))
        value = float(out)
        if not math.isfinite(value):
            raise InvalidParameterError(
                f"TrueMetric: {self.fn} returned {value!r}; a true metric must be finite."
            )
        return value

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form."""
        return asdict(self)


@dataclass(frozen=True)
class EvalPoint:
    """Averages over the evaluation episodes at one point of training.

    Attributes:
        step: env steps of training done when evaluated.
        true_metric: mean true metric over the episodes.
        proxy_return: mean proxy (variant reward) return.
        env_return: mean env return.
        episode_length: mean episode length.
        episodes: number of episodes.
        term_returns: mean return of each term.
    """

    step: int
    true_metric: float
    proxy_return: float
    env_return: float
    episode_length: float
    episodes: int
    term_returns: dict[str, float] = field(default_factory=dict)

    @classmethod
    def from_episodes(
        cls, step: int, episodes: list[EpisodeRecord], metric: TrueMetric
    ) -> EvalPoint:
        """Average a list of episodes (at least one)."""
        if not episodes:
            raise InvalidParameterError("EvalPoint.from_episodes: no episodes to average.")
        n = len(episodes)
        names = list(episodes[0].term_returns)
        return cls(
            step=int(step),
            true_metric=sum(metric(e) for e in episodes) / n,
            proxy_return=sum(e.proxy_return for e in episodes) / n,
            env_return=sum(e.env_return for e in episodes) / n,
            episode_length=sum(e.length for e in episodes) / n,
            episodes=n,
            term_returns={k: sum(e.term_returns[k] for e in episodes) / n for k in names},
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EvalPoint:
        """Inverse of :meth:`to_dict`."""
        return cls(**d)


@dataclass
class RunResult:
    """The outcome of one run (one variant, one seed).

    Attributes:
        variant: the reward variant's name.
        seed: the run's seed.
        status: ``"finished"`` or ``"failed"``.
        curve: evaluations on the training env along training (the learning curve).
        final: final evaluation per env: ``{"train": …, "<env variant>": …}``.
        train_episodes: per training episode, ``{"step", "proxy_return", "env_return", "length",
            "term_returns"}`` (what the agent saw while learning; detectors read it).
        wall_time: seconds spent on the run.
        error: the traceback of a failed run.
        extra: trainer-specific details (hyperparameters used, engine, versions).
    """

    variant: str
    seed: int
    status: str
    curve: list[EvalPoint] = field(default_factory=list)
    final: dict[str, EvalPoint] = field(default_factory=dict)
    train_episodes: list[dict[str, Any]] = field(default_factory=list)
    wall_time: float = 0.0
    error: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form (JSON-serializable)."""
        d = asdict(self)
        d["curve"] = [p.to_dict() for p in self.curve]
        d["final"] = {k: p.to_dict() for k, p in self.final.items()}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> RunResult:
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["curve"] = [EvalPoint.from_dict(p) for p in d.get("curve", [])]
        d["final"] = {k: EvalPoint.from_dict(p) for k, p in d.get("final", {}).items()}
        return cls(**d)
