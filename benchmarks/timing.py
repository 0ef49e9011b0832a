"""What every benchmark here shares: interleaved repeats, medians, and explicit thread counts.

Fair by construction:

* **interleaved** — every side runs once in each repeat, in an order that rotates from repeat to
  repeat, so a slow minute of a shared machine hits all sides alike (never "A five times, then B
  five times");
* **same threads** — :func:`pin_threads` sets the BLAS/OpenMP thread count of the process (it
  must run before NumPy is imported) and each benchmark passes the same count to rewardlab;
* **warm or cold, said** — :func:`interleaved` runs each side ``warmup`` times before timing
  (imports, compilation and page faults then stay out of the medians), and each benchmark prints
  which of its numbers are warm and which include one-off costs.

Not a test module: timing never decides pass or fail.
"""

from __future__ import annotations

import os
import statistics
import time
from collections.abc import Callable, Mapping

__all__ = ["interleaved", "medians", "pin_threads", "thread_line"]

_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def pin_threads(n: int) -> None:
    """Limit BLAS and OpenMP to ``n`` threads for this process (call before numpy is imported).

    numba kernels take their thread count as an argument (rewardlab's ``n_threads``/``threads``);
    each benchmark passes it explicitly.
    """
    for var in _THREAD_VARS:
        os.environ[var] = str(n)


def thread_line() -> str:
    """A line for the output: the thread settings every side ran with."""
    return "threads: " + ", ".join(f"{v}={os.environ.get(v, 'unset')}" for v in _THREAD_VARS)


def interleaved(
    sides: Mapping[str, Callable[[], object]], repeats: int, warmup: int = 1
) -> dict[str, list[float]]:
    """Seconds per call of every side, ``repeats`` times, sides interleaved within each repeat.

    Each side is first called ``warmup`` times untimed (in the same rotating order). Repeat ``k``
    runs the sides starting from the ``k``-th, so no side always runs first or last.
    """
    names = list(sides)
    times: dict[str, list[float]] = {k: [] for k in names}
    for k in range(warmup + repeats):
        order = names[k % len(names) :] + names[: k % len(names)]
        for name in order:
            t0 = time.perf_counter()
            sides[name]()
            dt = time.perf_counter() - t0
            if k >= warmup:
                times[name].append(dt)
    return times


def medians(times: Mapping[str, list[float]]) -> dict[str, float]:
    """The median of each side's times."""
    return {k: statistics.median(v) for k, v in times.items()}
