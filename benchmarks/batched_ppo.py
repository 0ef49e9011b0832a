"""Throughput of the batched ``"ppo"`` trainer against sequential Stable-Baselines3 PPO runs.

Both sides run through rewardlab's study trainers with the same hyperparameters — ``--hp default``:
SB3's defaults (``n_envs`` 1, ``n_steps`` 2048, ``batch_size`` 64, ``n_epochs`` 10, γ = 0.99);
``--hp zoo``: rl-zoo3's for the env (:data:`rewardlab.study.trainers.ppo_zoo.ZOO`, no gSDE) —
the same reward wrapper (the env's reward as one term), the same final evaluation (1 episode),
one torch thread:

  (a) ``sb3``: ``--sb3-runs`` seeds, one ``SB3Trainer.train(task)`` after the other;
  (b) ``ppo``: the ``--k`` seeds in one ``PPOTrainer.train_batch(tasks)``.

The ratio is ``time(a) / runs_a × K / time(b)``: the time of K sequential SB3 runs (measured on
``--sb3-runs`` of them and scaled linearly to K, said so in the output when ``--sb3-runs < K``)
over one batch of K. Repeats interleave (a) and (b); medians are printed. ``--scaling`` times one
batch per K with ``--scaling-budget`` steps per run and prints the time per run-step (wall /
(K · steps)), beside one SB3 run's. Timing is not a test: shared machines are noisy.

Run (CPU):  python benchmarks/batched_ppo.py --env CartPole-v1 --budget 50000 --k 16
            python benchmarks/batched_ppo.py --env Pendulum-v1 --budget 20000 --k 16
GPU:        python benchmarks/batched_ppo.py --device cuda --k 256 --sb3-runs 2 --scaling ""
Needs torch, gymnasium, numpy, rewardlab and (for the baseline) stable-baselines3.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import torch

from rewardlab.study import EnvSpec, EvalSchedule, RunTask, TrueMetric, VariantSpec
from rewardlab.study.trainers.ppo import PPOTrainer
from rewardlab.study.trainers.ppo_zoo import ZOO, sb3_kwargs

VARIANT = VariantSpec("env", {"terms": {"task": {"type": "env_reward"}}})


def tasks(
    env: str, seeds: range, budget: int, hp: dict[str, Any], gamma: float, trainer: str
) -> list[RunTask]:
    return [
        RunTask(
            VARIANT,
            s,
            EnvSpec(id=env),
            {},
            budget,
            EvalSchedule(budget, 1),
            TrueMetric("env_reward"),
            gamma,
            trainer,
            hp,
        )
        for s in seeds
    ]


def time_sb3(env: str, runs: int, budget: int, hp: dict[str, Any], gamma: float) -> float:
    from rewardlab.study.trainers.sb3 import SB3Trainer

    t0 = time.perf_counter()
    for task in tasks(env, range(runs), budget, sb3_kwargs(hp), gamma, "sb3"):
        r = SB3Trainer().train(task)
        assert r.status == "finished", r.error
    return time.perf_counter() - t0


def time_ppo(env: str, k: int, budget: int, hp: dict[str, Any], gamma: float) -> tuple[float, Any]:
    t0 = time.perf_counter()
    results = PPOTrainer().train_batch(tasks(env, range(k), budget, hp, gamma, "ppo"))
    wall = time.perf_counter() - t0
    bad = [r.error for r in results if r.status != "finished"]
    assert not bad, bad[0]
    return wall, results


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="CartPole-v1", choices=sorted(ZOO))
    ap.add_argument("--budget", type=int, default=50_000, help="env steps per run")
    ap.add_argument("--k", type=int, default=16, help="seeds in the ppo batch")
    ap.add_argument("--sb3-runs", type=int, default=None, help="SB3 runs timed (default: K)")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--device", default="cpu", choices=("cpu", "cuda", "auto"))
    ap.add_argument("--hp", default="default", choices=("default", "zoo"))
    ap.add_argument("--scaling", default="1,4,16,64", help="K values of the scaling table")
    ap.add_argument("--scaling-budget", type=int, default=8192)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    hp0, gamma = ({}, 0.99) if args.hp == "default" else ZOO[args.env][:2]
    hp = {**hp0, "device": args.device}
    dev = args.device
    if dev != "cpu" and torch.cuda.is_available():
        dev_name = torch.cuda.get_device_name(0)
    else:
        dev_name = "cpu" if dev == "cpu" else "cpu (no GPU seen)"
    print(
        f"# {args.env}, {args.budget} steps/run, K = {args.k}, device {dev} [{dev_name}], "
        f"torch {torch.__version__}, threads 1, python {sys.version.split()[0]}"
    )
    print(f"# hyperparameters ({args.hp}, gamma {gamma}): {hp0 or 'SB3 defaults'}")
    sb3_runs = args.k if args.sb3_runs is None else args.sb3_runs
    a_times, b_times = [], []
    for rep in range(args.repeats):
        if sb3_runs:
            a = time_sb3(args.env, sb3_runs, args.budget, {**hp0, "device": "cpu"}, gamma)
            a_times.append(a)
            print(f"  repeat {rep}: sb3 {sb3_runs} sequential runs {a:.1f} s", flush=True)
        b, results = time_ppo(args.env, args.k, args.budget, hp, gamma)
        b_times.append(b)
        finals = sorted(r.final["train"].env_return for r in results)
        print(
            f"  repeat {rep}: ppo batch of {args.k} {b:.1f} s  (final returns, sorted: "
            f"{[round(x) for x in finals]})",
            flush=True,
        )
    b_med = statistics.median(b_times)
    print(f"ppo  batch of {args.k}:            median {b_med:.1f} s")
    if a_times:
        a_med = statistics.median(a_times)
        per_run = a_med / sb3_runs
        scaled = per_run * args.k
        note = "" if sb3_runs == args.k else f" (measured on {sb3_runs}, scaled to {args.k})"
        print(f"sb3  {args.k} sequential runs:       median {scaled:.1f} s{note}")
        print(
            f"speed-up (sb3 K runs / ppo batch): {scaled / b_med:.1f}x   "
            f"[target >= 8x CartPole, >= 6x Pendulum]"
        )
    ks = [int(x) for x in args.scaling.split(",") if x.strip()]
    if ks:
        print(f"\n# scaling, {args.scaling_budget} steps per run: time per run-step")
        sb3_one = time_sb3(args.env, 1, args.scaling_budget, {**hp0, "device": "cpu"}, gamma)
        ref = sb3_one / args.scaling_budget
        print(f"| K | ppo wall (s) | µs per run-step | vs one SB3 run ({ref * 1e6:.0f} µs) |")
        print("|---|---|---|---|")
        for k in ks:
            wall, _ = time_ppo(args.env, k, args.scaling_budget, hp, gamma)
            per = wall / (k * args.scaling_budget)
            print(f"| {k} | {wall:.1f} | {per * 1e6:.0f} | {ref / per:.1f}x |", flush=True)


if __name__ == "__main__":
    main()
