"""``rewardlab verify``: prove or refute that a shaping keeps the optimal policy of a tabular MDP.

Usage::

    rewardlab verify FrozenLake-v1 --env-arg map_name=8x8 --gamma 0.99 --potential mymod:phi
    rewardlab verify maze.txt --slip 0.1 --reward G=1 --reward H=-1 --shaping mymod:bonus --json

``SOURCE`` is a Gymnasium toy-text env id (made with ``gymnasium.make(SOURCE, **env_args)``) or
the path of a text file holding an ASCII grid map (see :func:`rewardlab.mdp.gridworld`).
``--potential`` / ``--shaping`` take ``"module:attr"`` (the current directory is importable) or a
``.npy`` file: a potential is an ``(S,)`` array or a callable ``Φ(states) -> (S,)``; a shaping is
an ``(S, A, S)`` array or a vectorized callable ``F(s, a, s')``. Exit code 0 if invariant, 1 if
not, 2 on bad input.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from rewardlab.errors import ConfigError, EnvInterfaceError

__all__ = ["register", "run"]


def _parse_value(text: str) -> Any:
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    try:
        return json.loads(text)
    except ValueError:
        return text


def _pairs(items: list[str] | None, flag: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError(f"rewardlab verify: {flag} expects KEY=VALUE, got {item!r}.")
        key, value = item.split("=", 1)
        out[key.strip()] = _parse_value(value.strip())
    return out


def _resolve(spec: str, flag: str) -> Any:
    """Load ``module:attr`` or a ``.npy`` file."""
    path = Path(spec)
    if spec.endswith(".npy"):
        if not path.is_file():
            raise ConfigError(f"rewardlab verify: {flag} file {spec!r} does not exist.")
        return np.load(path, allow_pickle=False)
    if ":" not in spec:
        raise ConfigError(
            f"rewardlab verify: {flag} must be 'module:attr' or a .npy file, got {spec!r}. "
            "Example: --potential my_shaping:phi"
        )
    module_name, attr = spec.split(":", 1)
    cwd = os.getcwd()
    if cwd not in sys.path:
        sys.path.insert(0, cwd)
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(
            f"rewardlab verify: cannot import module {module_name!r} from {flag} {spec!r}: {exc}. "
            "Run from the directory that holds it or put it on PYTHONPATH."
        ) from exc
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ConfigError(
                f"rewardlab verify: module {module_name!r} has no attribute {attr!r} ({flag} "
                f"{spec!r})."
            )
        obj = getattr(obj, part)
    return obj


def _load_mdp(args: argparse.Namespace) -> Any:
    from rewardlab import mdp as mdp_mod

    source = args.source
    path = Path(source)
    if path.is_file():
        text = path.read_text()
        rewards = _pairs(args.reward, "--reward") or None
        return mdp_mod.gridworld(
            text,
            gamma=args.gamma,
            slip=args.slip,
            rewards=rewards,
            step_reward=args.step_reward,
            terminal_cells=args.terminal_cells,
        )
    import gymnasium

    try:
        env = gymnasium.make(source, **_pairs(args.env_arg, "--env-arg"))
    except gymnasium.error.Error as exc:
        raise EnvInterfaceError(
            f"rewardlab verify: {source!r} is neither a file nor a Gymnasium env id ({exc}). "
            "Pass a toy-text env id such as FrozenLake-v1 or the path of an ASCII map."
        ) from exc
    except TypeError as exc:
        raise ConfigError(f"rewardlab verify: bad --env-arg for {source!r}: {exc}") from exc
    return mdp_mod.from_gymnasium(env, gamma=args.gamma)


def run(args: argparse.Namespace) -> int:
    """Execute ``rewardlab verify``; returns 0 (invariant), 1 (not invariant)."""
    from rewardlab.verify.invariance import invariance

    if (args.potential is None) == (args.shaping is None):
        raise ConfigError("rewardlab verify: pass exactly one of --potential or --shaping.")
    mdp = _load_mdp(args)
    if args.potential is not None:
        report = invariance(mdp, potential=_resolve(args.potential, "--potential"), tol=args.tol)
    else:
        report = invariance(mdp, shaping=_resolve(args.shaping, "--shaping"), tol=args.tol)
    if args.json:
        print(json.dumps(report.to_dict(), indent=2))
    else:
        print(f"rewardlab verify: {args.source} ({mdp.n_states} states, {mdp.n_actions} actions)")
        print(report.summary())
    return 0 if report.invariant else 1


def register(subparsers: Any) -> None:
    """Add the ``verify`` sub-command."""
    p = subparsers.add_parser(
        "verify",
        help="prove or refute that a shaping keeps the optimal policy (tabular, exact)",
        description=(
            "Prove or refute that a reward shaping keeps the optimal policies of a tabular MDP: "
            "a Gymnasium toy-text env id or an ASCII grid map file. Exit code 0 if invariant, "
            "1 if not, 2 on bad input."
        ),
    )
    p.add_argument("source", help="Gymnasium env id (e.g. FrozenLake-v1) or a grid map file")
    p.add_argument("--gamma", type=float, default=0.99, help="the learner's discount (0.99)")
    group = p.add_mutually_exclusive_group(required=True)
    group.add_argument("--potential", help="'module:attr' or .npy: Φ as (S,) or Φ(states)")
    group.add_argument("--shaping", help="'module:attr' or .npy: F as (S, A, S) or F(s, a, s')")
    p.add_argument(
        "--env-arg",
        action="append",
        metavar="KEY=VALUE",
        help="keyword for gymnasium.make, repeatable (e.g. map_name=8x8, is_slippery=false)",
    )
    p.add_argument("--slip", type=float, default=0.0, help="grid map: slip probability")
    p.add_argument(
        "--reward",
        action="append",
        metavar="CELL=VALUE",
        help="grid map: reward for entering a cell letter, repeatable (default G=1)",
    )
    p.add_argument("--step-reward", type=float, default=0.0, help="grid map: reward per step")
    p.add_argument("--terminal-cells", default="GH", help="grid map: terminal letters (GH)")
    p.add_argument("--tol", type=float, default=1e-6, help="tolerance on Q-value ties (1e-6)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)
