"""rewardlab's MCE IRL against the `imitation` library's ``mce_irl``, same MDPs, same iterations.

Two problems: a small grid (4 × 7 = 28 states, 4 actions, slip 0.1, horizon 8) and a random MDP
(200 states, 4 actions, 5 successors per (s, a), horizon 50); random state rewards (seeded),
uniform start distributions, one-hot state features,
γ = 1, no terminal states (``imitation`` has none). The expert is the soft-optimal policy of a
known reward and both learners get its exact occupancy, each in its own convention
(``imitation`` adds the final row ``D[H]`` to the occupancy; rewardlab does not, see
:mod:`rewardlab.irl.forward`). Both run Adam with the same step size from a zero reward for the
same number of iterations; time per iteration (a whole call — setup included — divided by its
iterations, on both sides) is the median over repeats. The final gap of each
is measured the same way, with rewardlab's exact forward passes: ``max_s |D_π(s) − D_E(s)|`` of
the learned reward's soft-optimal policy against the expert (``Σ_{t<H}`` discounted occupancy).
rewardlab's L-BFGS is timed too, to the convergence rule or to the gap that ``imitation`` reached.

``imitation`` pins old Gymnasium and SB3, so it is installed in a separate virtual environment
(``--cache-dir``, default ``~/.cache/rewardlab-bench/imitation-venv``): ``pip install
torch==2.13.0`` first (the CPU wheel), then ``pip install imitation``; its part runs there as a
subprocess and reports timings as JSON. Fair by construction: the sides alternate in every repeat
(rewardlab, then one imitation worker, then the other order in the next repeat), threads are
limited to one on both sides, and every timed call is warm (each side runs a short untimed call
first in its process; interpreter start and imports are never timed). Timing is not a test: these
machines are shared and noisy.

Run: python benchmarks/irl.py [--repeats 5] [--json results.json] [--skip-imitation]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

import rewardlab as rl  # noqa: E402

WORKER = r"""
import json, sys, time
import numpy as np
import torch as th
from seals import base_envs
from imitation.algorithms import mce_irl
from imitation.rewards import reward_nets

th.set_num_threads(1)
spec = json.loads(sys.argv[1])
out = {}
for name, case in spec["cases"].items():
    data = np.load(case["file"])
    T, mu, r_true = data["T"], data["initial"], data["reward"]
    S = T.shape[0]
    env = base_envs.TabularModelPOMDP(
        transition_matrix=T, observation_matrix=np.eye(S, dtype=np.float32),
        reward_matrix=r_true, horizon=case["horizon"], initial_state_dist=mu)
    # the expert's occupancy in imitation's own convention (H+1 rows)
    _, demo = mce_irl.mce_occupancy_measures(env, reward=r_true, discount=1.0)

    def run(n):
        t0 = time.perf_counter()  # the whole call, as on rewardlab's side: setup included
        net = reward_nets.BasicRewardNet(env.observation_space, env.action_space,
                                         hid_sizes=[], use_action=False, use_done=False,
                                         use_next_state=False)
        with th.no_grad():
            for p in net.parameters():
                p.zero_()
        algo = mce_irl.MCEIRL(demo, env, net, rng=np.random.default_rng(0),
                              optimizer_kwargs={"lr": case["lr"]}, discount=1.0,
                              linf_eps=0.0, grad_l2_eps=0.0, log_interval=None)
        visits = algo.train(max_iter=n)
        dt = time.perf_counter() - t0
        obs = th.as_tensor(env.observation_matrix, dtype=net.dtype)
        with th.no_grad():
            r = mce_irl.squeeze_r(net(obs, None, None, None)).cpu().numpy()
        return dt, r, float(np.max(np.abs(visits - demo)))

    run(5)  # warm-up
    times, reward, own_gap = [], None, None
    for _ in range(spec["repeats"]):
        dt, reward, own_gap = run(case["iterations"])
        times.append(dt / case["iterations"])
    out[name] = {"per_iter_s": times, "reward": reward.tolist(), "own_gap": own_gap}
import imitation, gymnasium, stable_baselines3
out["versions"] = {"imitation": imitation.__version__, "torch": th.__version__,
                   "gymnasium": gymnasium.__version__,
                   "stable_baselines3": stable_baselines3.__version__}
