"""``rewardlab rollout``: the study report's animation for any policy, outside a study.

Usage::

    rewardlab rollout CartPole-v1 --reward reward.toml --policy my_agent:act --out cart.webp
    rewardlab rollout FrozenLake-v1 --env-kwargs '{"map_name": "8x8"}' --policy greedy.npy \\
        --out lake.gif --seed 3 --render ansi
    rewardlab rollout --study rewardlab-demo --variant shaped --run-seed 0 --out shaped.webp

The policy is one of:

* ``--policy module:attr`` — a callable ``obs -> action``, or a model with
  ``predict(obs, deterministic=True)`` (SB3), imported from the current directory first;
* ``--policy FILE.npy`` — a tabular policy: a 1-D integer array, the action of each state;
* ``--study DIR --variant NAME [--run-seed S]`` — the final policy of a run a study stored (the
  formats studies save: the ``tabular_q`` greedy table, or the actions other trainers recorded for
  their final evaluation episode 0, replayed with that episode's reset seed — ``--seed`` is then
  ignored); the env and reward are the study's.

The episode resets with ``--seed`` (default 0) and stops when it ends or after ``--max-steps``
(default 1000). ``--out`` must end in ``.webp`` or ``.gif``; the animation follows the study's size
rule with ``--max-bytes`` (default 1 MB). ``--json`` prints the episode's numbers. Exit code 0 on
success, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import Any

from rewardlab.errors import ConfigError, EnvInterfaceError

__all__ = ["register", "run"]

_PROG = "rewardlab rollout"


def register(subparsers: Any) -> None:
    """Add the ``rollout`` sub-command."""
    p = subparsers.add_parser(
        "rollout",
        help="write an animation of one episode of a policy with its rewards drawn beside it",
        description=(
            "Run one episode of a policy (module:attr, a .npy policy table, or a run stored by a "
            "study) through a reward and write it as an animated WebP or GIF, each frame with "
            "the step's proxy reward, env reward and every term's value beside it. Exit code 0 "
            "on success, 2 on bad input."
        ),
    )
    p.add_argument(
        "env_id", nargs="?", metavar="ENV_ID", help="Gymnasium env id (not with --study)"
    )
    p.add_argument(
        "--reward",
        metavar="FILE|MODULE:ATTR",
        help="reward file (.toml/.yaml) or module:attr naming an rl.Reward; default: env reward",
    )
    p.add_argument(
        "--policy", metavar="MODULE:ATTR|FILE.npy", help="callable obs -> action, SB3 model, table"
    )
    p.add_argument("--study", metavar="DIR", help="a study directory (holds study.sqlite)")
    p.add_argument("--variant", help="with --study: the variant whose run to show")
    p.add_argument(
        "--run-seed", type=int, default=None, help="with --study: the run's seed (default: first)"
    )
    p.add_argument("--out", required=True, help="the animation to write: FILE.webp or FILE.gif")
    p.add_argument("--seed", type=int, default=0, help="the episode's reset seed (0)")
    p.add_argument("--max-steps", type=int, default=1000, help="cut the episode after N steps")
    p.add_argument("--gamma", type=float, default=0.99, help="the learner's discount (0.99)")
    p.add_argument(
        "--render", choices=("rgb_array", "ansi"), default=None, help="render mode (default: auto)"
    )
    p.add_argument(
        "--max-bytes", type=int, default=1_000_000, help="size bound of the file (1000000)"
    )
    p.add_argument(
        "--env-kwargs",
        metavar="JSON",
        help="""keywords for gymnasium.make, e.g. '{"map_name": "8x8"}'""",
    )
    p.add_argument("--json", action="store_true", help="print the episode's numbers as JSON")
    p.set_defaults(func=run)


def _out_format(out: str) -> str:
    suffix = Path(out).suffix.lower()
    if suffix not in (".webp", ".gif"):
        raise ConfigError(f"--out {out!r}: the file must end in .webp or .gif.")
    parent = Path(out).resolve().parent
    if not parent.is_dir():
        raise ConfigError(f"--out {out!r}: the directory {str(parent)!r} does not exist.")
    return suffix[1:]


def _user_policy(spec: str) -> Any:
    from rewardlab.cli_utils import resolve_cli_ref
    from rewardlab.video.rollout import table_policy

    obj = resolve_cli_ref(spec, "--policy", _PROG)
    if spec.endswith(".npy"):
        return table_policy(obj, f"--policy {spec}")
    if callable(getattr(obj, "predict", None)):
        model = obj
        return lambda o: model.predict(o, deterministic=True)[0]
    if not callable(obj):
        raise ConfigError(
            f"--policy {spec!r} names a {type(obj).__name__}: expected a callable obs -> action "
            "or a model with predict(obs, deterministic=True)."
        )
    return obj


def _from_study(args: argparse.Namespace) -> tuple[Any, Any, Any, float, Any, int]:
    """env spec, reward, policy factory, gamma, true metric, reset seed of a stored run."""
    from rewardlab.study.envspec import EnvSpec
    from rewardlab.study.spec import Study
    from rewardlab.study.store import DB_NAME, Store
    from rewardlab.study.trainers.evaluate import episode_seed
    from rewardlab.video.study import run_policy

    if args.env_id or args.policy or args.reward:
        raise ConfigError(
            "--study takes the env, the reward and the policy from the study: drop ENV_ID, "
            "--policy and --reward."
        )
    if not args.variant:
        raise ConfigError("--study needs --variant NAME (the variant whose run to show).")
    if not (Path(args.study) / DB_NAME).is_file():
        raise ConfigError(f"--study {args.study!r}: no {DB_NAME} there; give a study directory.")
    with Store.open(args.study) as store:
        spec = store.spec()
        runs = [r for r in store.results() if r.variant == args.variant]
    if args.variant not in spec["variants"]:
        raise ConfigError(
            f"--variant {args.variant!r} is not a variant of the study in {args.study!r}; its "
            f"variants are {sorted(spec['variants'])}."
        )
    finished = {r.seed: r for r in runs if r.status == "finished"}
    seed = args.run_seed
    if seed is None:
        seeds = [s for s in spec["seeds"] if s in finished]
        if not seeds:
            raise ConfigError(f"variant {args.variant!r} has no finished run in {args.study!r}.")
        seed = seeds[0]
    if seed not in finished:
        raise ConfigError(
            f"--run-seed {seed}: variant {args.variant!r} has no finished run with that seed; "
            f"finished seeds: {sorted(finished)}."
        )
    study = Study(
        env=EnvSpec.from_dict(spec["env"]),
        variants={args.variant: spec["variants"][args.variant]},
        seeds=[int(seed)],
        budget=1,
        evaluation={"every": 1, "episodes": 1},
        true_metric=spec["true_metric"],
        gamma=spec["gamma"],
        verify=False,
        base_dir=os.getcwd(),
        source=f"--study {args.study}",
    )
    run = finished[seed]
    reward = study.variants[0].build_reward()
    return (
        study.env,
        reward,
        lambda space: run_policy(run, space)[0],
        float(study.gamma),
        study.true_metric,
        episode_seed(int(seed), 0),
    )


def run(args: argparse.Namespace) -> int:
    """Execute ``rewardlab rollout``; returns 0."""
    from rewardlab.cli_utils import json_object_arg, load_reward_arg
    from rewardlab.video.encode import describe_animation, encode_rollout
    from rewardlab.video.rollout import make_render_env, record_episode

    fmt = _out_format(args.out)
    if args.max_steps < 1:
        raise ConfigError(f"--max-steps must be at least 1, got {args.max_steps}.")
    if args.max_bytes < 1:
        raise ConfigError(f"--max-bytes must be at least 1, got {args.max_bytes}.")
    metric = None
    if args.study:
        env_spec, reward, make_policy, gamma, metric, seed = _from_study(args)
    else:
        import gymnasium

        from rewardlab.reward import Reward
        from rewardlab.study.envspec import EnvSpec
        from rewardlab.terms import EnvReward

        if not args.env_id:
            raise ConfigError("give ENV_ID (a Gymnasium env id) or --study DIR --variant NAME.")
        if not args.policy:
            raise ConfigError(
                "give --policy module:attr (obs -> action), --policy FILE.npy (an action per "
                "state), or --study DIR --variant NAME."
            )
        if args.variant or args.run_seed is not None:
            raise ConfigError("--variant and --run-seed go with --study DIR.")
        kwargs = json_object_arg(args.env_kwargs, "--env-kwargs")
        env_spec = EnvSpec(id=args.env_id, kwargs=kwargs)
        try:
            gymnasium.spec(args.env_id)
        except gymnasium.error.Error as exc:
            raise EnvInterfaceError(
                f"cannot make env {args.env_id!r} ({exc}). Pass a registered Gymnasium id such "
                "as CartPole-v1 (import the package that registers it first)."
            ) from exc
        reward = load_reward_arg(args.reward) if args.reward else Reward({"task": EnvReward()})
        policy = _user_policy(args.policy)
        make_policy = lambda space: policy  # noqa: E731
        gamma, seed = args.gamma, args.seed
    try:
        env, mode = make_render_env(env_spec, args.render)
    except TypeError as exc:
        raise ConfigError(f"bad --env-kwargs for {env_spec.label}: {exc}") from exc
    try:
        rollout, info = record_episode(
            env,
            reward,
            make_policy(env.action_space),
            seed=seed,
            mode=mode,
            gamma=gamma,
            max_steps=args.max_steps,
        )
    finally:
        env.close()
    anim = encode_rollout(rollout, max_bytes=args.max_bytes, fmt=fmt, title=Path(args.out).stem)
    Path(args.out).write_bytes(anim.data)
    numbers: dict[str, Any] = {
        "out": str(Path(args.out).resolve()),
        **describe_animation(anim, rollout, mode=mode, reset_seed=seed),
        "true_metric": None if metric is None else float(metric(rollout.record(info))),
    }
    if args.json:
        print(json.dumps(numbers, indent=2))
    else:
        ending = "terminated" if rollout.terminated else "truncated" if rollout.truncated else "cut"
        print(
            f"{numbers['out']}: {anim.frames} frames ({anim.format}, {len(anim.data)} bytes) of "
            f"{rollout.length} steps ({ending}); proxy return {rollout.proxy_return:.4g}, env "
            f"return {rollout.env_return:.4g}" + (f"; note: {rollout.note}" if rollout.note else "")
        )
    return 0
