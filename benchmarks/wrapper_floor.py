"""Where the per-step time of ``wrapper_overhead.py``'s reward goes: the wrapper beside variants
that do less, in one run.

Each variant is a subclass of rewardlab's wrapper that keeps part of the step and drops the rest
(their numbers are not the reward's: they time, they do not check). Every variant steps its own
copy of the env with the same actions, interleaved chunk by chunk with the raw env and the full
wrapper in the same repeats (``wrapper_overhead.chunked_interleaved``: warm, one thread, the
garbage collector off during a repeat). Overheads are ``time(variant) / time(raw) − 1``.

Vector CartPole (8 and 256 envs):
  * ``rewardlab``: the full wrapper (the lean lane: checks, two Python layers, the kernel);
  * ``kernel, no checks``: the user's potential, the fused kernel on the real state, the info
    keys, and nothing else (no checks of the env's arrays, no layers);
  * ``no-op call``: the same with a compiled no-op of the kernel's 19 arguments instead of it;
  * ``potential only``: the env's step and the user's potential.
Single CartPole-v1:
  * ``rewardlab``: the full wrapper (``RewardPipeline.step_single``);
  * ``by hand``: one step of this reward written out with the library's scalar formulas
    (``shaping_reward1``, the cost table, ``ReturnScaling.step_one``) and the info keys, without
    the loop over terms or any check.

The difference between ``rewardlab`` and a variant is what the dropped part costs between two
CartPole steps (caches and branch predictors after the env's own Python make each piece cost
several times what it costs timed alone). It reads the pipeline's private state: a maintainer's
tool, updated with the pipeline.

Run: python benchmarks/wrapper_floor.py [--runs 3] [--repeats 5]
"""

from __future__ import annotations

from timing import pin_threads, thread_line

pin_threads(1)  # before numpy

import argparse  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import warnings  # noqa: E402
from typing import Any  # noqa: E402

import gymnasium as gym  # noqa: E402
import numba  # noqa: E402
import numpy as np  # noqa: E402
import wrapper_overhead as wo  # noqa: E402

import rewardlab as rl  # noqa: E402
from rewardlab.shaping.potential_shaping import shaping_reward1  # noqa: E402
from rewardlab.wrappers.gym_env import RewardEnv  # noqa: E402
from rewardlab.wrappers.vector_env import VectorRewardEnv  # noqa: E402

_F64 = np.dtype(np.float64)


@numba.njit(cache=True)
def _noop(out, a, b, c, d, e, f, g, h, i, j, k, mean, var, count, p, q, r, s):
    return 0, 0, 0, mean, var, count


class _Vector(VectorRewardEnv):
    """The kernel (or a no-op in its place) called straight from the wrapper."""

    kernel = True  # False: the no-op

    def step(self, actions: Any) -> Any:
        obs, env_reward, terminated, truncated, info = self.env.step(actions)
        pipe = self.pipeline
        fs = pipe._fused
        phi = wo.pole_angle_potential(obs).astype(_F64)
        out = np.empty(fs._out_shape)
        done = np.empty(fs._n_shape, dtype=bool)
        g, mean, var, count, flags = fs._norm_state(2)
        call = fs._kernel if self.kernel else _noop
        state = (pipe._t, pipe._sums, g, mean, var, count, flags, fs._phi, fs._ok)
        status, n_done, _, mean, var, count = call(
            out, env_reward, phi, actions, terminated, truncated, self._autoreset, done, *state,
            fs._iplan, fs._fplan,
        )  # fmt: skip
        if status:  # Φ(s_t) missing after a reset: the lane fills it (once per reset)
            lean = pipe.step_vector(
                self._obs, actions, obs, env_reward, terminated, truncated, info, self._track
            )
            self._obs = obs
            return obs, lean[0], terminated, truncated, info
        fs._norm.commit_stats(mean, var, count)
        k = fs._k_terms
        info["reward_terms"] = dict(zip(fs._names, out, strict=False))
        info["reward_env"] = out[k + 4]
        info["reward_raw"] = out[k]
        if n_done:
            info["episode_reward_terms"] = dict(zip(fs._names, out[k + 5 :], strict=True))
            info["_episode_reward_terms"] = done
        self._obs = obs
        return obs, out[k + 1], terminated, truncated, info


class _NoOp(_Vector):
    kernel = False


class _PotentialOnly(VectorRewardEnv):
    def step(self, actions: Any) -> Any:
        out = self.env.step(actions)
        wo.pole_angle_potential(out[0])
        return out


