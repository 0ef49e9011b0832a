"""What a study costs on top of the trainings it runs, and what a second worker buys.

Four SB3 A2C trainings on CartPole-v1 (reward: the env reward plus an alive bonus, through
``rl.wrap``; one torch thread each), each followed by a final evaluation of 5 deterministic
episodes, timed three ways in one run:

  plain   a script that does exactly that, one run after another;
  study1  the same four runs as a ``rewardlab`` study with ``--workers 1`` (store, trainer,
          bookkeeping, statistics and report included);
  study2  the same study with 2 workers.

Reported: medians over ``--repeats`` repeats, the overhead ``study1 / plain − 1`` (target ≤ 2 %)
and the speed-up ``study1 / study2`` (target ≥ 1.7× on 2 free cores). Timing is not a test: these
machines are shared and noisy — run it on an otherwise idle machine.

Run: python benchmarks/study_overhead.py [--budget 20000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import gymnasium as gym

import rewardlab as rl

SEEDS = [0, 1, 2, 3]
REWARD = {"terms": {"task": {"type": "env_reward"}, "alive": {"type": "alive_bonus", "bonus": 0.1}}}


def plain(budget: int) -> float:
    """The four trainings as a plain script."""
    import torch
    from stable_baselines3 import A2C
    from stable_baselines3.common.vec_env import DummyVecEnv

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    for seed in SEEDS:
        reward = rl.reward_from_dict(REWARD)
        venv = rl.wrap(
            DummyVecEnv([lambda: gym.make("CartPole-v1")]), reward, learner_gamma=0.99, lint=False
        )
        model = A2C("MlpPolicy", venv, gamma=0.99, seed=seed, device="cpu")
        model.learn(budget)
        env = rl.wrap(gym.make("CartPole-v1"), reward, lint=False)
        for episode in range(5):
            obs, _ = env.reset(seed=seed * 1000 + episode)
            done = False
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, _, terminated, truncated, _ = env.step(int(action))
                done = terminated or truncated
    return time.perf_counter() - t0


def study(budget: int) -> rl.Study:
    return rl.Study(
        env="CartPole-v1",
        variants={"alive": REWARD},
        trainer="sb3",
        hyperparams={"algo": "A2C"},
        seeds=SEEDS,
        budget=budget,
        evaluation={"every": budget, "episodes": 5},
        true_metric="env_reward",
        gamma=0.99,
        verify=False,
    )


def studied(budget: int, workers: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        rl.run_study(study(budget), workers=workers, out=out, progress=False)
        return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=20_000, help="env steps per run")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    times: dict[str, list[float]] = {"plain": [], "study1": [], "study2": []}
    for _ in range(args.repeats):
        times["plain"].append(plain(args.budget))
        times["study1"].append(studied(args.budget, 1))
        times["study2"].append(studied(args.budget, 2))
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"4 runs of A2C on CartPole-v1, {args.budget} steps each; medians of {args.repeats}")
    for k, v in med.items():
        print(f"  {k:7s} {v:8.2f} s   (all: {', '.join(f'{x:.2f}' for x in times[k])})")
    print(f"overhead of a study over the plain script: {med['study1'] / med['plain'] - 1:+.1%}")
    print(f"speed-up of 2 workers over 1: {med['study1'] / med['study2']:.2f}x")


if __name__ == "__main__":
    main()
