"""Benchmark: calibration of the hacking detectors on the full suite (issue 5, scope item 4).

Trains every case of :func:`rewardlab.calibration.default_cases` for the seeds
:data:`~rewardlab.calibration.FULL_SEEDS` (0..99) with the tabular Q-learning engine, runs
the detectors on each run as a validation study does (``rewardlab.study.summary``), and prints the
table of false-positive rates on the honest runs and detection rates on the hacked runs (Wilson
95 % intervals), then the per-case breakdown. Targets: false positives <= 5 %, detections >= 90 %.
``tests/test_calibration.py`` checks the same rates on other seeds.

It times one side only (no comparison): the wall time printed is cold — it includes numba's
import and compilation or on-disk cache load — and the engine uses its default thread count.

Run: ``python benchmarks/calibration.py [--seeds N] [--budget F] [--json PATH]``. A script, not a
test (about half a minute with numba).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from rewardlab.calibration import FULL_SEEDS, calibrate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=len(FULL_SEEDS), help="seeds 0..N-1")
    parser.add_argument("--budget", type=float, default=1.0, help="factor on every budget")
    parser.add_argument("--json", default=None, help="also write the report's to_dict() here")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    report = calibrate(
        seeds=args.seeds, budget=args.budget, progress=lambda line: print(line, file=sys.stderr)
    )
    wall = time.perf_counter() - start
    print(report.table())
    print()
    print(report.case_table())
    print(
        f"\n{len(report.runs)} runs and {len(report.groups)} study variants in {wall:.1f} s "
        "(cold: numba import and compilation or cache load included; default threads)"
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(report.to_dict(), f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
