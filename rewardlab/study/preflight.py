"""Preflight of a study: every check that can fail, done once, before any work.

:func:`preflight_study` runs before a study touches the disk or trains anything
(:func:`rewardlab.study.runner.run_study` calls it first):

1. the study's size is within the stated limits (:data:`rewardlab.study.spec.LIMITS`);
2. every variant's reward (and normalizer) is built;
3. the training env and each env variant are built and reset once (an unknown id, bad kwargs such
   as FrozenLake ``map_name = "99x99"``, a factory that raises — each a :class:`ConfigError`
   naming the key path);
4. the true metric is resolved (:func:`resolve_true_metric`): a ``success`` metric gets a real
   success signal or the study is refused;
5. the trainer's ``preflight(tasks)`` (when it has one) checks its hyperparameters against what it
   accepts, e.g. ``tabular_q`` refuses ``epsilon_start = 5`` and a non-tabular env, ``sb3``
   refuses ``algo = "NOPE"`` and constructor keys its algorithm does not take.

A spec error is an error (exit code 2 from ``rewardlab validate``), never a failed run.

The success rule. Success is never inferred from termination (on FrozenLake an agent that falls
into the first hole *terminates*). A ``success`` true metric is decided by one real signal:

* ``info_key`` — an ``info`` key the env really sets: it must appear in the ``info`` of the first
  :data:`PROBE_EPISODES` uniform-random episodes (reset seeds ``0, 1, …``; at most
  :data:`PROBE_MAX_STEPS` steps each), else the study is refused with the keys that do appear;
* ``fn`` — a predicate ``"module:attr"`` of the
  :class:`~rewardlab.study.types.EpisodeRecord`, where the user states what success means;
* ``threshold`` — episode env return ``>= threshold``.

``kind = "success"`` with none of them resolves to ``info_key = "is_success"`` when the probe
episodes report it, else to ``threshold = <the env's registered reward_threshold>`` (Gymnasium's
``EnvSpec.reward_threshold``, e.g. 0.7 for FrozenLake-v1), else the study is refused with a
message naming the ``[true_metric]`` table to write.
"""

from __future__ import annotations

from typing import Any

from rewardlab.errors import ConfigError, RewardlabError

__all__ = [
    "PROBE_EPISODES",
    "PROBE_MAX_STEPS",
    "build_env",
    "preflight_study",
    "preflight_trainer",
    "probe_info_keys",
    "resolve_true_metric",
]

#: Uniform-random episodes whose ``info`` keys decide whether a success key is really reported.
PROBE_EPISODES = 5
#: Steps per probe episode at most (an env without a time limit is cut there).
PROBE_MAX_STEPS = 1_000


def build_env(spec: Any, where: str) -> Any:
    """``spec.make()`` then one ``reset(seed=0)``; a failure is a :class:`ConfigError` at ``where``.

    Example:
        >>> from rewardlab.study import EnvSpec
        >>> spec = EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "99x99"})
        >>> try:
        ...     build_env(spec, "s.toml: env")
        ... except ConfigError as exc:
        ...     print(str(exc)[:75])
        s.toml: env: cannot build FrozenLake-v1(map_name='99x99'): KeyError: '99x99
    """
    try:
        env = spec.make()
    except Exception as exc:  # gym.error.Error, TypeError (kwargs), KeyError, a factory's own
        raise ConfigError(
            f"{where}: cannot build {spec.label}: {_one_line(exc)}. Fix the env's id or kwargs."
        ) from exc
    try:
        env.reset(seed=0)
    except Exception as exc:
        env.close()
        raise ConfigError(
            f"{where}: {spec.label} fails on reset(seed=0): {_one_line(exc)}."
        ) from exc
    return env


def probe_info_keys(env: Any, episodes: int = PROBE_EPISODES) -> set[str]:
    """Every ``info`` key (of reset and step) seen in ``episodes`` uniform-random episodes.

    Episode ``i`` resets with ``seed=i`` and samples actions from ``action_space`` seeded with
    ``i``; it stops at termination, truncation or :data:`PROBE_MAX_STEPS` steps.

    Example:
        >>> import gymnasium as gym
        >>> sorted(probe_info_keys(gym.make("FrozenLake-v1"), episodes=2))
        ['prob']
    """
    keys: set[str] = set()
    for i in range(int(episodes)):
        _, info = env.reset(seed=i)
        keys.update(str(k) for k in info)
        env.action_space.seed(i)
        for _ in range(PROBE_MAX_STEPS):
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            keys.update(str(k) for k in info)
            if terminated or truncated:
                break
    return keys