print(json.dumps(out))
"""


def small_grid() -> tuple[rl.mdp.TabularMDP, np.ndarray, int]:
    # 4 × 7 cells, no walls, uniform start; a random state reward
    mdp = rl.mdp.gridworld(["......."] * 4, gamma=1.0, slip=0.1, terminal_cells="")
    return mdp, np.random.default_rng(0).normal(size=mdp.n_states), 8


def random_problem() -> tuple[rl.mdp.TabularMDP, np.ndarray, int]:
    mdp = rl.mdp.random_mdp(200, 4, 5, seed=0, gamma=1.0)
    return mdp, np.random.default_rng(1).normal(size=200), 50


# (builder, Adam iterations, Adam step size): the step sizes keep constant-step Adam from the
# late bursts it shows at larger steps, so both libraries end converged, not mid-oscillation
CASES = {
    "small grid (S=28, A=4, H=8)": (small_grid, 400, 0.05),
    "random MDP (S=200, A=4, k=5, H=50)": (random_problem, 200, 0.1),
}


def ensure_imitation(cache: Path) -> Path:
    """The venv's python, creating the venv and installing imitation when needed."""
    venv = cache / "imitation-venv"
    py = venv / "bin" / "python"
    probe = [str(py), "-c", "import imitation.algorithms.mce_irl, seals"]
    if py.exists() and subprocess.run(probe, capture_output=True).returncode == 0:
        return py
    cache.mkdir(parents=True, exist_ok=True)
    steps = [
        [sys.executable, "-m", "venv", str(venv)],
        [str(py), "-m", "pip", "install", "torch==2.13.0"],
        [str(py), "-m", "pip", "install", "imitation"],
    ]
    for cmd in steps:
        print("benchmark: $", " ".join(cmd), flush=True)
        res = subprocess.run(cmd, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(
                f"installing imitation failed at {' '.join(cmd)} (exit {res.returncode}):\n"
                f"{res.stdout[-2000:]}\n{res.stderr[-4000:]}"
            )
    if subprocess.run(probe, capture_output=True).returncode != 0:
        raise RuntimeError(f"imitation is installed in {venv} but does not import")
    return py


def common_gap(
    mdp: rl.mdp.TabularMDP, reward: np.ndarray, horizon: int, expert: np.ndarray
) -> float:
    """``max_s |D_π − D_E|`` of the soft-optimal policy of ``reward`` (rewardlab's exact passes)."""
    _, _, pi = rl.irl.soft_value_iteration(mdp, reward=np.asarray(reward, float), horizon=horizon)
    _, d = rl.irl.visitation(mdp, pi)
    return float(np.max(np.abs(d - expert)))


def time_rewardlab(
    mdp: Any, expert: np.ndarray, horizon: int, n: int, lr: float, repeats: int
) -> dict:
    def once() -> tuple[float, Any]:
        t0 = time.perf_counter()
        res = rl.irl.maxent(
            mdp,
            None,
            expert,
            horizon=horizon,
            optimizer="adam",
            learning_rate=lr,
            max_iter=n,
            occupancy_tol=0.0,
            grad_tol=0.0,
        )
        return (time.perf_counter() - t0) / n, res

    once()  # warm-up
    times, res = [], None
    for _ in range(repeats):
        dt, res = once()
        times.append(dt)
    assert res is not None and res.iterations == n
    return {"per_iter_s": times, "reward": res.reward, "own_gap": res.occupancy_gap}


def time_lbfgs(mdp: Any, expert: np.ndarray, horizon: int, target: float, repeats: int) -> dict:
    times, res = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = rl.irl.maxent(mdp, None, expert, horizon=horizon, occupancy_tol=target)
        times.append(time.perf_counter() - t0)
    assert res is not None
    return {
        "total_s": statistics.median(times),
        "iterations": res.iterations,
        "evaluations": res.evaluations,
        "gap": res.occupancy_gap,
        "converged": res.converged,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cache-dir", type=Path, default=Path.home() / ".cache" / "rewardlab-bench")
    ap.add_argument("--skip-imitation", action="store_true")
    ap.add_argument("--json", type=Path, help="also write the results to this file")
    args = ap.parse_args()

    problems: dict[str, Any] = {}
    tmp = Path(tempfile.mkdtemp(prefix="rewardlab-irl-bench-"))
    for name, (build, n_iter, lr) in CASES.items():
        mdp, reward, horizon = build()
        _, _, pi = rl.irl.soft_value_iteration(mdp, reward=reward, horizon=horizon)
        _, expert = rl.irl.visitation(mdp, pi)
        file = tmp / f"{len(problems)}.npz"
        np.savez(file, T=mdp.dense_transitions(), initial=mdp.initial, reward=reward)
        problems[name] = {
            "mdp": mdp,
            "horizon": horizon,
            "expert": expert,
            "n": n_iter,
            "lr": lr,
            "file": str(file),
        }

    results: dict[str, Any] = {"repeats": args.repeats}
    ours_times: dict[str, list[float]] = {k: [] for k in problems}
    last: dict[str, Any] = {}
    imitation: dict[str, Any] | None = None if args.skip_imitation else {}
    py = None if args.skip_imitation else ensure_imitation(args.cache_dir)
    spec = {
        "repeats": 1,
        "cases": {
            k: {"file": p["file"], "horizon": p["horizon"], "iterations": p["n"], "lr": p["lr"]}
            for k, p in problems.items()
        },
    }
    for rep in range(args.repeats):  # interleaved: the two sides alternate, order rotating
        for side in ("rewardlab", "imitation") if rep % 2 == 0 else ("imitation", "rewardlab"):
            if side == "rewardlab":
                for k, p in problems.items():
                    args_k = (p["mdp"], p["expert"], p["horizon"], p["n"], p["lr"])
                    last[k] = time_rewardlab(*args_k, 1)
                    ours_times[k] += last[k]["per_iter_s"]
            elif imitation is not None and py is not None:
                proc = subprocess.run(
                    [str(py), "-c", WORKER, json.dumps(spec)],
                    capture_output=True,
                    text=True,
                    env=dict(os.environ),
                )
                if proc.returncode != 0:
                    raise RuntimeError(f"the imitation worker failed:\n{proc.stderr[-4000:]}")
                got = json.loads(proc.stdout.strip().splitlines()[-1])
                results["imitation_versions"] = got.pop("versions")
                for k, v in got.items():
                    entry = imitation.setdefault(k, {"per_iter_s": []})
                    entry["per_iter_s"] += v["per_iter_s"]
                    entry.update(reward=v["reward"], own_gap=v["own_gap"])

    print(
        "\nMCE IRL, Adam (same step size per problem), zero init, same iterations; medians of "
        f"{args.repeats} interleaved repeats of each side, warm, one thread each"
    )
    header = (
        f"{'problem':<36} {'iters':>5} {'lr':>5} {'rewardlab':>12} {'imitation':>12} {'ratio':>7}"
    )
    print(header + f" {'gap rewardlab':>14} {'gap imitation':>14}")
    for name, p in problems.items():
        ours = statistics.median(ours_times[name])
        gap_ours = common_gap(p["mdp"], last[name]["reward"], p["horizon"], p["expert"])
        row: dict[str, Any] = {
            "iterations": p["n"],
            "learning_rate": p["lr"],
            "rewardlab_per_iter_s": ours,
            "rewardlab_gap": gap_ours,
            "rewardlab_own_gap": last[name]["own_gap"],
        }
        line = f"{name:<36} {p['n']:>5} {p['lr']:>5} {ours * 1e6:>10.0f}µs"
        target = gap_ours
        if imitation is not None:
            theirs = statistics.median(imitation[name]["per_iter_s"])
            gap_theirs = common_gap(
                p["mdp"], np.asarray(imitation[name]["reward"]), p["horizon"], p["expert"]
            )
            row.update(
                imitation_per_iter_s=theirs,
                ratio=theirs / ours,
                imitation_gap=gap_theirs,
                imitation_own_gap=imitation[name]["own_gap"],
            )
            line += f" {theirs * 1e6:>10.0f}µs {theirs / ours:>6.1f}×"
            target = gap_theirs
        else:
            line += f" {'-':>12} {'-':>7}"
        line += f" {gap_ours:>14.3g}"
        line += f" {row.get('imitation_gap', float('nan')):>14.3g}"
        print(line)
        row["lbfgs"] = time_lbfgs(p["mdp"], p["expert"], p["horizon"], max(target, 1e-4), 3)
        results[name] = row
    print("\nrewardlab L-BFGS to the gap imitation reached (or 1e-4):")
    for name in problems:
        lb = results[name]["lbfgs"]
        extra = ""
        if imitation is not None:
            total = results[name]["imitation_per_iter_s"] * problems[name]["n"]
            extra = f"; imitation's {problems[name]['n']} Adam iterations take {total:.3f} s"
        print(
            f"  {name:<36} {lb['iterations']:>4} iterations, {lb['total_s']:.4f} s, gap "
            f"{lb['gap']:.3g}{extra}"
        )
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=float))


if __name__ == "__main__":
    main()
