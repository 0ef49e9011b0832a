"""How a study names an environment and a reward variant, as picklable plain data.

A worker process (or a Ray task) rebuilds the env and the reward from these specs, so nothing
unpicklable (a lambda in a reward, an open env) crosses process boundaries unless the user hands
rewardlab a Python object, which is then shipped with cloudpickle.

Example:
    >>> spec = EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "4x4", "is_slippery": False})
    >>> env = spec.make()
    >>> env.spec.max_episode_steps, spec.tabular(gamma=0.9).n_states
    (100, 16)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from rewardlab.errors import ConfigError, EnvInterfaceError, InvalidParameterError
from rewardlab.reward import Reward

__all__ = ["EnvSpec", "RunTask", "VariantSpec"]


@dataclass(frozen=True)
class EnvSpec:
    """An environment: a Gymnasium id or a ``"module:factory"``, with keyword arguments.

    Attributes:
        id: a registered Gymnasium id (``gymnasium.make(id, **kwargs)``).
        factory: ``"package.module:function"`` returning a ``gymnasium.Env`` (called with
            ``kwargs``).
        kwargs: keyword arguments.
        max_episode_steps: optional time limit (``TimeLimit``) on top of the env's own.
        base_dir: directory searched first for ``factory`` (the study file's; not part of the
            plain-data form).
    """

    id: str | None = None
    factory: str | None = None
    kwargs: dict[str, Any] = field(default_factory=dict)
    max_episode_steps: int | None = None
    base_dir: str | None = field(default=None, compare=False, repr=False)

    def __post_init__(self) -> None:
        if (self.id is None) == (self.factory is None):
            raise InvalidParameterError(
                f"EnvSpec: give exactly one of id= (a Gymnasium id) or factory= "
                f"('module:function'), got id={self.id!r}, factory={self.factory!r}."
            )

    @property
    def label(self) -> str:
        """A short human-readable name."""
        base = self.id or str(self.factory)
        if self.kwargs:
            base += "(" + ", ".join(f"{k}={v!r}" for k, v in sorted(self.kwargs.items())) + ")"
        return base

    def make(self) -> gym.Env:
        """Build the env."""
        if self.id is not None:
            env = gym.make(self.id, **self.kwargs)
        else:
            from rewardlab.config import resolve_ref

            assert self.factory is not None
            env = resolve_ref(self.factory, "env factory: ", self.base_dir)(**self.kwargs)
            if not isinstance(env, gym.Env):
                raise EnvInterfaceError(
                    f"env factory {self.factory!r} returned {type(env).__name__}, not a "
                    "gymnasium.Env."
                )
        if self.max_episode_steps is not None:
            env = gym.wrappers.TimeLimit(env, max_episode_steps=self.max_episode_steps)
        return env

    def time_limit(self, env: gym.Env | None = None) -> int | None:
        """The episode step limit the env enforces (None if unlimited)."""
        if self.max_episode_steps is not None:
            return self.max_episode_steps
        env = env if env is not None else self.make()
        spec = getattr(env, "spec", None)
        return None if spec is None else spec.max_episode_steps

    def tabular(self, gamma: float) -> Any:
        """The env as a :class:`rewardlab.mdp.TabularMDP` (toy-text envs, rewardlab's hack envs).

        Raises :class:`~rewardlab.errors.EnvInterfaceError` if the env has no tabular model.
        """
        from rewardlab.mdp import from_gymnasium

        env = self.make()
        base = env.unwrapped
        if hasattr(base, "to_tabular"):
            return base.to_tabular(gamma=gamma)
        if hasattr(base, "P"):
            return from_gymnasium(env, gamma=gamma)
        raise EnvInterfaceError(
            f"{self.label} has no tabular model (no env.unwrapped.P or to_tabular()); the "
            "tabular Q-learning engine needs one. Use trainer 'sb3' or your own trainer."
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain-data form."""
        return {
            "id": self.id,
            "factory": self.factory,
            "kwargs": dict(self.kwargs),
            "max_episode_steps": self.max_episode_steps,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> EnvSpec:
        """Inverse of :meth:`to_dict`."""
        return cls(**d)


@dataclass(frozen=True)
class VariantSpec:
    """A candidate reward: the reward (as a spec) plus its normalization and clipping.

    Attributes:
        name: the variant's name (shown in reports; escaped there).
        reward: one of — a reward spec dict (the format of :func:`rewardlab.reward_from_dict`), a
            path to a TOML/YAML reward file, a ``"module:attr"`` reference to an ``rl.Reward`` (or
            a function returning one), or an ``rl.Reward`` object.
        normalize: ``None`` or ``{"type": "return_scaling", "gamma": …, "semantics": …}`` /
            ``{"type": "zscore"}``.
        clip: ``None`` or ``[low, high]``, applied after normalization.
        base_dir: directory that relative reward-file paths are resolved against.
    """

    name: str
    reward: Any
    normalize: dict[str, Any] | None = None
    clip: tuple[float, float] | None = None
    base_dir: str | None = None

    def build_reward(self) -> Reward:
        """Build the ``rl.Reward``."""
        from pathlib import Path

        from rewardlab.config import load_reward, resolve_ref, reward_from_dict

        spec = self.reward
        where = f"variant {self.name!r}"
        if isinstance(spec, Reward):
            return spec
        if isinstance(spec, dict):
            return reward_from_dict(spec, source=where, base_dir=self.base_dir)
        if isinstance(spec, str):
            if ":" in spec and not spec.endswith((".toml", ".yaml", ".yml")):
                obj = resolve_ref(spec, f"{where}: ", self.base_dir)
                obj = obj() if callable(obj) and not isinstance(obj, Reward) else obj
                if not isinstance(obj, Reward):
                    raise ConfigError(f"{where}: {spec!r} is not an rl.Reward (got {obj!r}).")
                return obj
            path = Path(spec)
            if not path.is_absolute() and self.base_dir is not None:
                path = Path(self.base_dir) / path
            return load_reward(path)
        raise ConfigError(
            f"{where}: reward must be an inline table, a reward file path, 'module:attr' or an "
            f"rl.Reward, got {spec!r}."
        )

    def build_normalizer(self) -> Any:
        """Build a fresh normalizer (one per run), or None."""
        if self.normalize is None:
            return None
        from rewardlab.normalize import ReturnScaling, RewardZScore

        opts = dict(self.normalize)
        kind = opts.pop("type", "return_scaling")
        where = f"variant {self.name!r}: normalize"
        try:
            if kind == "return_scaling":
                return ReturnScaling(**opts)
            if kind == "zscore":
                return RewardZScore(**opts)
        except TypeError as exc:
            raise ConfigError(f"{where}: {exc}") from exc
        raise ConfigError(f"{where}: unknown type {kind!r}; use 'return_scaling' or 'zscore'.")


@dataclass(frozen=True)
class RunTask:
    """Everything a trainer needs for one run (or, for batched trainers, one of a batch).

    Attributes:
        variant: the reward variant.
        seed: the run's seed; a run is a deterministic function of its task.
        env: the training env.
        env_variants: shifted envs evaluated at the end, by name.
        budget: training budget in env steps.
        schedule: the evaluation schedule.
        true_metric: the metric the reward does not see.
        gamma: the learner's discount.
        trainer: the trainer's name.
        hyperparams: the trainer's hyperparameters.
    """

    variant: VariantSpec
    seed: int
    env: EnvSpec
    env_variants: dict[str, EnvSpec]
    budget: int
    schedule: Any  # EvalSchedule
    true_metric: Any  # TrueMetric
    gamma: float
    trainer: str
    hyperparams: dict[str, Any] = field(default_factory=dict)
