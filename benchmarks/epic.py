"""Benchmark: sample-based EPIC distance, 4,096 coverage samples × 4,096 mean samples.

Rewards are vectorized callables on a 2-D point-navigation task: ``R(s, a, s') = −‖s' − g‖ −
0.1‖a‖²``, the same reward rescaled and shaped with ``Φ(s) = −‖s − g‖₁`` (distance 0), and a
squared-distance reward (distance > 0). rewardlab's estimator evaluates each reward on
``2 × 4,096 × 4,096`` transitions in chunks; the baseline measured in the same run is the direct
loop that calls the reward once per canonicalization state. Target: under 2 s.

Fair by construction (``benchmarks/timing.py``): the three timed sides (rewardlab with and
without its bootstrap, the baseline) run interleaved in the same repeats, with BLAS/OpenMP pinned
to one thread for all of them. Every call is timed end to end (sampling, reward evaluation,
canonicalization; rewardlab's bootstrap where stated); there is nothing to compile, and one
untimed call of each side first keeps page faults and allocator warm-up out of the medians.

Run: ``python benchmarks/epic.py``. A script, not a test.
"""

from __future__ import annotations

from timing import interleaved, medians, pin_threads, thread_line

pin_threads(1)  # before numpy: every side on one BLAS/OpenMP thread

import argparse  # noqa: E402
from collections.abc import Callable  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

from rewardlab.epic import EpicEstimate, epic_distance, pearson_distance  # noqa: E402

GAMMA = 0.99
N, M = 4096, 4096
GOAL = np.array([1.0, -2.0])


def r_dist(s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> np.ndarray:
    return -np.hypot(s2[:, 0] - GOAL[0], s2[:, 1] - GOAL[1]) - 0.1 * (a[:, 0] ** 2 + a[:, 1] ** 2)


def phi(x: np.ndarray) -> np.ndarray:
    return -np.abs(x[:, 0] - GOAL[0]) - np.abs(x[:, 1] - GOAL[1])


def r_shaped(s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> np.ndarray:
    return 2.5 * r_dist(s, a, s2) + GAMMA * phi(s2) - phi(s)


def r_square(s: np.ndarray, a: np.ndarray, s2: np.ndarray) -> np.ndarray:
    return -((s2[:, 0] - GOAL[0]) ** 2 + (s2[:, 1] - GOAL[1]) ** 2)


def states(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-5.0, 5.0, size=(n, 2))


def actions(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, size=(n, 2))


Reward = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def baseline(r1: Reward, r2: Reward, seed: int = 0) -> float:
    """Direct loop: one reward call of M transitions per canonicalization state (same samples)."""
    rng = np.random.default_rng(seed)
    s, a, s2 = states(N, rng), actions(N, rng), states(N, rng)
    mean_a, mean_s = actions(M, rng), states(M, rng)

    def canon(r: Reward) -> np.ndarray:
        def m(x: np.ndarray) -> float:
            return float(np.mean(r(np.repeat(x[None, :], M, axis=0), mean_a, mean_s)))

        m_s = np.array([m(x) for x in s])
        m_s2 = np.array([m(x) for x in s2])
        return r(s, a, s2) + GAMMA * m_s2 - m_s

    return pearson_distance(canon(r1), canon(r2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    kw: dict[str, Any] = {
        "state_sampler": states,
        "action_sampler": actions,
        "n_samples": N,
        "n_mean_samples": M,
    }
    print(f"sample-based EPIC, {N:,} coverage samples x {M:,} mean samples, γ = {GAMMA}")
    print(thread_line() + f"; warm (one untimed call each), medians of {args.repeats}, interleaved")
    for name, other in (
        ("shaped + rescaled (equivalent)", r_shaped),
        ("squared distance", r_square),
    ):
        out: dict[str, object] = {}

        def ours(o: Reward = other, boot: int = 1000, out: dict = out) -> None:
            out[f"ours{boot}"] = epic_distance(r_dist, o, GAMMA, n_bootstrap=boot, **kw)

        def base(o: Reward = other, out: dict = out) -> None:
            out["base"] = baseline(r_dist, o)

        sides = {
            "rewardlab": ours,
            "rewardlab, no bootstrap": lambda ours=ours: ours(boot=0),
            "base": base,
        }
        med = medians(interleaved(sides, repeats=args.repeats, warmup=1))
        t_ours, t_nob, t_base = med["rewardlab"], med["rewardlab, no bootstrap"], med["base"]
        est, ref = out["ours1000"], out["base"]
        assert isinstance(est, EpicEstimate) and isinstance(ref, float)
        print(
            f"\nvs {name}: distance {est.distance:.6f}, 95% CI [{est.ci[0]:.6f}, {est.ci[1]:.6f}]"
        )
        print(
            f"  rewardlab: {t_ours:.3f} s (without the 1,000-resample bootstrap: "
            f"{t_nob:.3f} s); target 2 s -> {t_ours / 2.0:.2f} of the budget"
        )
        print(
            f"  baseline (one reward call per state, no bootstrap): {t_base:.3f} s -> rewardlab "
            f"is {t_base / t_ours:.1f}x faster with its bootstrap, {t_base / t_nob:.1f}x without; "
            f"|difference of the point estimates| = {abs(ref - est.distance):.2e}"
        )


if __name__ == "__main__":
    main()
