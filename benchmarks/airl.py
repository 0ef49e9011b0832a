"""rewardlab's AIRL against `imitation`'s AIRL: same demos, same PPO budget and settings.

Tasks: Pendulum-v1 (20 episodes of a scripted energy swing-up + PD balance expert,
:func:`rewardlab.irl.scripted_experts.pendulum_expert`) and MountainCarContinuous-v0 (20 episodes
of ``a = sign(velocity)``; episodes end at the goal, recorded as terminations). Both learners get
the same transitions, a state-only reward net ``g`` and a potential net ``h`` (ReLU MLPs 32-32;
imitation's ``BasicShapedRewardNet(use_action=False)`` with its ``RunningNorm`` input layer,
rewardlab's fixed demo standardization), the same discriminator schedule (per PPO rollout of
4 × 1024 steps: 64 Adam steps at 1e-3 on 256 expert + 256 learner transitions), and PPO with the
same hyperparameters (rl-zoo3's Pendulum table, no gSDE; rewardlab's batched ``ppo`` engine, SB3
``PPO`` for imitation) for the same env steps. rewardlab's policy reward is the paper's
``f − log π``; imitation's AIRL trains its generator on ``f`` (its ``reward_train``).

Measured the same way on both sides: the AIRL training wall time and process CPU time
(``airl(...)`` vs ``AIRL.train(...)``, one torch thread each, imports and demo loading not
timed; on a shared machine the CPU time is the steadier of the two); then a fresh PPO
(new seed, same settings, same steps, rewards return-scaled — ``rl.ReturnScaling`` vs SB3
``VecNormalize(norm_obs=False)``) trained on each side's frozen learned ``g`` alone, and the true
return of 10 deterministic episodes (reset seeds 10000…) of AIRL's own policy and of the
retrained one. Normalized ``(learner − random)/(expert − random)``, expert = the demos' mean
return, random = 10 uniform-random episodes. One seed per side (seed 0): each number is one run.

``imitation`` pins Gymnasium 0.29 and SB3 2.2, so it runs in its own venv
(``~/.cache/rewardlab-bench/imitation-venv``, created as ``benchmarks/irl.py`` does: ``pip install
torch==2.13.0`` first, then ``imitation``) as a subprocess that reports JSON. Timing is not a test:
the machine is shared and noisy; both sides run in the same invocation, one after the other.

Run: python benchmarks/airl.py [--steps 49152] [--tasks Pendulum-v1,MountainCarContinuous-v0]
     [--json results.json] [--skip-imitation]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402

import rewardlab as rl  # noqa: E402
from rewardlab.irl import scripted_experts as se  # noqa: E402

WORKER = r"""
import json, sys, time
import numpy as np
import torch as th
import gymnasium as gym
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize
from imitation.algorithms.adversarial.airl import AIRL
from imitation.data.types import Trajectory
from imitation.data.wrappers import RolloutInfoWrapper
from imitation.rewards.reward_nets import BasicShapedRewardNet
from imitation.rewards.reward_wrapper import RewardVecEnvWrapper
from imitation.util.networks import RunningNorm

th.set_num_threads(1)
spec = json.loads(sys.argv[1])
d = np.load(spec["demos"])
obs, nxt, act, lens, term = (d["observations"], d["next_observations"], d["actions"],
                             d["lengths"], d["terminations"])
trajs, start = [], 0
for ln in lens:
    sl = slice(start, start + ln)
    o = np.concatenate([obs[sl], nxt[start + ln - 1][None]]).astype(np.float32)
    trajs.append(Trajectory(obs=o, acts=act[sl].astype(np.float32), infos=None,
                            terminal=bool(term[start + ln - 1])))
    start += ln
hp = spec["ppo"]

def make_venv(seed):
    venv = DummyVecEnv([lambda: RolloutInfoWrapper(gym.make(spec["env"]))
                        for _ in range(hp["n_envs"])])
    venv.seed(seed)
    return venv

def ppo(env, seed):
    return PPO("MlpPolicy", env, n_steps=hp["n_steps"], batch_size=hp["batch_size"],
               n_epochs=hp["n_epochs"], learning_rate=hp["learning_rate"],
               gae_lambda=hp["gae_lambda"], clip_range=hp["clip_range"], ent_coef=0.0,
               gamma=spec["gamma"], seed=seed, device="cpu", verbose=0)

