"""What every fuzz case asserts: a valid result or a one-line rewardlab error, within a time limit.

``outcome(fn, ...)`` runs ``fn`` under :func:`time_limit` and returns ``(result, None)`` or
``(None, error)`` for a :class:`~rewardlab.errors.RewardlabError` (whose message it checks); any
other exception propagates and fails the test. ``run_cli(argv)`` runs ``rewardlab.cli.main``
in-process the same way and returns ``(exit code, stdout, stderr)``.
"""

from __future__ import annotations

import contextlib
import io
import signal
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from rewardlab.cli import main
from rewardlab.errors import RewardlabError

CASE_SECONDS = 10.0


class Hang(BaseException):
    """A fuzz case that did not answer within its time limit (a BaseException: never caught)."""


@contextlib.contextmanager
def time_limit(seconds: float = CASE_SECONDS) -> Iterator[None]:
    """Raise :class:`Hang` in the main thread if the block runs longer than ``seconds``."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "SIGALRM"):
        yield
        return

    def on_alarm(signum: int, frame: Any) -> None:
        raise Hang(f"no answer within {seconds} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def check_message(exc: BaseException) -> str:
    """A rewardlab error message: non-empty, one line, no traceback."""
    msg = str(exc)
    assert msg.strip(), f"{type(exc).__name__} with an empty message"
    assert "\n" not in msg, f"multi-line message: {msg!r}"
    assert "Traceback" not in msg, msg
    return msg


def outcome(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, RewardlabError | None]:
    """``(result, None)`` or ``(None, error)``; any non-rewardlab exception propagates."""
    with time_limit():
        try:
            return fn(*args, **kwargs), None
        except RewardlabError as exc:
            check_message(exc)
            return None, exc


def run_cli(argv: Sequence[str]) -> tuple[int, str, str]:
    """Run ``rewardlab ARGV`` in-process; on exit code 2 check its one-line error message."""
    out, err = io.StringIO(), io.StringIO()
    with time_limit(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(argv))
        except SystemExit as exc:  # argparse usage errors
            code = exc.code if isinstance(exc.code, int) else 2
    stderr = err.getvalue()
    assert "Traceback" not in stderr, stderr
    if code == 2:
        lines = [ln for ln in stderr.splitlines() if "error:" in ln]
        assert len(lines) == 1, f"expected one error line, got {stderr!r}"
        assert stderr.rstrip().endswith(lines[0].rstrip()), stderr
    return code, out.getvalue(), stderr
