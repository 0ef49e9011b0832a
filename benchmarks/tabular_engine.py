"""Tabular Q-learning throughput: 64 seeds × 100,000 steps on FrozenLake 8×8 (slippery), one run.

The same algorithm everywhere — ε-greedy Q-learning (Watkins & Dayan, 1992) with greedy ties
broken at random, α = 0.1, γ = 0.99, ε linear from 1 to 0.05 over 50,000 steps, Q₀ = 0, the env's
200-step time limit — timed as

  (a) naive: a per-seed Python loop over the Gymnasium env (``env.step``). Timed on
      ``--naive-seeds`` seeds × ``--naive-steps`` steps and **extrapolated linearly** to
      64 × 100,000 steps (the cost per step does not depend on the seed or the step count);
  (b) numpy: one Python loop over steps, every operation vectorized across the 64 seeds;
  (c) rewardlab: ``QLearningBatch`` (the ``tabular_q`` engine), each timing in a **fresh
      process**, from building the model and reward table through training, so that importing
      numba, compiling or loading the kernels from the on-disk cache are included:
        c1  numba, no on-disk cache (an empty NUMBA_CACHE_DIR: compile time included)
        c2  numba, warm on-disk cache
        c3  numba, warm cache, ``threads=2`` (only with ≥ 2 CPUs)
        c4  numba, already compiled in this process (steady state, for reference)
        c5  rewardlab's numpy fallback (``engine="numpy"``), once

Medians over ``--repeats`` repeats; ratios are time(a or b) / time(c). Fair by construction
(``benchmarks/timing.py``): every variant runs once in each repeat, in an order that rotates
between repeats; BLAS/OpenMP are pinned to one thread for every process, and the baselines (a), (b)
are single-threaded, so they are compared only with one-thread rewardlab variants — c3 (2 threads)
is compared with c2, its one-thread twin. Warm or cold is in each variant's name: c1 includes
numba's import and compilation, c2/c3 its import and cache load, c4 none of these; (a), (b) are
plain Python/NumPy with nothing to warm. Timing is not a test: these machines are shared and
noisy. A sanity line shows that every variant learned (mean over seeds of max_a Q(s₀, a); the
random streams differ, so values agree only statistically).

Run: python benchmarks/tabular_engine.py [--repeats 3] [--naive-seeds 2] [--naive-steps 10000]
"""

from __future__ import annotations

from timing import pin_threads, thread_line

pin_threads(1)  # before numpy, and inherited by the child processes

import argparse  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

SEEDS, STEPS = 64, 100_000
ALPHA, GAMMA, EPS0, EPS1, DECAY, LIMIT = 0.1, 0.99, 1.0, 0.05, 50_000, 200


def epsilon(t: int) -> float:
    return EPS0 + min(1.0, t / DECAY) * (EPS1 - EPS0)


def naive(seeds: int, steps: int) -> tuple[float, float]:
    """(a): one seed at a time, stepping the Gymnasium env. Returns (seconds, mean max Q(s0))."""
    t0 = time.perf_counter()
    q0 = []
    for seed in range(seeds):
        env = gym.make("FrozenLake-v1", map_name="8x8")
        rng = np.random.default_rng(seed)
        q = np.zeros((64, 4))
        s, _ = env.reset(seed=seed)
        for t in range(steps):
            if rng.random() < epsilon(t):
                a = int(rng.integers(4))
            else:  # greedy, ties broken at random
                ties = np.flatnonzero(q[s] == q[s].max())
                a = int(ties[rng.integers(ties.size)])
            s2, r, terminated, truncated, _ = env.step(a)
            target = r if terminated else r + GAMMA * q[s2].max()
            q[s, a] += ALPHA * (target - q[s, a])
            s = env.reset()[0] if terminated or truncated else s2
        q0.append(q[0].max())
    return time.perf_counter() - t0, float(np.mean(q0))


def vectorized(seeds: int, steps: int) -> tuple[float, float]:
    """(b): one loop over steps, vectorized across seeds with numpy."""
    env = gym.make("FrozenLake-v1", map_name="8x8")
    n_s, n_a = 64, 4
    cum, rew, terminal = np.zeros((n_s, n_a, n_s)), np.zeros((n_s, n_a, n_s)), np.zeros(n_s, bool)
    for s in range(n_s):
        for a in range(n_a):
            for p, s2, r, done in env.unwrapped.P[s][a]:
                cum[s, a, s2] += p
                rew[s, a, s2] = r
                terminal[s2] |= done
    cum = np.cumsum(cum, axis=2).reshape(n_s * n_a, n_s)
    cum[:, -1] = 1.0
    rew = rew.reshape(n_s * n_a, n_s)
    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    q = np.zeros((seeds, n_s, n_a))
    qf = q.reshape(seeds, n_s * n_a)
    idx = np.arange(seeds)
    s = np.zeros(seeds, dtype=np.int64)
    ep_t = np.zeros(seeds, dtype=np.int64)
    for t in range(steps):
        u = rng.random((3, seeds))
        qs = q[idx, s]
        ties = qs == qs.max(axis=1)[:, None]  # greedy, ties broken at random by u[1]
        k = (u[1] * ties.sum(axis=1)).astype(np.int64)
        greedy = np.argmax(ties & (np.cumsum(ties, axis=1) == (k + 1)[:, None]), axis=1)
        a = np.where(u[0] < epsilon(t), (u[1] * n_a).astype(np.int64), greedy)
        sa = s * n_a + a
        s2 = (cum[sa] > u[2][:, None]).argmax(axis=1)
        term = terminal[s2]
        target = rew[sa, s2] + GAMMA * np.where(term, 0.0, q[idx, s2].max(axis=1))
        old = qf[idx, sa]
        qf[idx, sa] = old + ALPHA * (target - old)
        ep_t += 1
        done = term | (ep_t >= LIMIT)
        s = np.where(done, 0, s2)
        ep_t[done] = 0
    return time.perf_counter() - t0, float(q[:, 0].max(axis=1).mean())


