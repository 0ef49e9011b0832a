"""The trainer protocol, the registry, and the adapter for plain user functions.

A **trainer** is an object with

* ``name: str`` and ``batched: bool``;
* ``train(task: RunTask) -> RunResult`` — one run (one variant, one seed);
* if ``batched``, ``train_batch(tasks: list[RunTask]) -> list[RunResult]`` — runs that differ only
  in seed and/or variant, trained together (the vectorized tabular engine), results in order.

* optionally ``preflight(tasks: list[RunTask]) -> None``, raising
  :class:`~rewardlab.errors.ConfigError` for spec errors (unknown or ill-typed hyperparameters,
  unsupported spaces) before any run trains; ``train``/``train_batch`` must still be safe without
  it (the error then comes back as failed runs).

A run that raises is returned as ``RunResult(status="failed", error=<traceback>)``; trainers never
raise out of ``train``/``train_batch`` for a run's own failure.

``RunResult.extra`` keys that the study's detectors read, if a trainer fills them:

* ``"oscillation_signal"``
  (:data:`~rewardlab.study.trainers.evaluate.OSCILLATION_SIGNAL_KEY`) — one list per final
  evaluation episode on the training env, holding the action of each step: a float for a
  ``Discrete`` or one-dimensional ``Box`` action, a list of floats for a ``Box`` with several
  dimensions (:func:`~rewardlab.study.trainers.evaluate.action_signal`). Wrap the evaluation env
  in :class:`~rewardlab.study.trainers.evaluate.ActionRecorder` to collect it. The oscillation red
  flag needs it; ``"ppo"``, ``"sb3"`` and function trainers fill it;
* ``"greedy_rollout"`` (:data:`~rewardlab.study.types.LOOPS_ROLLOUT_KEY`) — the loops detector's
  episode of the final greedy policy (``"tabular_q"`` fills it).

Built-ins: ``"tabular_q"`` (:class:`~rewardlab.study.trainers.tabular.TabularQTrainer`),
``"ppo"`` (:class:`~rewardlab.study.trainers.ppo.PPOTrainer`, batched deep RL) and
``"sb3"`` (:class:`~rewardlab.study.trainers.sb3.SB3Trainer`). Anything else is
``"package.module:attr"`` naming a trainer object, a trainer class (instantiated without arguments)
or a plain **function** with the small protocol

``fn(env_factory, reward, seed, budget, evaluate, **hyperparams)``

* ``env_factory()`` returns a fresh training env wrapped by
  ``rl.wrap(env, reward, normalize=<the variant's normalizer>, clip=..., learner_gamma=gamma)``;
  training episodes that end in these envs are recorded in ``RunResult.train_episodes``
  (``step`` counts the steps of all of them together);
* ``reward`` is the variant's ``rl.Reward``; ``seed`` the run's seed; ``budget`` env steps;
* ``evaluate(policy, step)`` — ``policy`` maps an observation to an action — evaluates on the
  training env (:func:`~rewardlab.study.trainers.evaluate.evaluate_policy`), appends the point to
  the learning curve and returns it;
* the hyperparameters of the study's ``[trainer]`` table are passed as keyword arguments.

After ``fn`` returns, the final evaluations (training env and every env variant) use the last
policy given to ``evaluate``; a function that never calls it makes the run fail with that message.
Its return value is ignored.

Example:
    >>> import rewardlab as rl
    >>> from rewardlab.study import EnvSpec, EvalSchedule, RunTask, TrueMetric, VariantSpec
    >>> def always_right(env_factory, reward, seed, budget, evaluate):
    ...     env = env_factory()
    ...     env.reset(seed=seed)
    ...     for _ in range(budget):
    ...         _, _, terminated, truncated, _ = env.step(2)
    ...         if terminated or truncated:
    ...             env.reset()
    ...     evaluate(lambda obs: 2, budget)
    >>> task = RunTask(VariantSpec("env", {"terms": {"task": {"type": "env_reward"}}}), 0,
    ...                EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "4x4"}), {}, 50,
    ...                EvalSchedule(every=50, episodes=2), TrueMetric("env_reward"), 0.9, "fn")
    >>> result = FunctionTrainer(always_right).train(task)
    >>> result.status, result.final["train"].episodes, result.curve[0].true_metric
    ('finished', 2, 0.0)
"""

from __future__ import annotations

import inspect
import time
import traceback
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym

