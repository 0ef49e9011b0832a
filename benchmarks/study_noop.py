"""What ``rewardlab validate`` costs on a finished study that has nothing left to do (target < 2 s).

Builds a small study (FrozenLake 4x4, 2 variants x 4 seeds of tabular Q-learning) in a temporary
directory, runs it once, then times ``--repeats`` further ``validate`` calls on the same ``--out``
two ways, interleaved in each repeat:

  cli     ``python -m rewardlab validate STUDY --out DIR`` in a fresh process (what a user waits
          for: interpreter start, ``import rewardlab``, preflight, store, report lookup);
  inproc  ``rewardlab.cli.main([...])`` in this process after ``import rewardlab`` (the no-op path
          alone).

Neither recomputes statistics or plots: the store's content digest equals the one the report on
disk was built from. Reported: medians. Timing is not a test: run it on an otherwise idle machine.

Run: python benchmarks/study_noop.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STUDY = """
name = "noop"
seeds = 4
budget = 2000
[env]
id = "FrozenLake-v1"
kwargs = { map_name = "4x4", is_slippery = true }
[evaluation]
every = 500
episodes = 20
[true_metric]
kind = "env_reward"
[variants.sparse]
reward = { terms = { task = { type = "env_reward" } } }
[variants.alive.reward.terms]
task = { type = "env_reward" }
alive = { type = "alive_bonus", bonus = 0.01 }
"""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    from rewardlab.cli import main as cli

    with tempfile.TemporaryDirectory() as tmp:
        study, out = Path(tmp) / "study.toml", Path(tmp) / "out"
        study.write_text(STUDY)
        argv_ = ["validate", str(study), "--out", str(out), "--no-progress", "--workers", "1"]
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            assert cli(argv_) == 0
        times: dict[str, list[float]] = {"cli": [], "inproc": []}
        for _ in range(args.repeats):
            t = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "rewardlab", *argv_],
                                  capture_output=True, text=True)  # fmt: skip
            if proc.returncode != 0:
                raise SystemExit(f"validate failed ({proc.returncode}): {proc.stderr[-2000:]}")
            times["cli"].append(time.perf_counter() - t)
            t = time.perf_counter()
            with (
                contextlib.redirect_stdout(io.StringIO()),
                contextlib.redirect_stderr(io.StringIO()),
            ):
                assert cli(argv_) == 0
            times["inproc"].append(time.perf_counter() - t)
    for name, ts in times.items():
        print(f"{name:7s} median {statistics.median(ts):.3f} s  (min {min(ts):.3f}, n={len(ts)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