def evaluate(model):
    rets = []
    for i in range(spec["episodes"]):
        env = gym.make(spec["env"])
        o, _ = env.reset(seed=10000 + i)
        total, done = 0.0, False
        while not done:
            a, _ = model.predict(o, deterministic=True)
            o, r, te, tr, _ = env.step(a)
            total += float(r)
            done = te or tr
        rets.append(total)
        env.close()
    return rets

venv = make_venv(0)
learner = ppo(venv, 0)
net = BasicShapedRewardNet(venv.observation_space, venv.action_space, use_action=False,
                           reward_hid_sizes=(32, 32), potential_hid_sizes=(32, 32),
                           discount_factor=spec["gamma"], normalize_input_layer=RunningNorm)
trainer = AIRL(demonstrations=trajs, demo_batch_size=256, venv=venv, gen_algo=learner,
               reward_net=net, n_disc_updates_per_round=64,
               disc_opt_kwargs={"lr": spec["disc_lr"]}, allow_variable_horizon=True,
               init_tensorboard=False)
t0, c0 = time.perf_counter(), time.process_time()
trainer.train(spec["steps"])
airl_s, airl_cpu = time.perf_counter() - t0, time.process_time() - c0
policy = evaluate(learner)
g = trainer.reward_test
g.eval()
t0 = time.perf_counter()
env2 = VecNormalize(RewardVecEnvWrapper(make_venv(1), g.predict_processed), norm_obs=False,
                    gamma=spec["gamma"])
fresh = ppo(env2, 1)
fresh.learn(spec["steps"])
retrain_s = time.perf_counter() - t0
import imitation, gymnasium, stable_baselines3
print(json.dumps({"airl_seconds": airl_s, "airl_cpu_seconds": airl_cpu, "policy": policy,
                  "retrained": evaluate(fresh),
                  "retrain_seconds": retrain_s, "steps_done": int(learner.num_timesteps),
                  "versions": {"imitation": imitation.__version__, "torch": th.__version__,
                               "gymnasium": gymnasium.__version__,
                               "stable_baselines3": stable_baselines3.__version__}}))
"""

TASKS = {
    "Pendulum-v1": (se.pendulum_expert, se.pendulum_reward, 0.9),
    "MountainCarContinuous-v0": (se.mountain_car_expert, se.mountain_car_reward, 0.99),
}
PPO = dict(rl.irl.AIRLConfig().ppo_config().__dict__)


def ensure_imitation(cache: Path) -> Path:
    """The imitation venv's python (created by ``benchmarks/irl.py``'s recipe when missing)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from irl import ensure_imitation as ensure  # benchmarks/irl.py

    return Path(ensure(cache))


def run_rewardlab(env_id: str, demos: Any, steps: int, episodes: int) -> dict[str, Any]:
    import torch

    torch.set_num_threads(1)
    _, true_r, gamma = TASKS[env_id]
    c0 = time.process_time()
    res = rl.irl.airl(env_id, demos, total_steps=steps, gamma=gamma, seed=0)
    cpu = time.process_time() - c0
    ev = rl.irl.evaluate_airl(res, episodes=episodes, retrain_steps=steps, true_reward=true_r)
    return {
        "airl_seconds": res.seconds,
        "airl_cpu_seconds": cpu,
        "evaluation": ev.to_dict(),
        "history": res.history,
    }


