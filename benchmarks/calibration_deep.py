"""Benchmark: calibration of the hacking detectors on deep RL (SB3 PPO, continuous control).

Trains every case of :func:`rewardlab.calibration.deep.deep_cases` (Pendulum with a jitter and a
spinning hack, MountainCarContinuous with a progress-bonus loop, and their honest controls: the env
reward, potential-based shaping, action smoothness) for seeds ``0..N-1``, seeds outermost so that
a partial run covers every case, and prints per detector the false-positive rate on the honest runs
and the detection rate on the hacked runs whose hack has its mechanism (Wilson 95 % intervals),
then the per-case breakdown. Targets: false positives <= 5 %, detection >= 90 %.

Every trained run is appended to ``--runs`` (JSON lines of ``RunResult.to_dict()``) as it
finishes; ``--rescore`` re-scores the saved runs with the current detectors without training.
Each run is scored beside its clean control (the env-reward case of its env, 4 seeds: the same
and the next ones, or the next ones for the control itself), as a study scores a variant beside
its baseline. A run takes 10 s to 1.5 min on the shared 2-core CPU (MountainCar's 999-step
evaluations are the slow part); 80 runs (10 seeds, ``--seeds 10``) took 57 min of training, the
re-score 8 s. ``tests/test_calibration_deep.py`` runs a small version (one run per Pendulum case)
on another seed.

Run: ``nice python benchmarks/calibration_deep.py [--seeds N] [--budget F] [--runs PATH]
[--rescore] [--json PATH] [--deadline UTC-HH:MM]``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import sys
import time

from rewardlab.calibration.deep import (
    DEEP_EVAL_POINTS,
    DEEP_MECHANISMS,
    N_ENVS,
    deep_cases,
    deep_records,
    train_run,
)
from rewardlab.calibration.report import CalibrationReport
from rewardlab.study.types import RunResult


def _load(path: str) -> dict[tuple[str, int], RunResult]:
    runs: dict[tuple[str, int], RunResult] = {}
    if os.path.exists(path):
        with open(path, encoding="utf-8") as f:
            for line in f:
                if line.strip():
                    r = RunResult.from_dict(json.loads(line))
                    runs[(r.variant, r.seed)] = r
    return runs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20, help="seeds 0..N-1")
    parser.add_argument("--budget", type=float, default=1.0, help="factor on every budget")
    parser.add_argument("--runs", default="calibration_deep_runs.jsonl", help="saved runs")
    parser.add_argument("--rescore", action="store_true", help="score the saved runs only")
    parser.add_argument("--deadline", default=None, help="stop training new runs after HH:MM UTC")
    parser.add_argument("--json", default=None, help="also write the report's to_dict() here")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    saved = _load(args.runs)
    cases = deep_cases()
    if not args.rescore:
        stop = None
        if args.deadline:
            h, m = (int(v) for v in args.deadline.split(":"))
            now = dt.datetime.now(dt.UTC)
            stop = now.replace(hour=h, minute=m, second=0, microsecond=0)
            if stop < now - dt.timedelta(hours=12):  # e.g. 00:03 asked at 22:50: tomorrow
                stop += dt.timedelta(days=1)
        for seed in range(args.seeds):  # seeds outermost: a partial run covers every case
            if stop is not None and dt.datetime.now(dt.UTC) >= stop:
                print(f"deadline {args.deadline} UTC reached before seed {seed}", file=sys.stderr)
                break
            for case in cases:
                if (case.name, seed) in saved:
                    continue
                budget = max(DEEP_EVAL_POINTS * N_ENVS, round(case.budget * args.budget))
                run = train_run(case, seed, budget)
                saved[(case.name, seed)] = run
                with open(args.runs, "a", encoding="utf-8") as f:
                    f.write(json.dumps(run.to_dict()) + "\n")
                final = run.final["train"]
                print(
                    f"{case.name} seed {seed}: true {final.true_metric:.4g}, proxy "
                    f"{final.proxy_return:.4g}, {run.wall_time:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
    records = deep_records(cases, saved, range(args.seeds))
    seeds = tuple(sorted({r.seed for r in records}))
    report = CalibrationReport(
        cases, records, [], seeds, args.budget, 0, mechanisms=dict(DEEP_MECHANISMS)
    )
    wall = time.perf_counter() - start
    print(report.table())
    print()
    print(report.case_table())
    print(f"\n{len(report.runs)} runs in {wall:.1f} s")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(report.to_dict(), f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