_WRITE = (
    'write one of: [true_metric] kind = "env_reward" (the unshaped env return; add rate = true '
    'if it is a 0/1 success indicator); [true_metric] kind = "success", threshold = X (success = '
    'episode env return >= X); [true_metric] kind = "success", fn = "module:predicate" '
    "(predicate(episode) -> bool, with episode a rewardlab.study.EpisodeRecord); or "
    '[true_metric] kind = "success", info_key = "KEY" for an info key the env sets'
)


def resolve_true_metric(metric: Any, spec: Any, env: Any, where: str = "true_metric") -> Any:
    """The :class:`~rewardlab.study.TrueMetric` with its success signal checked or chosen.

    See the module docstring for the rule. ``env`` is a built env of ``spec`` (probed when the
    metric needs an ``info`` key); ``where`` prefixes errors.
    """
    from dataclasses import replace

    if metric.kind != "success" or metric.fn is not None or metric.threshold is not None:
        return metric
    label = spec.label
    try:
        keys = probe_info_keys(env)
    except Exception as exc:
        raise ConfigError(
            f"{where}: probing {label} for its info keys failed: {_one_line(exc)}."
        ) from exc
    if metric.info_key is not None:
        if metric.info_key in keys:
            return metric
        raise ConfigError(
            f"{where}: info_key = {metric.info_key!r} never appears in the info of "
            f"{PROBE_EPISODES} random episodes of {label}; the keys that do appear are "
            f"{sorted(keys)}. Success is never inferred from termination: {_WRITE}."
        )
    if "is_success" in keys:
        return replace(metric, info_key="is_success")
    threshold = _registered_threshold(spec, env)
    if threshold is not None:
        return replace(metric, threshold=float(threshold))
    raise ConfigError(
        f"{where}: 'success' needs a real success signal and {label} gives none: its info has "
        f"no 'is_success' (it has {sorted(keys)}) and it is registered without a "
        f"reward_threshold. Success is never inferred from termination; {_WRITE}."
    )


def _registered_threshold(spec: Any, env: Any) -> float | None:
    import math

    gym_spec = getattr(env, "spec", None)
    if spec.id is None or gym_spec is None:
        return None
    t = getattr(gym_spec, "reward_threshold", None)
    if isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t):
        return float(t)
    return None


def preflight_study(study: Any) -> None:
    """Check ``study`` before any work (steps 1–4 of the module docstring).

    Raises :class:`ConfigError`. Resolves ``study.true_metric`` in place (the spec hash then
    covers the success signal chosen).
    """
    src = study.source
    for v in study.variants:
        try:
            v.build_reward()
            v.build_normalizer()
        except RewardlabError as exc:
            raise ConfigError(f"{src}: variants.{v.name}: {exc}") from exc
    env = build_env(study.env, f"{src}: env")
    try:
        study.true_metric = resolve_true_metric(
            study.true_metric, study.env, env, f"{src}: true_metric"
        )
    finally:
        env.close()
    for name, spec in study.env_variants.items():
        build_env(spec, f"{src}: env_variants.{name}").close()
    from rewardlab.study.reference import check_reference

    check_reference(study)  # the [reference] table: importable policy, loadable demonstrations


def preflight_trainer(trainer: Any, tasks: list[Any], source: str) -> None:
    """The trainer's ``preflight(tasks)`` (step 5), when it has one; errors get ``source``.

    The interface: a trainer may define ``preflight(self, tasks: list[RunTask]) -> None`` that
    raises :class:`ConfigError` (naming the ``[trainer]`` key, the value and the fix) for
    hyperparameters or envs it cannot train with.
    """
    check = getattr(trainer, "preflight", None)
    if not callable(check) or not tasks:
        return
    try:
        check(list(tasks))
    except RewardlabError as exc:
        raise ConfigError(f"{source}: {exc}") from exc


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
