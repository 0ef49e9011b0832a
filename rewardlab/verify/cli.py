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
from typing import Any

import numpy as np

from rewardlab.cli_utils import key_value_pairs, load_tabular_mdp, resolve_cli_ref
from rewardlab.errors import ConfigError
from rewardlab.jsonable import dumps

__all__ = ["register", "run"]

_PROG = "rewardlab verify"


def _load_mdp(args: argparse.Namespace) -> Any:
    return load_tabular_mdp(
        args.source,
        gamma=args.gamma,
        env_args=key_value_pairs(args.env_arg, "--env-arg", _PROG),
        prog=_PROG,
        slip=args.slip,
        rewards=key_value_pairs(args.reward, "--reward", _PROG) or None,
        step_reward=args.step_reward,
        terminal_cells=args.terminal_cells,
    )


def _resolve(spec: str, flag: str, mdp: Any) -> Any:
    """The potential or shaping named by ``flag``; a ``.npy`` array must fit the MDP's shape."""
    value = resolve_cli_ref(spec, flag, _PROG)
    if spec.endswith(".npy") and isinstance(value, np.ndarray):
        s, a = mdp.n_states, mdp.n_actions
        want = (s,) if flag == "--potential" else (s, a, s)
        if value.shape != want:
            what = "Φ, one value per state" if flag == "--potential" else "F(s, a, s')"
            raise ConfigError(
                f"{_PROG}: {flag}: {spec}: this MDP ({s} states, {a} actions) needs an array of "
                f"shape {want} ({what}), got {value.shape}; is it the array for another map?"
            )
        if value.dtype.kind == "b":
            value = value.astype(np.float64)
    return value


def run(args: argparse.Namespace) -> int:
    """Execute ``rewardlab verify``; returns 0 (invariant), 1 (not invariant)."""
    from rewardlab.verify.invariance import invariance

    if (args.potential is None) == (args.shaping is None):
        raise ConfigError("rewardlab verify: pass exactly one of --potential or --shaping.")
    mdp = _load_mdp(args)
    if args.potential is not None:
        phi = _resolve(args.potential, "--potential", mdp)
        report = invariance(mdp, potential=phi, tol=args.tol)
    else:
        report = invariance(mdp, shaping=_resolve(args.shaping, "--shaping", mdp), tol=args.tol)
    if args.json:
        print(dumps(report.to_dict(), indent=2))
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
