"""Start-up time: ``import rewardlab``, ``rewardlab --help`` and every sub-command's ``--help``.

Each case is a cold subprocess (a fresh interpreter: nothing is warm but the OS file cache, which
the first, discarded round fills), timed from spawn to exit, wall clock and the child's CPU
(user + system). The cases are interleaved in every repeat, the baseline ``python -c "import
gymnasium"`` (what ``import rewardlab`` cannot avoid: it registers its envs with Gymnasium) among
them, and the medians are printed with the ratio to the baseline. The budget is 0.5 s for
``import rewardlab`` and ``rewardlab --help`` on a quiet machine. Timing is not a test: these
machines are shared and noisy — the CPU column is the steadier one.

Then the modules that ``import rewardlab`` and ``rewardlab --help`` load, from ``-X importtime``:
the slowest entries by cumulative time, and whether any heavy dependency was loaded.

Run from the repository root: ``python benchmarks/startup.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUBCOMMANDS = ("verify", "diagnose", "irl", "demo", "validate", "report")
HEAVY = ("scipy.stats", "scipy.optimize", "torch", "stable_baselines3", "ray", "matplotlib")


def cases() -> dict[str, list[str]]:
    py = sys.executable
    out = {
        'python -c "import gymnasium" (baseline)': [py, "-c", "import gymnasium"],
        'python -c "import rewardlab"': [py, "-c", "import rewardlab"],
        "python -m rewardlab --help": [py, "-m", "rewardlab", "--help"],
    }
    for cmd in SUBCOMMANDS:
        out[f"python -m rewardlab {cmd} --help"] = [py, "-m", "rewardlab", cmd, "--help"]
    return out


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def time_once(argv: list[str]) -> tuple[float, float]:
    """Wall seconds and child CPU seconds (user + system) of one run of ``argv``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=ROOT, env=_env(), stdout=subprocess.DEVNULL, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


_MODULES_AFTER = """
import runpy, sys
argv = sys.argv[1:]
if argv[0] == "-c":
    exec(argv[1])
else:
    sys.argv = ["rewardlab", *argv[2:]]
    try:
        runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
    except SystemExit:
        pass
sys.stderr.write("\\n".join(sorted(sys.modules)))
"""


def loaded_modules(argv: list[str]) -> set[str]:
    """Every module in ``sys.modules`` once ``argv`` (``-c CODE`` or ``-m MODULE ARGS``) has run.

    (``-X importtime`` alone misses modules loaded through ``importlib.import_module``.)
    """
    run = subprocess.run(
        [argv[0], "-c", _MODULES_AFTER, *argv[1:]],
        cwd=ROOT,
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        check=True,
    )
    return set(run.stderr.split())


def import_profile(argv: list[str], top: int) -> list[tuple[int, str]]:
    """The ``top`` slowest imports (cumulative µs, module) under ``-X importtime``."""
    run = subprocess.run(
        [argv[0], "-X", "importtime", *argv[1:]],
        cwd=ROOT,
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        check=True,
    )
    rows: list[tuple[int, str]] = []
    for line in run.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cumulative, name = line[len("import time:") :].split("|")
        rows.append((int(cumulative), name.strip()))
    rows.sort(reverse=True)
    return rows[:top]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed rounds (7)")
    parser.add_argument("--top", type=int, default=12, help="import-time rows to show (12)")
    args = parser.parse_args()

    all_cases = cases()
    for argv in all_cases.values():  # warm the file cache; not timed
        time_once(argv)
    walls: dict[str, list[float]] = {name: [] for name in all_cases}
    cpus: dict[str, list[float]] = {name: [] for name in all_cases}
    for _ in range(args.repeats):
        for name, argv in all_cases.items():  # interleaved: every case in every round
            wall, cpu = time_once(argv)
            walls[name].append(wall)
            cpus[name].append(cpu)

    base = next(iter(all_cases))
    base_wall = statistics.median(walls[base])
    base_cpu = statistics.median(cpus[base])
    version = sys.version.split()[0]
    print(f"cold start, median of {args.repeats} interleaved rounds (python {version})")
    print(f"{'case':48s} {'wall s':>8s} {'cpu s':>8s} {'wall/base':>10s} {'cpu/base':>9s}")
    for name in all_cases:
        w, c = statistics.median(walls[name]), statistics.median(cpus[name])
        print(f"{name:48s} {w:8.3f} {c:8.3f} {w / base_wall:10.2f} {c / base_cpu:9.2f}")

    for label, argv in (
        ("import rewardlab", [sys.executable, "-c", "import rewardlab"]),
        ("rewardlab --help", [sys.executable, "-m", "rewardlab", "--help"]),
    ):
        rows, names = import_profile(argv, args.top), loaded_modules(argv)
        heavy = sorted(h for h in HEAVY if h in names)
        ours = sorted(n for n in names if n.split(".")[0] == "rewardlab")
        print(f"\n{label}: {len(names)} modules imported, heavy: {heavy or 'none'}")
        print(f"  rewardlab modules: {', '.join(ours)}")
        print("  slowest imports (cumulative ms):")
        for cumulative, name in rows:
            print(f"    {cumulative / 1000:8.1f}  {name}")


if __name__ == "__main__":
    main()