class _ByHand(RewardEnv):
    """One step of the benchmark's reward, written out (no term loop, no checks)."""

    def step(self, action: Any) -> Any:
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        terminated, truncated, env_reward = bool(terminated), bool(truncated), float(env_reward)
        phi1 = wo.pole_angle_potential(obs[None]).astype(_F64).item()
        f = shaping_reward1(self._phi, phi1, terminated, 0.99)
        c = self._costs[action]
        raw = env_reward + f + c
        if not math.isfinite(raw):
            raise ValueError(raw)
        reward = self._norm.step_one(raw, terminated, truncated, True)
        s = self._sums
        self._sums = [s[0] + env_reward, s[1] + f, s[2] + c]
        self._phi = phi1
        info["reward_terms"] = {"task": env_reward, "shaping": f, "effort": c}
        info["reward_env"] = env_reward
        info["reward_raw"] = raw
        if terminated or truncated:
            names = ("task", "shaping", "effort")
            info["episode_reward_terms"] = dict(zip(names, self._sums, strict=True))
            self._sums, self._phi = [0.0, 0.0, 0.0], 0.0
        return obs, reward, terminated, truncated, info

    def reset(self, **kwargs: Any) -> Any:
        obs, info = super().reset(**kwargs)
        self._phi = wo.pole_angle_potential(obs[None]).astype(_F64).item()
        self._sums = [0.0, 0.0, 0.0]
        self._norm = self.pipeline.normalizer
        self._costs = self.pipeline.reward["effort"].action_table().tolist()
        return obs, info


def _wrapped(cls: type, env: Any) -> Any:
    e = cls(env, wo.reward(), normalize=rl.ReturnScaling(gamma=0.99), learner_gamma=0.99)
    return e


VECTOR: dict[str, type | None] = {
    "raw": None,
    "rewardlab": VectorRewardEnv,
    "kernel, no checks": _Vector,
    "no-op call": _NoOp,
    "potential only": _PotentialOnly,
}
SINGLE: dict[str, type | None] = {"raw": None, "rewardlab": RewardEnv, "by hand": _ByHand}


def one_run(repeats: int, rng: np.random.Generator) -> dict[tuple[str, str], float]:
    """µs per step call of every (setting, variant), medians of ``repeats`` interleaved."""
    out = {}
    actions: Any = rng.integers(0, 2, size=10000).tolist()
    envs: dict[str, Any] = {}
    for name, cls in SINGLE.items():
        env = gym.make("CartPole-v1")
        envs[name] = env if cls is None else _wrapped(cls, env)
    med = wo.chunked_interleaved(envs, wo.single_chunk, actions, repeats, width=500)
    for name in SINGLE:
        out[("single CartPole-v1", name)] = med[name] / len(actions) * 1e6
    for n, steps in ((8, 2000), (256, 500)):
        actions = rng.integers(0, 2, size=(steps, n))
        envs = {}
        for name, cls in VECTOR.items():
            venv = wo.make_vector("raw", n)
            envs[name] = venv if cls is None else _wrapped(cls, venv)
            if cls is not None:
                envs[name].pipeline.uses_fused_step  # noqa: B018 (builds the kernel's plan)
        med = wo.chunked_interleaved(envs, wo.vector_chunk, actions, repeats, width=4000 // n)
        for name in VECTOR:
            out[(f"vector CartPole, {n} envs", name)] = med[name] / steps * 1e6
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="whole runs; the table gives medians")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    warnings.simplefilter("ignore")
    rng = np.random.default_rng(0)
    runs = [one_run(args.repeats, rng) for _ in range(args.runs)]
    print(thread_line() + f"; warm; {args.runs} runs of {args.repeats} interleaved repeats")
    header = f"{'setting':28s} {'variant':20s} {'µs/step':>9s} {'added µs':>9s} {'overhead':>9s}"
    print(header + "  per run")
    labels = list(dict.fromkeys(label for label, _ in runs[0]))
    for label in labels:
        raw = statistics.median(r[(label, "raw")] for r in runs)
        names = [name for lab, name in runs[0] if lab == label]
        for name in names:
            t = statistics.median(r[(label, name)] for r in runs)
            per = ", ".join(f"{r[(label, name)] / r[(label, 'raw')] - 1:+.0%}" for r in runs)
            print(f"{label:28s} {name:20s} {t:9.2f} {t - raw:9.2f} {t / raw - 1:+9.1%}  {per}")


if __name__ == "__main__":
    main()
