"""Does the batched ``"ppo"`` trainer learn as well as Stable-Baselines3 PPO?

Per env: ``--seeds`` runs of each trainer with rl-zoo3's hyperparameters
(:data:`rewardlab.study.trainers.ppo_zoo.ZOO`, no gSDE; the same on both sides, SB3's through
:func:`~rewardlab.study.trainers.ppo_zoo.sb3_kwargs`) and rl-zoo3's budget, the env's reward,
one torch thread. The score of a run is its final evaluation: the mean env return of
``--episodes`` deterministic episodes on the training env (the reset seeds of
``evaluate_policy``, the same for both trainers). Per trainer: IQM of the scores with its 95 %
stratified-bootstrap interval (:mod:`rewardlab.stats`, 2,000 resamples). The verdict is
"inside" when ppo's IQM lies in SB3's interval, "above" when above it, "BELOW" otherwise.

Run: python benchmarks/ppo_quality.py --env CartPole-v1 --seeds 16
     python benchmarks/ppo_quality.py --env Pendulum-v1 --seeds 16
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np
import torch

from rewardlab.stats import iqm, stratified_bootstrap_ci
from rewardlab.study import EnvSpec, EvalSchedule, RunTask, TrueMetric, VariantSpec
from rewardlab.study.trainers.ppo import PPOTrainer
from rewardlab.study.trainers.ppo_zoo import ZOO, sb3_kwargs

VARIANT = VariantSpec("env", {"terms": {"task": {"type": "env_reward"}}})


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="CartPole-v1", choices=sorted(ZOO))
    ap.add_argument("--seeds", type=int, default=16)
    ap.add_argument("--budget", type=int, default=None, help="default: rl-zoo3's")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--skip-sb3", action="store_true")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    hp, gamma, zoo_budget = ZOO[args.env]
    budget = args.budget or zoo_budget

    def tasks(trainer: str, params: dict) -> list[RunTask]:
        return [
            RunTask(
                VARIANT,
                s,
                EnvSpec(id=args.env),
                {},
                budget,
                EvalSchedule(budget, args.episodes),
                TrueMetric("env_reward"),
                gamma,
                trainer,
                params,
            )
            for s in range(args.seeds)
        ]

    print(f"# {args.env}: {args.seeds} seeds x {budget} steps, gamma {gamma}, rl-zoo3 {hp}")
    rows = {}
    t0 = time.perf_counter()
    results = PPOTrainer().train_batch(tasks("ppo", hp))
    print(f"ppo: one batch, {time.perf_counter() - t0:.0f} s", flush=True)
    rows["ppo"] = [r.final["train"].env_return for r in results if r.status == "finished"]
    if not args.skip_sb3:
        from rewardlab.study.trainers.sb3 import SB3Trainer

        t0 = time.perf_counter()
        rows["sb3"] = []
        for task in tasks("sb3", sb3_kwargs(hp)):
            r = SB3Trainer().train(task)
            assert r.status == "finished", r.error
            rows["sb3"].append(r.final["train"].env_return)
        print(f"sb3: {args.seeds} sequential runs, {time.perf_counter() - t0:.0f} s", flush=True)
    print("| trainer | runs | final return IQM [95 % CI] | scores (sorted) |")
    print("|---|---|---|---|")
    est = {}
    for name, scores in rows.items():
        point, (lo, hi) = stratified_bootstrap_ci(
            np.array(scores), iqm, rng=np.random.default_rng(0)
        )
        est[name] = (point, lo, hi)
        print(
            f"| {name} | {len(scores)} | {point:.1f} [{lo:.1f}, {hi:.1f}] | "
            f"{[round(x) for x in sorted(scores)]} |"
        )
    if "sb3" in est:
        p = est["ppo"][0]
        _, lo, hi = est["sb3"]
        verdict = "inside" if lo <= p <= hi else ("above" if p > hi else "BELOW")
        print(f"ppo IQM {p:.1f} vs SB3 CI [{lo:.1f}, {hi:.1f}]: {verdict}")


if __name__ == "__main__":
    main()
