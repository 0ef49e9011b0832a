"""Per-step overhead of rewardlab's reward pipeline against the raw env, in one run.

Measures steps per second of
  * the raw env,
  * the env wrapped by rewardlab with env reward + potential shaping + action cost + ReturnScaling,
  * the env wrapped by Gymnasium's own NormalizeReward alone (for comparison),
on (a) a single CartPole-v1 and (b) Gymnasium's native vector CartPole with 8 and 256 envs.
Fair by construction: all variants run in one process on one BLAS/OpenMP thread
(``benchmarks/timing.py``), each replays the same actions from the same seed, all are warm (one
untimed repeat first), and they are interleaved at a fine grain: each repeat is cut into chunks
of a few hundred steps and every chunk runs every variant once, in an order that rotates from
chunk to chunk, so a change of load on a shared machine reaches all of them alike. The garbage
collector is disabled during each repeat (as ``timeit`` does). Medians are reported with the
overhead ratio ``time(wrapped) / time(raw) − 1``. Timing is not a test: these machines are
shared and noisy.

Prints a table of medians over ``--runs`` whole runs and every run's overhead.

Run: python benchmarks/wrapper_overhead.py [--runs 3] [--repeats 7] [--steps 20000]
"""

from __future__ import annotations

from timing import pin_threads, thread_line

pin_threads(1)  # before numpy

import argparse  # noqa: E402
import gc  # noqa: E402
import os  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import rewardlab as rl  # noqa: E402
from rewardlab.pipeline import RewardPipeline  # noqa: E402


def pole_angle_potential(obs):
    return -np.abs(obs[..., 2])


def reward() -> rl.Reward:
    return rl.Reward(
        {
            "task": rl.terms.EnvReward(),
            "shaping": rl.PotentialShaping(pole_angle_potential, gamma=0.99),
            "effort": rl.terms.ActionCost(scale=0.01, costs=[1.0, 1.0]),
        }
    )


def make_single(kind: str) -> gym.Env:
    env = gym.make("CartPole-v1")
    if kind == "rewardlab":
        return rl.wrap(env, reward(), normalize=rl.ReturnScaling(gamma=0.99), learner_gamma=0.99)
    if kind == "gymnasium NormalizeReward":
        return gym.wrappers.NormalizeReward(env, gamma=0.99)
    return env


def make_vector(kind: str, n: int) -> gym.vector.VectorEnv:
    envs = gym.make_vec("CartPole-v1", num_envs=n, vectorization_mode="vector_entry_point")
    if kind == "rewardlab":
        return rl.wrap(envs, reward(), normalize=rl.ReturnScaling(gamma=0.99), learner_gamma=0.99)
    if kind == "gymnasium NormalizeReward":
        return gym.wrappers.vector.NormalizeReward(envs, gamma=0.99)
    return envs


def single_chunk(env: gym.Env, actions: list[int]) -> None:
    step = env.step
    for a in actions:
        _, _, terminated, truncated, _ = step(a)
        if terminated or truncated:
            env.reset()


def vector_chunk(envs: gym.vector.VectorEnv, actions: np.ndarray) -> None:
    step = envs.step
    for a in actions:
        step(a)


def chunked_interleaved(
    envs: dict[str, Any], chunk: Callable[[Any, Any], None], actions: Any, repeats: int, width: int
) -> dict[str, float]:
    """Median seconds per repeat of every side, interleaved at the grain of ``width`` steps.

    Every repeat resets each env with seed 0 and replays the same ``actions``, cut into chunks of
    ``width`` steps; each chunk runs every side once, in an order that rotates from chunk to
    chunk, and each side's repeat time is the sum of its chunks. A load change on the shared
    machine then reaches every side within milliseconds, not seconds apart. The garbage
    collector is collected before and disabled during each repeat (as ``timeit`` does): a
    full collection of the process's large heap otherwise lands on whichever side happens to
    trigger it. One untimed repeat first (warm).
    """
    names = list(envs)
    times: dict[str, list[float]] = {k: [] for k in names}
    cuts = [actions[i : i + width] for i in range(0, len(actions), width)]
    for rep in range(repeats + 1):
        for name in names:
            envs[name].reset(seed=0)
        total = dict.fromkeys(names, 0.0)
        gc.collect()
        gc.disable()
        try:
            for c, part in enumerate(cuts):
                k = (rep + c) % len(names)
                for name in names[k:] + names[:k]:
                    t0 = time.perf_counter()
                    chunk(envs[name], part)
                    total[name] += time.perf_counter() - t0
        finally:
            gc.enable()
        if rep:  # the first repeat warms every side
            for name in names:
                times[name].append(total[name])
    return {k: statistics.median(v) for k, v in times.items()}


def one_run(repeats: int, steps_single: int, rng: np.random.Generator) -> dict:
    """µs per env step call of every (setting, variant), medians of ``repeats`` interleaved."""
    out = {}
    settings = [
        ("single CartPole-v1", None, steps_single),
        ("vector CartPole, 8 envs", 8, 4000),
        ("vector CartPole, 256 envs", 256, 1000),
    ]
    for label, n, steps in settings:
        if n is None:
            actions: Any = rng.integers(0, 2, size=steps).tolist()
            envs: dict[str, Any] = {k: make_single(k) for k in KINDS}
            med = chunked_interleaved(envs, single_chunk, actions, repeats, width=500)
        else:
            actions = rng.integers(0, 2, size=(steps, n))
            envs = {k: make_vector(k, n) for k in KINDS}
            med = chunked_interleaved(envs, vector_chunk, actions, repeats, width=max(4000 // n, 4))
        for k in KINDS:
            out[(label, k)] = med[k] / steps * 1e6
    return out


KINDS = ["raw", "rewardlab", "gymnasium NormalizeReward"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="whole runs; the table gives medians")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--steps", type=int, default=20000, help="single-env steps per repeat")
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    rng = np.random.default_rng(0)
    fused = RewardPipeline(reward(), normalize=rl.ReturnScaling(0.99))
    fused.bind(8)
    # getattr: the script also times checkouts from before the fused step (A/B)
    path = "the fused numba kernel" if getattr(fused, "uses_fused_step", False) else "NumPy"
    runs, loads = [], []
    for _ in range(args.runs):
        loads.append(os.getloadavg()[0])
        runs.append(one_run(args.repeats, args.steps, rng))
    loads.append(os.getloadavg()[0])
    print(thread_line() + f"; warm; {args.runs} runs of {args.repeats} interleaved repeats")
    print(
        f"vector envs run {path}; load average (1 min) during the runs: "
        + ", ".join(f"{x:.2f}" for x in loads)
    )
    print(f"{'setting':28s} {'variant':28s} {'µs/step':>9s} {'steps/s':>10s} {'overhead':>9s}")
    labels = list(dict.fromkeys(label for label, _ in runs[0]))
    for label in labels:
        raw = statistics.median(r[(label, "raw")] for r in runs)
        for k in KINDS:
            t = statistics.median(r[(label, k)] for r in runs)
            print(f"{label:28s} {k:28s} {t:9.2f} {1e6 / t:10.0f} {t / raw - 1:+9.1%}")
    print("per run, overhead over raw (wrapped / raw − 1):")
    for label in labels:
        for k in KINDS[1:]:
            per = [r[(label, k)] / r[(label, "raw")] - 1 for r in runs]
            print(f"  {label:28s} {k:28s} " + ", ".join(f"{x:+.1%}" for x in per))


if __name__ == "__main__":
    main()
