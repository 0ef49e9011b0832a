"""Preflight checks of the ``"sb3"`` trainer's ``[trainer]`` table (before any work).

:func:`check_sb3_hyperparams` refuses, with a :class:`~rewardlab.errors.ConfigError` naming the
key, the value and the fix:

* ``algo`` not one of ``PPO``, ``DQN``, ``SAC``, ``A2C``;
* a key the algorithm's constructor does not take — checked against the parameters of
  ``inspect.signature(<SB3 algorithm>.__init__)`` of the installed Stable-Baselines3, with the
  closest name suggested (``learnin_rate`` → ``learning_rate``);
* keys rewardlab sets itself (``env``, ``seed``; ``gamma`` other than the study's);
* ill-typed or out-of-range values of the common hyperparameters (:data:`RULES`): e.g.
  ``learning_rate = "fast"``, ``-1`` or NaN, ``batch_size = 0``, ``exploration_fraction = 2``;
* an action space the algorithm cannot act in (DQN: ``Discrete`` only; SAC: ``Box`` only).
"""

from __future__ import annotations

import difflib
import inspect
import math
from collections.abc import Callable
from typing import Any

from rewardlab.errors import ConfigError, require_extra

__all__ = ["ALGORITHMS", "RULES", "check_sb3_hyperparams"]

#: The algorithms trainer ``"sb3"`` accepts (``trainer.algo``).
ALGORITHMS = ("PPO", "DQN", "SAC", "A2C")


def _number(lo: float | None, hi: float | None, *, lo_open: bool, hi_open: bool = False) -> Any:
    def check(v: Any) -> str | None:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return "a finite number"
        if lo is not None and (v <= lo if lo_open else v < lo):
            return f"{'>' if lo_open else '>='} {lo:g}"
        if hi is not None and (v >= hi if hi_open else v > hi):
            return f"{'<' if hi_open else '<='} {hi:g}"
        return None

    return check


def _int(lo: int) -> Any:
    def check(v: Any) -> str | None:
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            return f"an int >= {lo}"
        return None

    return check


def _train_freq(v: Any) -> str | None:
    if isinstance(v, int) and not isinstance(v, bool) and v >= 1:
        return None
    if (
        isinstance(v, (list, tuple))
        and len(v) == 2
        and isinstance(v[0], int)
        and not isinstance(v[0], bool)
        and v[0] >= 1
        and v[1] in ("step", "episode")
    ):
        return None
    return 'an int >= 1 or [n, "step" | "episode"]'


def _gradient_steps(v: Any) -> str | None:
    if isinstance(v, int) and not isinstance(v, bool) and (v >= 1 or v == -1):
        return None
    return "an int >= 1, or -1 (as many as env steps)"


def _ent_coef(v: Any) -> str | None:
    if isinstance(v, str) and (v == "auto" or v.startswith("auto_")):
        return None
    return _number(0.0, None, lo_open=False)(v)


def _table(v: Any) -> str | None:
    return None if isinstance(v, dict) else "a table (e.g. { net_arch = [64, 64] })"


def _string(v: Any) -> str | None:
    return None if isinstance(v, str) and v else "a non-empty string"


#: Checks of the common constructor arguments: key -> check(value) -> None or what it must be.
RULES: dict[str, Callable[[Any], str | None]] = {
    "learning_rate": _number(0.0, None, lo_open=True),
    "n_steps": _int(1),
    "batch_size": _int(1),
    "n_epochs": _int(1),
    "gae_lambda": _number(0.0, 1.0, lo_open=False),
    "clip_range": _number(0.0, None, lo_open=True),
    "ent_coef": _ent_coef,
    "vf_coef": _number(0.0, None, lo_open=False),
    "max_grad_norm": _number(0.0, None, lo_open=True),
    "buffer_size": _int(1),
    "learning_starts": _int(0),
    "tau": _number(0.0, 1.0, lo_open=True),
    "train_freq": _train_freq,
    "gradient_steps": _gradient_steps,
    "target_update_interval": _int(1),
    "exploration_fraction": _number(0.0, 1.0, lo_open=False),
    "exploration_initial_eps": _number(0.0, 1.0, lo_open=False),
    "exploration_final_eps": _number(0.0, 1.0, lo_open=False),
    "policy_kwargs": _table,
    "verbose": _int(0),
    "device": _string,
    "policy": _string,
    "n_envs": _int(1),
}

_OWN = {"algo", "policy", "n_envs"}  # read by rewardlab's trainer, not the constructor


def check_sb3_hyperparams(
    hyperparams: dict[str, Any], gamma: float, action_space: Any = None
) -> None:
    """Check one ``[trainer]`` table of trainer ``"sb3"`` (see the module docstring)."""
    sb3 = require_extra("stable_baselines3", "sb3", "trainer 'sb3'")
    hp = dict(hyperparams)
    algo = hp.get("algo", "PPO")
    if not isinstance(algo, str) or algo.upper() not in ALGORITHMS:
        raise ConfigError(
            f"trainer 'sb3': trainer.algo must be one of {list(ALGORITHMS)}, got {algo!r}."
        )
    algo = algo.upper()
    if "gamma" in hp and hp["gamma"] != gamma:
        raise ConfigError(
            f"trainer 'sb3': trainer.gamma = {hp['gamma']!r} differs from the study's gamma = "
            f"{gamma!r}; the learner's discount is the study's gamma (shaping and the linter "
            "rely on it). Remove trainer.gamma."
        )
    for key in ("env", "seed"):
        if key in hp:
            raise ConfigError(f"trainer 'sb3': trainer.{key} is set by rewardlab; remove it.")
    params = [
        p
        for p in inspect.signature(getattr(sb3, algo).__init__).parameters
        if p not in ("self", "policy", "env", "seed", "_init_setup_model")
    ]
    accepted = sorted(set(params) | _OWN)
    for key in sorted(hp):
        if key in accepted:
            continue
        close = difflib.get_close_matches(str(key), accepted, n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ConfigError(
            f"trainer 'sb3': trainer.{key} is not an argument of stable_baselines3.{algo} "
            f"(version {getattr(sb3, '__version__', '?')}).{hint} It accepts {accepted}."
        )
    for key, value in hp.items():
        rule = RULES.get(key)
        need = None if rule is None else rule(value)
        if need is not None:
            raise ConfigError(f"trainer 'sb3': trainer.{key} must be {need}, got {value!r}.")
    if action_space is not None:
        import gymnasium as gym

        if algo == "DQN" and not isinstance(action_space, gym.spaces.Discrete):
            raise ConfigError(
                f"trainer 'sb3': DQN needs a Discrete action space, the env has {action_space}; "
                "use PPO, SAC or A2C."
            )
        if algo == "SAC" and not isinstance(action_space, gym.spaces.Box):
            raise ConfigError(
                f"trainer 'sb3': SAC needs a Box (continuous) action space, the env has "
                f"{action_space}; use PPO, DQN or A2C."
            )
