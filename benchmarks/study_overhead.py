"""What a study costs on top of the trainings it runs, and what a second worker buys.

Four SB3 A2C trainings on CartPole-v1 (reward: the env reward plus an alive bonus, through
``rl.wrap``; one torch thread each), each followed by a final evaluation of 5 deterministic
episodes, timed three ways in one run:

  plain   a script that does exactly that, one run after another;
  study1  the same four runs as a ``rewardlab`` study with ``--workers 1`` (store, trainer,
          bookkeeping, statistics and report included);
  study2  the same study with 2 workers.

Fair by construction (``benchmarks/timing.py``): the three sides run interleaved in every repeat
(order rotating), every training uses one torch thread and one BLAS thread (study2 runs two such
processes at once: that is the speed-up it measures), and every side is timed cold per call —
each includes building its envs and models, the studies also their store, worker start and
report; imports are done once beforehand and not timed.

Reported: medians over ``--repeats`` repeats, the overhead ``study1 / plain − 1`` (target ≤ 2 %)
and the speed-up ``study1 / study2`` (target ≥ 1.7× on 2 free cores). Timing is not a test: these
machines are shared and noisy — run it on an otherwise idle machine.

Run: python benchmarks/study_overhead.py [--budget 20000] [--repeats 3]
"""

from __future__ import annotations

from timing import pin_threads, thread_line

pin_threads(1)  # before numpy and torch; inherited by the study's worker processes

import argparse  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402

import gymnasium as gym  # noqa: E402

import rewardlab as rl  # noqa: E402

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
    sides = {
        "plain": lambda: plain(args.budget),
        "study1": lambda: studied(args.budget, 1),
        "study2": lambda: studied(args.budget, 2),
    }
    times: dict[str, list[float]] = {k: [] for k in sides}
    names = list(sides)
    for k in range(args.repeats):  # interleaved, order rotating; each side times itself
        for name in names[k % len(names) :] + names[: k % len(names)]:
            times[name].append(sides[name]())
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"4 runs of A2C on CartPole-v1, {args.budget} steps each; medians of {args.repeats}")
    print(thread_line() + "; torch threads 1 per training")
    for k, v in med.items():
        print(f"  {k:7s} {v:8.2f} s   (all: {', '.join(f'{x:.2f}' for x in times[k])})")
    print(f"overhead of a study over the plain script: {med['study1'] / med['plain'] - 1:+.1%}")
    print(f"speed-up of 2 workers over 1: {med['study1'] / med['study2']:.2f}x")


if __name__ == "__main__":
    main()
