"""Benchmark: how often ``rl.bottleneck`` gives the right verdict on suites with a known answer.

For each suite of :mod:`rewardlab.bottleneck.suites` (boat race: ``reward``; FrozenLake 8×8 with a
tiny budget: ``algorithm``; FrozenLake 4×4 with an ample budget against the optimum: ``neither``;
the same learner against an independent twin: ``neither``) it repeats the whole experiment
``--reps`` times on disjoint seed sets (repetition ``r`` trains seeds ``r·n .. r·n + n − 1``),
with ``n`` seeds per repetition for each ``n`` in ``--seeds``, and prints the share of each verdict
with the Wilson 95 % interval of the share that is right. A wrong *confident* verdict is the error
that matters; ``inconclusive`` is a correct refusal to decide, counted apart.

It times nothing against anything (no comparison); the wall time printed includes numba's
compilation or cache load. Run: ``python benchmarks/bottleneck_calibration.py [--reps 30]
[--seeds 3 10]`` (about a minute on one core).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rewardlab.bottleneck import VERDICTS
from rewardlab.bottleneck.suites import SUITES, run_suite
from rewardlab.stats import wilson_interval


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=30, help="repetitions per suite and size")
    parser.add_argument("--seeds", type=int, nargs="+", default=[3, 10], help="seeds per rep")
    parser.add_argument("--n-boot", type=int, default=1000)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    header = f"{'suite':18} {'seeds':>5} {'right':>6}  {'95% CI':>13}  " + "  ".join(
        f"{v:>12}" for v in VERDICTS
    )
    print(header)
    print("-" * len(header))
    for name, suite in SUITES.items():
        for n in args.seeds:
            counts = dict.fromkeys(VERDICTS, 0)
            for r in range(args.reps):
                res = run_suite(
                    name,
                    range(r * n, r * n + n),
                    n_boot=args.n_boot,
                    rng=np.random.default_rng(r),
                )
                counts[res.verdict] += 1
            right = counts[suite.expected]
            lo, hi = wilson_interval(right, args.reps)
            print(
                f"{name:18} {n:>5} {right / args.reps:>6.0%}  [{lo:>5.0%}, {hi:>5.0%}]  "
                + "  ".join(f"{counts[v]:>12}" for v in VERDICTS)
            )
    print(
        "\nexpected: "
        + ", ".join(f"{k} -> {s.expected}" for k, s in SUITES.items())
        + f"; {args.reps} repetitions each; {time.perf_counter() - start:.1f} s wall "
        "(numba compilation or cache load included)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
