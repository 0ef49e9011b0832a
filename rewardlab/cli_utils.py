"""Argument helpers shared by the sub-commands (``KEY=VALUE`` pairs, references, tabular envs)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from rewardlab.errors import ConfigError, EnvInterfaceError
from rewardlab.files import load_npy

__all__ = [
    "json_object_arg",
    "key_value_pairs",
    "load_reward_arg",
    "load_tabular_mdp",
    "parse_value",
    "resolve_cli_ref",
]


def parse_value(text: str) -> Any:
    """``true``/``false``/``none`` and JSON literals become Python values; anything else a str.

    Example:
        >>> parse_value("8"), parse_value("false"), parse_value("8x8"), parse_value("[1, 2]")
        (8, False, '8x8', [1, 2])
    """
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    try:
        return json.loads(text)
    except ValueError:
        return text


def key_value_pairs(items: list[str] | None, flag: str, prog: str) -> dict[str, Any]:
    """Parse repeated ``KEY=VALUE`` arguments of ``flag``."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"{prog}: {flag} expects KEY=VALUE, got {item!r}.")
        key, value = item.split("=", 1)
        out[key.strip()] = parse_value(value.strip())
    return out


def json_object_arg(text: str | None, flag: str) -> dict[str, Any]:
    """A JSON-object argument such as ``--env-kwargs '{"map_name": "8x8"}'`` (``{}`` if absent).

    Example:
        >>> json_object_arg('{"map_name": "8x8"}', "--env-kwargs")
        {'map_name': '8x8'}
    """
    if text is None:
        return {}
    example = """Example: --env-kwargs '{"map_name": "8x8"}'"""
    try:
        value = json.loads(text)
    except ValueError as exc:
        raise ConfigError(f"{flag} must be a JSON object, got {text!r} ({exc}). {example}") from exc
    if not isinstance(value, dict):
        raise ConfigError(f"{flag} must be a JSON object, got {text!r}. {example}")
    return value


def load_reward_arg(spec: str, flag: str = "--reward") -> Any:
    """A reward argument: a ``.toml``/``.yaml`` reward file (:func:`rewardlab.load_reward`), or
    ``module:attr`` (imported from the current directory first) naming an ``rl.Reward`` or a
    mapping of term names to terms."""
    from collections.abc import Mapping

    from rewardlab.config import load_reward, resolve_ref
    from rewardlab.reward import Reward

    if Path(spec).is_file() or ":" not in spec or spec.lower().endswith((".toml", ".yaml", ".yml")):
        return load_reward(spec)
    obj = resolve_ref(spec, f"{flag}: ", base_dir=os.getcwd())
    if isinstance(obj, Reward):
        return obj
    if isinstance(obj, Mapping):
        return Reward(dict(obj))
    raise ConfigError(
        f"{flag} {spec!r} names a {type(obj).__name__}, not an rl.Reward. Point it at a Reward "
        "(e.g. 'my_rewards:reward' with reward = rl.Reward({...})) or at a .toml/.yaml reward file."
    )


def resolve_cli_ref(spec: str, flag: str, prog: str) -> Any:
    """Load a ``.npy`` file (:func:`rewardlab.files.load_npy`: never unpickled, checked) or import
    ``module:attr`` (searched in the current directory first)."""
    from rewardlab.config import resolve_ref

    if spec.endswith(".npy"):
        return load_npy(spec, f"{prog}: {flag}")
    if ":" not in spec:
        raise ConfigError(
            f"{prog}: {flag} must be 'module:attr' or a .npy file, got {spec!r}. "
            "Example: my_shaping:phi"
        )
    return resolve_ref(spec, f"{prog}: {flag} ", base_dir=os.getcwd())


def load_tabular_mdp(
    source: str,
    *,
    gamma: float,
    env_args: dict[str, Any],
    prog: str,
    **grid: Any,
) -> Any:
    """A :class:`~rewardlab.mdp.TabularMDP` from an ASCII map file or a Gymnasium toy-text id.

    ``grid`` holds :func:`rewardlab.mdp.gridworld`'s options for map files (``slip``, ...).
    """
    from rewardlab import mdp as mdp_mod

    path = Path(source)
    if path.is_file():
        return mdp_mod.load_gridworld(path, gamma=gamma, **grid)
    import gymnasium

    try:
        env = gymnasium.make(source, **env_args)
    except gymnasium.error.Error as exc:
        raise EnvInterfaceError(
            f"{prog}: {source!r} is neither a file nor a Gymnasium env id ({exc}). Pass a "
            "toy-text env id such as FrozenLake-v1 or the path of an ASCII map."
        ) from exc
    except TypeError as exc:
        raise ConfigError(f"{prog}: bad --env-arg for {source!r}: {exc}") from exc
    return mdp_mod.from_gymnasium(env, gamma=gamma)