from rewardlab.errors import ConfigError
from rewardlab.study.types import TRAIN_ENV, EvalPoint, RunResult
from rewardlab.wrappers.gym_env import RewardEnv
from rewardlab.wrappers.info_keys import INFO_ENV, INFO_EPISODE_TERMS, INFO_RAW

__all__ = [
    "BUILTIN_TRAINERS",
    "FunctionTrainer",
    "Trainer",
    "failed_result",
    "get_trainer",
]

#: Registry names of the built-in trainers and where they live.
BUILTIN_TRAINERS = {
    "tabular_q": "rewardlab.study.trainers.tabular:TabularQTrainer",
    "sb3": "rewardlab.study.trainers.sb3:SB3Trainer",
    "ppo": "rewardlab.study.trainers.ppo:PPOTrainer",
}


@runtime_checkable
class Trainer(Protocol):
    """What the study runner calls (see the module docstring)."""

    name: str
    batched: bool

    def train(self, task: Any) -> RunResult:  # pragma: no cover - protocol
        """Train and evaluate one run."""
        ...


def failed_result(task: Any, start: float, error: str | None = None) -> RunResult:
    """The failed ``RunResult`` of ``task``, with the current exception's traceback by default."""
    return RunResult(
        variant=task.variant.name,
        seed=int(task.seed),
        status="failed",
        wall_time=time.perf_counter() - start,
        error=traceback.format_exc() if error is None else error,
    )


def get_trainer(name: str) -> Any:
    """The trainer called ``name``: a built-in (``"tabular_q"``, ``"ppo"``, ``"sb3"``) or
    ``"package.module:attr"``.

    Example:
        >>> get_trainer("tabular_q").name, get_trainer("tabular_q").batched
        ('tabular_q', True)
    """
    from rewardlab.config import resolve_ref

    if not isinstance(name, str) or not name:
        raise ConfigError(
            f"trainer: expected 'tabular_q', 'ppo', 'sb3' or 'package.module:attr', got {name!r}."
        )
    if name in BUILTIN_TRAINERS:
        return resolve_ref(BUILTIN_TRAINERS[name])()
    if ":" not in name:
        raise ConfigError(
            f"trainer: unknown trainer {name!r}; the built-ins are {sorted(BUILTIN_TRAINERS)}, and "
            "a user trainer is given as 'package.module:attr'."
        )
    obj = resolve_ref(name, "trainer: ")
    if inspect.isclass(obj):
        obj = obj()
    if callable(getattr(obj, "train", None)):
        for attr in ("name", "batched"):
            if not hasattr(obj, attr):
                raise ConfigError(
                    f"trainer {name!r}: a trainer object needs attributes 'name' and 'batched' "
                    f"(and train(task)); it has no {attr!r}."
                )
        if obj.batched and not callable(getattr(obj, "train_batch", None)):
            raise ConfigError(f"trainer {name!r}: batched=True but it has no train_batch(tasks).")
        return obj
    if callable(obj):
        return FunctionTrainer(obj, name=name)
    raise ConfigError(
        f"trainer {name!r} is {obj!r}: expected a trainer object (with train(task)), a trainer "
        "class, or a function fn(env_factory, reward, seed, budget, evaluate)."
    )


class _RecordingRewardEnv(RewardEnv):
    """``rl.wrap``'s ``RewardEnv`` that also logs each finished episode into a shared list."""

    def __init__(
        self,
        env: gym.Env,
        reward: Any,
        log: list[dict[str, Any]],
        counter: list[int],
        **kwargs: Any,
    ) -> None:
        super().__init__(env, reward, **kwargs)
        self._log, self._counter = log, counter
        self._proxy = self._env_ret = 0.0
        self._length = 0

    def reset(self, **kwargs: Any) -> Any:
        self._proxy = self._env_ret = 0.0
        self._length = 0
        return super().reset(**kwargs)

    def step(self, action: Any) -> Any:
        obs, r, terminated, truncated, info = super().step(action)
        self._counter[0] += 1
        self._proxy += info[INFO_RAW]
        self._env_ret += info[INFO_ENV]
        self._length += 1
        if terminated or truncated:
            self._log.append(
                {
                    "step": self._counter[0],
                    "proxy_return": self._proxy,
                    "env_return": self._env_ret,
                    "length": self._length,
                    "term_returns": dict(info[INFO_EPISODE_TERMS]),
                }
            )
            self._proxy = self._env_ret = 0.0
            self._length = 0
        return obs, r, terminated, truncated, info