def engine(seeds: int, steps: int, name: str, threads: int) -> tuple[float, float]:
    """(c): rewardlab's engine, timed from model building through training."""
    import rewardlab as rl
    from rewardlab.study import EnvSpec
    from rewardlab.study.trainers.tabular import run_keys
    from rewardlab.study.trainers.tabular_engine import QLearningBatch
    from rewardlab.study.trainers.tabular_model import TabularModel, tabulate_reward

    t0 = time.perf_counter()
    model = TabularModel.from_env_spec(
        EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "8x8"}), GAMMA
    )
    table = tabulate_reward(rl.Reward({"task": rl.terms.EnvReward()}), model, None, "benchmark")
    keys, _ = run_keys("benchmark", list(range(seeds)))
    batch = QLearningBatch(
        model,
        [table],
        np.zeros(seeds, np.int64),
        keys,
        budget=steps,
        gamma=GAMMA,
        learning_rate=ALPHA,
        epsilon=(EPS0, EPS1, DECAY),
        engine=name,
        threads=threads,
    )
    batch.advance(steps)
    return time.perf_counter() - t0, float(batch.q[:, 0].max(axis=1).mean())


def fresh_process(cache_dir: str, threads: int, name: str = "numba") -> tuple[float, float]:
    """Time :func:`engine` in a new interpreter (numba not yet imported)."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    cmd = [sys.executable, __file__, "--child", name, "--threads", str(threads)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    res = json.loads(out.strip().splitlines()[-1])
    return res["seconds"], res["q0"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--naive-seeds", type=int, default=2)
    parser.add_argument("--naive-steps", type=int, default=10_000)
    parser.add_argument("--child", choices=["numba", "numpy"], help=argparse.SUPPRESS)
    parser.add_argument("--threads", type=int, default=1, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        preloaded = "numba" in sys.modules
        seconds, q0 = engine(SEEDS, STEPS, args.child, args.threads)
        print(json.dumps({"seconds": seconds, "q0": q0, "numba_preloaded": preloaded}))
        return

    import numba

    print(
        f"{SEEDS} seeds × {STEPS:,} steps of Q-learning on FrozenLake 8x8 (slippery); numpy "
        f"{np.__version__}, numba {numba.__version__}, gymnasium {gym.__version__}, "
        f"{os.cpu_count()} CPUs; medians of {args.repeats}"
    )

    print(thread_line() + "; rewardlab threads=1 unless the variant says otherwise")
    scale = SEEDS * STEPS / (args.naive_seeds * args.naive_steps)
    results: dict[str, list[tuple[float, float]]] = {}
    with tempfile.TemporaryDirectory() as root:
        warm_dir = os.path.join(root, "warm")
        fresh_process(warm_dir, 1)  # fills the on-disk cache (untimed)
        engine(SEEDS, 10, "numba", 1)  # compiles in this process for c4 (untimed)
        cold = iter(range(10**6))

        def naive_scaled() -> tuple[float, float]:
            sec, q0 = naive(args.naive_seeds, args.naive_steps)
            return sec * scale, q0

        sides: dict[str, Callable[[], tuple[float, float]]] = {
            "a  naive per-seed loop (extrapolated)": naive_scaled,
            "b  numpy, vectorized across seeds": lambda: vectorized(SEEDS, STEPS),
            "c1 rewardlab numba, no disk cache": lambda: fresh_process(
                os.path.join(root, f"empty{next(cold)}"), 1
            ),
            "c2 rewardlab numba, warm disk cache": lambda: fresh_process(warm_dir, 1),
            "c4 rewardlab numba, compiled in-process": lambda: engine(SEEDS, STEPS, "numba", 1),
        }
        if (os.cpu_count() or 1) >= 2:
            sides["c3 rewardlab numba, warm cache, threads=2"] = lambda: fresh_process(warm_dir, 2)
        names = list(sides)
        for k in range(args.repeats):  # interleaved: every side once per repeat, rotating
            for name in names[k % len(names) :] + names[: k % len(names)]:
                results.setdefault(name, []).append(sides[name]())
        once = fresh_process(warm_dir, 1, "numpy")
    order = sorted(results, key=lambda n: n[:2])
    rows = {n: (statistics.median(r[0] for r in results[n]), results[n][0][1]) for n in order}
    rows["c5 rewardlab numpy fallback (1 run)"] = once
    ta = rows["a  naive per-seed loop (extrapolated)"][0]
    tb = rows["b  numpy, vectorized across seeds"][0]
    print(f"(a) measured on {args.naive_seeds} seeds × {args.naive_steps:,} steps, × {scale:g}")
    print(f"{'variant':44s} {'seconds':>9s} {'a/this':>8s} {'b/this':>8s} {'mean max Q(s0)':>15s}")
    for name, (sec, q0) in rows.items():
        shown = "(subset)" if name.startswith("a ") else f"{q0:.4f}"
        if name.startswith("c3"):  # 2 threads: compared with its one-thread twin only
            c2 = rows["c2 rewardlab numba, warm disk cache"][0]
            print(f"{name:44s} {sec:9.3f} {'-':>8s} {'-':>8s} {shown:>15s}  {c2 / sec:.2f}x c2")
            continue
        print(f"{name:44s} {sec:9.3f} {ta / sec:8.1f} {tb / sec:8.1f} {shown:>15s}")


if __name__ == "__main__":
    main()
