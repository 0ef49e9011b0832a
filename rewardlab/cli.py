"""The ``rewardlab`` command line.

Each sub-command lives in the module of the capability it serves and registers itself through a
``register(subparsers)`` function; this file only lists those modules. Exit codes: 0 success,
1 a negative verdict (e.g. ``verify`` found the shaping is not invariant), 2 bad input.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from rewardlab.errors import RewardlabError

# Modules that define ``register(subparsers: argparse._SubParsersAction) -> None``.
# Each registered parser sets ``func=callable(args) -> int`` via ``set_defaults``.
COMMAND_MODULES: tuple[str, ...] = (
    # one module per line
    "rewardlab.verify.cli",
    "rewardlab.diagnose.cli",
    "rewardlab.irl.cli",
    "rewardlab.study.cli",
    "rewardlab.video.cli",
)


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every registered sub-command."""
    from rewardlab import __version__

    parser = argparse.ArgumentParser(
        prog="rewardlab",
        description=(
            "rewardlab: design, shape, normalize, verify and validate reward functions for "
            "reinforcement learning. Run 'rewardlab COMMAND --help' for the options of a command."
        ),
    )
    parser.add_argument("--version", action="version", version=f"rewardlab {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``rewardlab`` script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except RewardlabError as exc:
        print(error_line(args.command, exc), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


def error_line(command: str, exc: BaseException) -> str:
    """The one line a failed sub-command prints: ``rewardlab COMMAND: error: MESSAGE``.

    Messages raised inside a sub-command often start with ``rewardlab COMMAND:`` themselves (so that
    they read well when raised from Python too); that prefix is dropped here so the line carries it
    once, in the same shape as argparse's own usage errors.

    Example:
        >>> error_line("verify", ValueError("rewardlab verify: --potential x.npy is missing."))
        'rewardlab verify: error: --potential x.npy is missing.'
    """
    prefix = f"rewardlab {command}:"
    message = str(exc).strip()
    while message.startswith(prefix):
        message = message[len(prefix) :].lstrip()
    if message.startswith("error:"):
        message = message[len("error:") :].lstrip()
    return f"{prefix} error: {message}"


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