class FunctionTrainer:
    """Adapt a plain function ``fn(env_factory, reward, seed, budget, evaluate)`` (module doc)."""

    batched = False

    def __init__(self, fn: Callable[..., Any], name: str | None = None) -> None:
        if not callable(fn):
            raise ConfigError(f"FunctionTrainer: expected a function, got {fn!r}.")
        self.fn = fn
        self.name = name or getattr(fn, "__qualname__", "function")

    def preflight(self, tasks: list[Any]) -> None:
        """Refuse ``[trainer]`` keys that ``fn``'s signature does not take (before any work)."""
        try:
            sig = inspect.signature(self.fn)
        except (TypeError, ValueError):
            return  # a builtin or C function: nothing to check against
        for hp in {repr(sorted(t.hyperparams.items())): t.hyperparams for t in tasks}.values():
            try:
                sig.bind(None, None, 0, 1, None, **hp)
            except TypeError as exc:
                raise ConfigError(
                    f"trainer {self.name!r}: its function {self.name}{sig} cannot take the "
                    f"[trainer] keys {sorted(hp)}: {exc}. Remove them or add them to the "
                    "function's parameters."
                ) from None

    def train(self, task: Any) -> RunResult:
        """Run ``fn`` for one task; failures come back as a failed ``RunResult``."""
        start = time.perf_counter()
        try:
            return self._train(task, start)
        except Exception:
            return failed_result(task, start)

    def _train(self, task: Any, start: float) -> RunResult:
        from rewardlab.checks import check_bounds
        from rewardlab.study.trainers.evaluate import (
            OSCILLATION_SIGNAL_KEY,
            ActionRecorder,
            evaluate_policy,
        )

        variant = task.variant
        reward = variant.build_reward()
        clip = None if variant.clip is None else check_bounds(tuple(variant.clip), "clip")
        log: list[dict[str, Any]] = []
        counter = [0]

        def env_factory() -> gym.Env:
            return _RecordingRewardEnv(
                task.env.make(),
                reward,
                log,
                counter,
                normalize=variant.build_normalizer(),
                clip=clip,
                learner_gamma=task.gamma,
                lint=False,
            )

        curve: list[EvalPoint] = []
        last: list[Callable[[Any], Any]] = []
        eval_env = task.env.make()

        def evaluate(policy: Callable[[Any], Any], step: int) -> EvalPoint:
            if not callable(policy):
                raise ConfigError(
                    f"trainer {self.name!r}: evaluate(policy, step) needs a callable policy "
                    f"obs -> action, got {policy!r}."
                )
            point = evaluate_policy(
                task.env,
                reward,
                policy,
                task.schedule.episodes,
                task.seed,
                task.true_metric,
                int(step),
                task.gamma,
                env=eval_env,
            )
            curve.append(point)
            last[:] = [policy]
            return point

        try:
            self.fn(env_factory, reward, task.seed, task.budget, evaluate, **task.hyperparams)
            if not last:
                raise ConfigError(
                    f"trainer {self.name!r} returned without calling evaluate(policy, step); call "
                    "it at least once (the final evaluations use the last policy passed to it)."
                )
            recorder = ActionRecorder(eval_env)  # the final episodes' actions (oscillation)
            final = {TRAIN_ENV: self._final(task, reward, last[0], task.env, recorder)}
        finally:
            eval_env.close()
        for env_name, spec in task.env_variants.items():
            final[env_name] = self._final(task, reward, last[0], spec, None)
        return RunResult(
            variant=variant.name,
            seed=int(task.seed),
            status="finished",
            curve=curve,
            final=final,
            train_episodes=log,
            wall_time=time.perf_counter() - start,
            extra={
                "trainer": self.name,
                "hyperparams": dict(task.hyperparams),
                OSCILLATION_SIGNAL_KEY: recorder.episodes,
            },
        )

    @staticmethod
    def _final(task: Any, reward: Any, policy: Any, spec: Any, env: Any) -> EvalPoint:
        from rewardlab.study.trainers.evaluate import evaluate_policy

        return evaluate_policy(
            spec,
            reward,
            policy,
            task.schedule.episodes,
            task.seed,
            task.true_metric,
            int(task.budget),
            task.gamma,
            env=env,
        )