def run_imitation(py: Path, env_id: str, demo_file: Path, steps: int, episodes: int) -> dict:
    hp = {
        k: PPO[k]
        for k in (
            "n_envs",
            "n_steps",
            "batch_size",
            "n_epochs",
            "learning_rate",
            "gae_lambda",
            "clip_range",
        )
    }
    spec = {
        "env": env_id,
        "demos": str(demo_file),
        "steps": steps,
        "episodes": episodes,
        "gamma": TASKS[env_id][2],
        "ppo": hp,
        "disc_lr": 1e-3,
    }
    out = subprocess.run([str(py), "-c", WORKER, json.dumps(spec)], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"imitation worker failed:\n{out.stderr[-4000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def norm(x: float, expert: float, random: float) -> float:
    return rl.irl.airl_eval.normalized_return(x, expert, random)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=49_152, help="AIRL and retrain env steps")
    ap.add_argument("--tasks", default=",".join(TASKS))
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--demos", type=int, default=20, help="expert episodes")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--skip-imitation", action="store_true")
    ap.add_argument("--cache-dir", type=Path, default=Path.home() / ".cache" / "rewardlab-bench")
    args = ap.parse_args()
    py = None if args.skip_imitation else ensure_imitation(args.cache_dir)
    results: dict[str, Any] = {
        "steps": args.steps,
        "ppo": {k: v for k, v in PPO.items() if k != "net_arch"},
        "tasks": {},
    }
    tmp = Path(tempfile.mkdtemp(prefix="rewardlab-airl-bench-"))
    for env_id in args.tasks.split(","):
        expert = TASKS[env_id][0]
        demos = rl.irl.record_demos(env_id, expert, args.demos, seed=0)
        demo_file = demos.save(tmp / f"{env_id}.npz")
        t0 = time.perf_counter()
        ours = run_rewardlab(env_id, demos, args.steps, args.episodes)
        print(f"[{env_id}] rewardlab done in {time.perf_counter() - t0:.0f} s", flush=True)
        task: dict[str, Any] = {"rewardlab": ours}
        if py is not None:
            t0 = time.perf_counter()
            task["imitation"] = run_imitation(py, env_id, demo_file, args.steps, args.episodes)
            print(f"[{env_id}] imitation done in {time.perf_counter() - t0:.0f} s", flush=True)
        results["tasks"][env_id] = task
        if args.json:  # after every task: a cut-short run keeps what it measured
            args.json.write_text(json.dumps(results, indent=2, default=float))
    print()
    print(
        f"AIRL, {args.steps} env steps each side (then a fresh PPO retrained {args.steps} steps "
        f"on the frozen g); true returns over {args.episodes} deterministic episodes"
    )
    head = (
        "| task | expert | random | side | AIRL wall s | AIRL CPU s | AIRL policy (norm.) | "
        "retrained on g (norm.) | EPIC(g, true) |"
    )
    print(head)
    print("|" + "---|" * 9)
    for env_id, task in results["tasks"].items():
        ev = task["rewardlab"]["evaluation"]
        e, r = ev["expert_return"], ev["random_return"]
        secs = task["rewardlab"]["airl_seconds"]
        cpu = task["rewardlab"]["airl_cpu_seconds"]
        print(
            f"| {env_id} | {e:.1f} | {r:.1f} | rewardlab | {secs:.0f} | {cpu:.0f}"
            f" | {ev['policy_return']:.1f} ({ev['policy_normalized']:.2f}) | "
            f"{ev['retrained_return']:.1f} ({ev['retrained_normalized']:.2f}) | "
            f"{ev['epic']:.3f} [{ev['epic_interval'][0]:.3f}, {ev['epic_interval'][1]:.3f}] |"
        )
        if "imitation" in task:
            im = task["imitation"]
            p, q = float(np.mean(im["policy"])), float(np.mean(im["retrained"]))
            im["policy_normalized"], im["retrained_normalized"] = norm(p, e, r), norm(q, e, r)
            ratio = task["rewardlab"]["airl_seconds"] / im["airl_seconds"]
            cpu_ratio = task["rewardlab"]["airl_cpu_seconds"] / im["airl_cpu_seconds"]
            task["wall_ratio"], task["cpu_ratio"] = ratio, cpu_ratio
            print(
                f"| {env_id} | | | imitation | {im['airl_seconds']:.0f} | "
                f"{im['airl_cpu_seconds']:.0f} | {p:.1f} "
                f"({im['policy_normalized']:.2f}) | {q:.1f} ({im['retrained_normalized']:.2f}) "
                f"| — |"
            )
            print(f"|   | | | rewardlab / imitation | {ratio:.2f}× | {cpu_ratio:.2f}× | | | |")
    if "imitation" in next(iter(results["tasks"].values())):
        results["versions"] = next(iter(results["tasks"].values()))["imitation"]["versions"]
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=float))
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
