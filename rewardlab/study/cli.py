"""``rewardlab demo``, ``rewardlab validate`` and ``rewardlab report``.

Exit codes of ``validate`` and ``demo``: :data:`EXIT_OK` (0) every run finished;
:data:`EXIT_FAILED_RUNS` (3) the study completed but some runs failed — the last line says how
many and the first error's message; 2 a spec or usage error, an unusable ``--out`` or store, a
full disk (one line naming it, no traceback; nothing was trained); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["EXIT_FAILED_RUNS", "EXIT_OK", "register"]

EXIT_OK = 0
EXIT_FAILED_RUNS = 3


def _common(p: argparse.ArgumentParser, default_out: str) -> None:
    p.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="where runs execute: local worker processes (default) or a Ray cluster",
    )
    p.add_argument(
        "--workers", type=int, default=None, help="parallel workers (default: CPU count)"
    )
    p.add_argument(
        "--out",
        default=default_out,
        help=f"study directory: store, summary.json, report.html (default: {default_out})",
    )
    p.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster address (default: $RAY_ADDRESS, else a local instance)",
    )
    p.add_argument(
        "--force-new",
        action="store_true",
        help="delete results of a different study found in --out instead of refusing",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _no_video(p)
    p.add_argument("--json", action="store_true", help="print the summary as JSON on stdout")


def _no_video(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--no-video",
        action="store_true",
        help="no animations of the agent in the report (default: the first and median seed of "
        "each variant, when the env renders rgb_array or ansi)",
    )


def register(subparsers: Any) -> None:
    """Add the study sub-commands."""
    demo = subparsers.add_parser(
        "demo",
        help="run the built-in validation study (four rewards on slippery FrozenLake 8x8)",
        description=(
            "Train 16 seeds of tabular Q-learning on slippery FrozenLake 8x8 with four candidate "
            "rewards — sparse (baseline), distance potential-based shaping, a naive progress "
            "bonus, and shaping followed by clipping — check each exactly with `verify`, and "
            "write report.html and summary.json."
        ),
    )
    _common(demo, "rewardlab-demo")
    demo.set_defaults(func=_demo)

    validate = subparsers.add_parser(
        "validate",
        help="run (or resume) a validation study from a TOML file",
        description=(
            "Train every (reward variant x seed) of the study, evaluate on the true metric and "
            "on env variants, and write report.html and summary.json. Re-running with the same "
            "--out resumes: finished runs are not redone. Exit codes: 0 every run finished, "
            "3 some runs failed (the last line says how many and why), 2 a spec or usage error "
            "(nothing trained), 130 interrupted."
        ),
    )
    validate.add_argument("study", help="the study file (TOML)")
    _common(validate, "rewardlab-study")
    validate.set_defaults(func=_validate)

    report = subparsers.add_parser(
        "report",
        help="rebuild report.html and summary.json from a study directory",
        description=(
            "Recompute the statistics of a study store and write its report again. The "
            "animations already in DIR/videos are embedded again (--no-video leaves them out)."
        ),
    )
    report.add_argument("dir", help="the study directory (holds study.sqlite)")
    report.add_argument("--json", action="store_true", help="print the summary as JSON")
    _no_video(report)
    report.set_defaults(func=_report)


def _run(study: Any, args: argparse.Namespace) -> int:
    from rewardlab.study.runner import run_study

    try:
        res = run_study(
            study,
            backend=args.backend,
            workers=args.workers,
            out=args.out,
            force_new=args.force_new,
            ray_address=args.ray_address,
            progress=not args.no_progress,
            video=not args.no_video,
        )
    except KeyboardInterrupt:
        return 130
    _finish(res.summary, res.report, args.json)
    line, code = outcome_line(res.summary, len(study.variants) * len(study.seeds))
    print(line, file=sys.stderr, flush=True)  # stderr: --json keeps stdout pure JSON
    return code


def outcome_line(summary: dict[str, Any], total: int) -> tuple[str, int]:
    """The last line of ``validate`` and its exit code, from a summary's ``failed_runs``.

    Example:
        >>> outcome_line({"failed_runs": []}, 4)
        ('all 4 runs finished.', 0)
        >>> s = {"failed_runs": [{"variant": "a", "seed": 1, "error": "ConfigError: boom"}]}
        >>> outcome_line(s, 4)
        ("1 of 4 runs failed; first: variant 'a' seed 1: ConfigError: boom", 3)
    """
    failed = summary.get("failed_runs") or []
    if not failed:
        return f"all {total} runs finished.", EXIT_OK
    first = failed[0]
    why = " ".join(str(first.get("error") or "no error message").split())
    if len(why) > 300:
        why = why[:300] + "…"
    return (
        f"{len(failed)} of {total} runs failed; first: variant {first.get('variant')!r} seed "
        f"{first.get('seed')}: {why}",
        EXIT_FAILED_RUNS,
    )


def _finish(summary: dict[str, Any], report: Path | None, as_json: bool) -> None:
    from rewardlab.report import terminal_table

    if as_json:
        from rewardlab.jsonable import dumps

        print(dumps(summary, indent=2))
        return
    print(terminal_table(summary))
    if report is not None:
        print(f"report: {report.resolve()}")
        print(f"summary: {(report.parent / 'summary.json').resolve()}")


def _demo(args: argparse.Namespace) -> int:
    from rewardlab.study.demo import demo_study

    return _run(demo_study(), args)


def _validate(args: argparse.Namespace) -> int:
    from rewardlab.study.spec import load_study

    return _run(load_study(args.study), args)


def _report(args: argparse.Namespace) -> int:
    from rewardlab.report import write_report
    from rewardlab.study.runner import summary_from_store
    from rewardlab.study.store import Store

    with Store.open(args.dir) as store:
        summary = summary_from_store(store)
    path = write_report(summary, Path(args.dir), video=not args.no_video)
    _finish(summary, path, args.json)
    return 0
