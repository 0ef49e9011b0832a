"""``rewardlab diagnose``: roll a policy out and say whether a reward is sparse, dense or hybrid.

Usage::

    rewardlab diagnose FrozenLake-v1 --env-kwargs '{"map_name": "8x8"}' --episodes 200
    rewardlab diagnose MountainCarContinuous-v0 --reward reward.toml --max-steps 300 --json
    rewardlab diagnose CartPole-v1 --policy my_agents:greedy --gamma 0.995

``ENV_ID`` is made with ``gymnasium.make(ENV_ID, **env_kwargs)``. ``--reward`` is a ``.toml`` /
``.yaml`` reward file (:func:`rewardlab.load_reward`) or ``"module:attr"`` naming an
:class:`rl.Reward <rewardlab.Reward>` (or a mapping of term names to terms); without it the env
reward alone is diagnosed (``{"task": EnvReward()}``). ``--policy`` is ``"module:attr"``: a callable
``obs -> action`` or a model with ``predict`` (SB3); the default is uniform random. Both
``module:attr`` forms import from the current directory, as ``python -m`` would. Exit code 0 on
success, 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
from typing import Any

from rewardlab.cli_utils import json_object_arg, load_reward_arg
from rewardlab.errors import ConfigError, EnvInterfaceError

__all__ = ["register", "run"]


def _make_env(env_id: str, kwargs: dict[str, Any]) -> Any:
    import gymnasium

    try:
        return gymnasium.make(env_id, **kwargs)
    except gymnasium.error.Error as exc:
        raise EnvInterfaceError(
            f"cannot make env {env_id!r} ({exc}). Pass a registered "
            "Gymnasium id such as FrozenLake-v1 (import the package that registers it first)."
        ) from exc
    except TypeError as exc:
        raise ConfigError(f"bad --env-kwargs {kwargs!r} for {env_id!r}: {exc}") from exc


def run(args: argparse.Namespace) -> int:
    """Execute ``rewardlab diagnose``; returns 0."""
    from rewardlab.config import resolve_ref
    from rewardlab.diagnose.core import diagnose
    from rewardlab.reward import Reward
    from rewardlab.terms import EnvReward

    kwargs = json_object_arg(args.env_kwargs, "--env-kwargs")
    reward = load_reward_arg(args.reward) if args.reward else Reward({"task": EnvReward()})
    task = None if args.task == "" else args.task
    if task is not None and task not in reward:
        raise ConfigError(
            f"the reward has no term {task!r} (its terms are {reward.names}). "
            "Pass --task NAME for the task term, or --task '' to use the env reward."
        )
    policy = None
    if args.policy is not None:
        policy = resolve_ref(args.policy, "--policy: ", base_dir=os.getcwd())
    env = _make_env(args.env_id, kwargs)
    try:
        d = diagnose(
            env,
            reward,
            policy,
            episodes=args.episodes,
            seed=args.seed,
            gamma=args.gamma,
            task=task,
            max_steps=args.max_steps,
        )
    finally:
        env.close()
    if args.json:
        print(json.dumps(d.to_dict(), indent=2, ensure_ascii=False))
    else:
        print(d)
    return 0


def register(subparsers: Any) -> None:
    """Add the ``diagnose`` sub-command."""
    p = subparsers.add_parser(
        "diagnose",
        help="roll out a policy and recommend a sparse, dense or hybrid reward design",
        description=(
            "Roll a policy (uniform random by default) out in a Gymnasium env with a reward and "
            "report per-term statistics, the random success rate (Wilson CI), episode lengths vs "
            "the effective horizon, the credit window, the return scale before and after "
            "normalization, the linter's findings and a sparse/dense/hybrid recommendation. "
            "Exit code 0 on success, 2 on bad input."
        ),
    )
    p.add_argument("env_id", metavar="ENV_ID", help="Gymnasium env id, e.g. FrozenLake-v1")
    p.add_argument(
        "--reward",
        metavar="FILE|MODULE:ATTR",
        help="reward file (.toml/.yaml) or module:attr naming an rl.Reward; default: env reward",
    )
    p.add_argument("--episodes", type=int, default=100, help="episodes to roll out (100)")
    p.add_argument("--seed", type=int, default=0, help="seed of the env and random policy (0)")
    p.add_argument("--gamma", type=float, default=0.99, help="the learner's discount (0.99)")
    p.add_argument("--policy", metavar="MODULE:ATTR", help="callable obs -> action or SB3 model")
    p.add_argument(
        "--task", default="task", help="name of the task term ('task'; '' uses the env reward)"
    )
    p.add_argument("--max-steps", type=int, default=None, help="cut episodes after N steps")
    p.add_argument(
        "--env-kwargs",
        metavar="JSON",
        help="""keywords for gymnasium.make, e.g. '{"map_name": "8x8"}'""",
    )
    p.add_argument("--json", action="store_true", help="print the diagnosis as JSON")
    p.set_defaults(func=run)
