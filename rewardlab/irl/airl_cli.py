"""``rewardlab irl --algo airl``: AIRL on a continuous-observation Gymnasium env, evaluated, saved.

Usage::

    rewardlab irl --algo airl --env Pendulum-v1 --demos demos.npz --out learned/ \\
        --gamma 0.9 --steps 49152

``--demos`` is a demo ``.npz`` (:class:`rewardlab.irl.TransitionDemos`) or a Minari dataset id or
directory. ``--ppo KEY=VALUE`` (repeatable) overrides the PPO table (``"ppo"`` trainer keys).
``--true-reward`` is ``env`` (the env's reward written over observations, known for Pendulum-v1
and MountainCarContinuous-v0), ``none``, or ``module:function`` computing ``R(s, a, s')`` on
batches; it is used for the sampled EPIC distance only (the returns are always the env's own).

``--out DIR`` receives ``reward.pt`` + ``reward.json`` (:func:`rewardlab.irl.load_airl_reward`)
and ``irl.json``: the config, the training history, ``evaluation`` (``expert_return``,
``random_return``, ``policy_return``, ``retrained_return`` — means — with their episode counts,
normalized scores and EPIC) and the files. Exit code 0, 2 on bad input.
"""

from __future__ import annotations

import argparse
from typing import Any

from rewardlab.errors import ConfigError
from rewardlab.jsonable import dumps

__all__ = ["KNOWN_TRUE_REWARDS", "run"]

_PROG = "rewardlab irl --algo airl"

#: ``--true-reward env``: the envs whose reward rewardlab can write as ``R(s, a, s')`` of
#: observations.
KNOWN_TRUE_REWARDS = {
    "Pendulum-v1": "rewardlab.irl.scripted_experts:pendulum_reward",
    "MountainCarContinuous-v0": "rewardlab.irl.scripted_experts:mountain_car_reward",
}


def _true_reward(spec: str, env: str) -> tuple[Any, str | None]:
    from rewardlab.cli_utils import resolve_cli_ref

    if spec == "none":
        return None, "--true-reward none"
    if spec == "env":
        ref = KNOWN_TRUE_REWARDS.get(env)
        if ref is None:
            return None, (
                f"no formula R(s, a, s') of {env}'s reward is known to rewardlab; pass "
                "--true-reward module:function for EPIC"
            )
        spec = ref
    if ":" not in spec:
        raise ConfigError(
            f"{_PROG}: --true-reward must be 'env', 'none' or 'module:function', got {spec!r}."
        )
    fn = resolve_cli_ref(spec, "--true-reward", _PROG)
    if not callable(fn):
        raise ConfigError(f"{_PROG}: --true-reward {spec} is not callable.")
    return fn, None


def run(args: argparse.Namespace) -> int:
    """Execute ``rewardlab irl --algo airl``."""
    from rewardlab.cli_utils import key_value_pairs
    from rewardlab.irl.adversarial import airl, load_demos
    from rewardlab.irl.airl_eval import evaluate_airl
    from rewardlab.irl.cli import out_dir

    out = out_dir(args.out)
    true_r, epic_note = _true_reward(args.true_reward, args.env)
    demos = load_demos(args.demos)
    ppo = key_value_pairs(args.ppo, "--ppo", _PROG)
    res = airl(
        args.env,
        demos,
        total_steps=args.steps,
        gamma=args.gamma,
        ppo=ppo,
        seed=args.seed,
    )
    ev = evaluate_airl(
        res,
        episodes=args.episodes,
        retrain_steps=args.steps if args.retrain_steps is None else args.retrain_steps,
        true_reward=true_r,
    )
    pt, js = res.save(out / "reward")
    summary = {
        "algo": "airl",
        "env": args.env,
        "demos": str(args.demos),
        "n_episodes": demos.n_episodes,
        "n_steps": len(demos),
        **res.to_dict(),
        "evaluation": {**ev.to_dict(), "epic_note": epic_note},
        "files": {"state_dict": str(pt), "architecture": str(js)},
    }
    (out / "irl.json").write_text(dumps(summary, indent=2))
    if args.json:
        print(dumps(summary, indent=2))
    else:
        print(
            f"AIRL on {args.env}: {len(demos)} demo steps in {demos.n_episodes} episodes, "
            f"{args.steps} env steps, {res.seconds:.1f} s"
        )
        print(ev.summary())
        if epic_note:
            print(f"  EPIC skipped: {epic_note}")
        print(f"  wrote {pt}, {js} and {out / 'irl.json'}")
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``--algo airl`` options."""
    g = p.add_argument_group("--algo airl")
    g.add_argument("--steps", type=int, default=100_000, help="AIRL env steps (100000)")
    g.add_argument("--retrain-steps", type=int, help="PPO steps of the retrained policy (--steps)")
    g.add_argument("--episodes", type=int, default=10, help="evaluation episodes (10)")
    g.add_argument("--seed", type=int, default=0, help="seed (0)")
    g.add_argument(
        "--ppo", action="append", metavar="KEY=VALUE",
        help="PPO hyperparameter (the 'ppo' trainer's keys), repeatable",
    )  # fmt: skip
