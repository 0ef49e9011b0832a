"""End to end: what rewardlab's reward pipeline costs an SB3 PPO training, as a user feels it.

SB3 PPO (``MlpPolicy``, default hyperparameters except ``n_steps=256``, so that a rollout is
2,048 transitions and a training of ``--steps`` = 20,000 env steps is 10 rollouts rather than
two of 16,384) on CartPole-v1 with 8 ``DummyVecEnv`` envs, trained two ways:

  plain      ``PPO("MlpPolicy", venv)`` on the env's own reward;
  rewardlab  the same on ``rl.wrap(venv, reward, normalize=rl.ReturnScaling(0.99))`` with the
             reward of ``benchmarks/wrapper_overhead.py`` (env reward + potential shaping +
             action cost, ReturnScaling, every info key).

Each timed call is a whole training: building the vector env (and the wrapper), the model and
``learn``. Fair by construction (``benchmarks/timing.py``): the two sides are interleaved in the
same repeats, torch and BLAS run on one thread on both sides, and both are warm (one untimed
short training of each first: imports, torch's first-call costs). Reported: medians and the
overhead ``rewardlab / plain − 1`` (target ≤ 3 %). On a busy machine the spread of whole
trainings can exceed the overhead, so the rewardlab side also measures directly the time spent in
its wrapper (``RewardVecEnv.step_wait`` minus the wrapped VecEnv's own ``step_wait``) and prints
its share of that training's wall time. Timing is not a test: machines are shared and noisy.

Run: python benchmarks/sb3_overhead.py [--repeats 3] [--steps 20000]
"""

from __future__ import annotations

from timing import interleaved, medians, pin_threads, thread_line

pin_threads(1)  # before numpy and torch

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from typing import Any  # noqa: E402

import torch  # noqa: E402
from stable_baselines3 import PPO  # noqa: E402
from stable_baselines3.common.env_util import make_vec_env  # noqa: E402
from wrapper_overhead import reward  # noqa: E402

import rewardlab as rl  # noqa: E402

N_ENVS = 8
N_STEPS = 256  # per env and rollout


INSIDE: list[tuple[float, float]] = []  # (seconds in rewardlab's wrapper, training seconds)


def timed_step_wait(fn: Any, acc: list[float]) -> Any:
    def step_wait() -> Any:
        t0 = time.perf_counter()
        out = fn()
        acc[0] += time.perf_counter() - t0
        return out

    return step_wait


def train(kind: str, steps: int, seed: int = 0) -> None:
    t0 = time.perf_counter()
    venv = make_vec_env("CartPole-v1", n_envs=N_ENVS, seed=seed)
    outer, inner = [0.0], [0.0]
    if kind == "rewardlab":
        norm = rl.ReturnScaling(gamma=0.99)
        wrapped = rl.wrap(venv, reward(), normalize=norm, learner_gamma=0.99)
        venv.step_wait = timed_step_wait(venv.step_wait, inner)  # type: ignore[method-assign]
        wrapped.step_wait = timed_step_wait(wrapped.step_wait, outer)  # type: ignore[method-assign]
        venv = wrapped
    model = PPO("MlpPolicy", venv, n_steps=N_STEPS, seed=seed, device="cpu", verbose=0)
    model.learn(total_timesteps=steps)
    venv.close()
    if kind == "rewardlab":
        INSIDE.append((outer[0] - inner[0], time.perf_counter() - t0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=20_000)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    torch.set_num_threads(1)
    for kind in ("plain", "rewardlab"):  # warm-up, untimed
        train(kind, N_STEPS * N_ENVS)
    INSIDE.clear()
    sides = {k: (lambda k=k: train(k, args.steps)) for k in ("plain", "rewardlab")}
    times = interleaved(sides, repeats=args.repeats, warmup=0)
    med = medians(times)
    print(
        f"SB3 PPO, CartPole-v1, {N_ENVS} DummyVecEnv envs, {args.steps:,} steps per training; "
        f"warm; medians of {args.repeats} interleaved repeats"
    )
    print(thread_line() + f"; torch threads {torch.get_num_threads()}")
    for k, v in med.items():
        print(f"  {k:10s} {v:8.2f} s   (all: {', '.join(f'{x:.2f}' for x in times[k])})")
    print(f"overhead of the rewardlab pipeline: {med['rewardlab'] / med['plain'] - 1:+.1%}")
    shares = sorted(inside / total for inside, total in INSIDE)
    inside = sorted(i for i, _ in INSIDE)
    print(
        f"time inside rewardlab's wrapper, measured directly: median {inside[len(inside) // 2]:.3f}"
        f" s per training, {shares[len(shares) // 2]:.2%} of its wall time "
        f"(all: {', '.join(f'{x:.2%}' for x in shares)})"
    )


if __name__ == "__main__":
    main()
