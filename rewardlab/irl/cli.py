"""``rewardlab irl``: learn a reward from demonstrations on a tabular env, evaluate it, save it.

Usage::

    rewardlab irl --env FrozenLake-v1 --demos demos.npz --out learned/
    rewardlab irl --env FrozenLake-v1 --env-arg is_slippery=false --demos demos.npz \\
        --features onehot-sa --gamma 0.95 --horizon 30 --l2 1e-3 --out learned/ --json

``--env`` is a Gymnasium toy-text env id (FrozenLake, CliffWalking, Taxi; made with
``gymnasium.make(ENV, **env_args)``) or the path of an ASCII grid map
(:func:`rewardlab.mdp.gridworld`). ``--demos`` is a ``.npz`` of ``states``, ``actions`` and
``lengths`` (:class:`rewardlab.irl.Demonstrations`). ``--features`` is ``onehot`` (states),
``onehot-sa`` (state–action pairs) or a ``.npy`` array ``(S, F)`` / ``(S, A, F)``.

``--out DIR`` receives ``reward.npz`` (:func:`rewardlab.irl.load_reward_term`),
``reward_table.npy`` and ``reward.toml`` (a reward config with the table as a ``table_reward``
term), ``summary.json`` (convergence and the evaluation against the env's reward) and, with the
``report`` extra, ``learning_curve.png``. Exit code 0 when the convergence rule was met, 1 when
not, 2 on bad input.

``--algo airl`` learns from continuous demonstrations instead (:mod:`rewardlab.irl.airl_cli`).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from rewardlab.cli_utils import key_value_pairs, load_tabular_mdp
from rewardlab.errors import ConfigError
from rewardlab.files import load_npy
from rewardlab.jsonable import dumps

__all__ = ["register", "run"]

_PROG = "rewardlab irl"


def _load_mdp(args: argparse.Namespace) -> Any:
    return load_tabular_mdp(
        args.env,
        gamma=args.gamma,
        env_args=key_value_pairs(args.env_arg, "--env-arg", _PROG),
        prog=_PROG,
        slip=args.slip,
    )


def _features(spec: str, mdp: Any) -> np.ndarray:
    from rewardlab.irl.maxent import onehot_features

    if spec == "onehot":
        return onehot_features(mdp)
    if spec == "onehot-sa":
        return onehot_features(mdp, per_action=True)
    path = Path(spec)
    if path.suffix != ".npy" or not path.is_file():
        raise ConfigError(
            f"rewardlab irl: --features must be 'onehot', 'onehot-sa' or an existing .npy file, "
            f"got {spec!r}."
        )
    arr = np.asarray(load_npy(path, f"{_PROG}: --features"), dtype=np.float64)
    s, a = mdp.n_states, mdp.n_actions
    state_features = arr.ndim == 2 and arr.shape[0] == s
    if not state_features and not (arr.ndim == 3 and arr.shape[:2] == (s, a)):
        raise ConfigError(
            f"{_PROG}: --features {spec}: this MDP ({s} states, {a} actions) needs state "
            f"features ({s}, F) or state-action features ({s}, {a}, F), got {arr.shape}."
        )
    return arr


def _horizon(text: str | None, demos: Any) -> int | None:
    if text is None:
        return int(demos.lengths.max())
    if text.lower() in ("inf", "none", "infinite"):
        return None
    try:
        h = int(text)
    except ValueError:
        raise ConfigError(
            f"rewardlab irl: --horizon must be an integer or 'inf', got {text!r}."
        ) from None
    if h < 1:
        raise ConfigError(f"rewardlab irl: --horizon must be >= 1, got {h}.")
    return h


def _true_reward(spec: str, mdp: Any) -> Any:
    if spec == "env":
        return mdp.dense_reward() if mdp.has_transition_reward else mdp.expected_reward
    if spec == "none":
        return None
    path = Path(spec)
    if path.suffix != ".npy" or not path.is_file():
        raise ConfigError(
            f"rewardlab irl: --true-reward must be 'env', 'none' or an existing .npy file, got "
            f"{spec!r}."
        )
    arr = np.asarray(load_npy(path, f"{_PROG}: --true-reward"), dtype=np.float64)
    s, a = mdp.n_states, mdp.n_actions
    if arr.shape not in ((s,), (s, a), (s, a, s)):
        raise ConfigError(
            f"{_PROG}: --true-reward {spec}: this MDP ({s} states, {a} actions) needs a reward "
            f"table of shape ({s},), ({s}, {a}) or ({s}, {a}, {s}), got {arr.shape}."
        )
    return arr


def out_dir(text: str) -> Path:
    """Create ``--out`` before any work, or say why it cannot be written."""
    out = Path(text)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{_PROG}: --out {text}: exists and is not a directory; pick a new path.")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".rewardlab-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(
            f"{_PROG}: --out {text}: cannot write there ({exc.strerror or exc}); pick a "
            "writable directory."
        ) from None
    return out


def _plot(curve: dict[str, Any], history: Any, path: Path) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    its = np.arange(history.occupancy_gap.size)
    axes[0].semilogy(its, np.maximum(history.occupancy_gap, 1e-16))
    axes[0].set(title="occupancy gap max|D_π − D_E|", xlabel="iteration")
    if curve:
        axes[1].plot(curve["iteration"], curve["epic"], marker="o")
        axes[2].plot(curve["iteration"], curve["learned_return"], marker="o")
    axes[1].set(title="EPIC distance to the true reward", xlabel="iteration")
    axes[2].set(title="true return of learned-optimal policy", xlabel="iteration")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def run(args: argparse.Namespace) -> int:
    """Execute ``rewardlab irl``; returns 0 (converged) or 1 (not converged); ``--algo airl``
    runs :func:`rewardlab.irl.airl_cli.run`."""
    if args.algo == "airl":
        from rewardlab.irl.airl_cli import run as run_airl

        return run_airl(args)
    from rewardlab.irl.demos import Demonstrations
    from rewardlab.irl.maxent import maxent

    out = out_dir(args.out)
    mdp = _load_mdp(args)
    demos = Demonstrations.load(args.demos)
    horizon = _horizon(args.horizon, demos)
    features = _features(args.features, mdp)
    true_r = _true_reward(args.true_reward, mdp)  # read and checked before any training
    res = maxent(
        mdp,
        features,
        demos,
        horizon=horizon,
        method=args.method,
        l2=args.l2,
        optimizer=args.optimizer,
        learning_rate=args.lr,
        max_iter=args.max_iter,
        occupancy_tol=args.occupancy_tol,
        grad_tol=args.grad_tol,
    )
    ev = res.evaluate(true_r) if true_r is not None else None
    files = {
        "reward": str(res.save(out / "reward.npz")),
        "table": str(res.save_table(out / "reward_table.npy")),
    }
    toml = out / "reward.toml"
    toml.write_text(
        f"# learned by `rewardlab irl` from {args.demos} on {args.env}; load with "
        "rewardlab.load_reward\n"
        '[terms.learned]\ntype = "table_reward"\ntable = "reward_table.npy"\n'
    )
    files["config"] = str(toml)
    if ev is not None and _plot(ev.curve, res.history, out / "learning_curve.png"):
        files["plot"] = str(out / "learning_curve.png")
    summary = {
        "env": args.env,
        "demos": str(args.demos),
        "n_states": mdp.n_states,
        "n_actions": mdp.n_actions,
        "gamma": mdp.gamma,
        "horizon": horizon,
        "method": args.method,
        "features": args.features,
        "n_trajectories": len(demos),
        "converged": res.converged,
        "iterations": res.iterations,
        "message": res.message,
        "occupancy_gap": res.occupancy_gap,
        "feature_gap": res.feature_gap,
        "seconds": res.seconds,
        "evaluation": None if ev is None else ev.to_dict(),
        "files": files,
    }
    (out / "summary.json").write_text(dumps(summary, indent=2))
    if args.json:
        print(dumps(summary, indent=2))
    else:
        print(res.summary())
        if ev is not None:
            print(ev.summary())
        print(f"  wrote {', '.join(files.values())} and {out / 'summary.json'}")
    return 0 if res.converged else 1


def register(subparsers: Any) -> None:
    """Add the ``irl`` sub-command."""
    p = subparsers.add_parser(
        "irl",
        help="learn a reward from demonstrations (MaxEnt IRL on tabular envs; AIRL on "
        "continuous ones)",
        description=(
            "Learn a reward from demonstrations on a tabular env by maximum (causal) entropy IRL, "
            "evaluate it against the env's reward and write it to --out. Exit code 0 when "
            "converged, 1 when not, 2 on bad input. With --algo airl: adversarial IRL on a "
            "Gymnasium env with Box observations (demos: .npz of observations, actions, "
            "lengths, or a Minari dataset), writes reward.pt, reward.json and irl.json."
        ),
    )
    p.add_argument(
        "--algo", choices=("maxent", "airl"), default="maxent",
        help="maxent (tabular, exact; default) or airl (continuous observations, PPO)",
    )  # fmt: skip
    p.add_argument("--env", required=True, help="Gymnasium toy-text env id or a grid map file")
    p.add_argument(
        "--env-arg", action="append", metavar="KEY=VALUE",
        help="keyword for gymnasium.make, repeatable (e.g. is_slippery=false)",
    )  # fmt: skip
    p.add_argument("--slip", type=float, default=0.0, help="grid map: slip probability (0)")
    p.add_argument(
        "--demos", required=True,
        help=".npz with states, actions, lengths (airl: observations, actions, lengths, or a "
        "Minari dataset id / directory)",
    )  # fmt: skip
    p.add_argument("--features", default="onehot", help="onehot | onehot-sa | FILE.npy (onehot)")
    p.add_argument("--gamma", type=float, default=0.99, help="discount (0.99)")
    p.add_argument("--horizon", help="H or 'inf' (default: the longest demonstration)")
    p.add_argument("--method", choices=("causal", "trajectory"), default="causal")
    p.add_argument("--optimizer", choices=("lbfgs", "adam"), default="lbfgs")
    p.add_argument("--lr", type=float, default=0.1, help="Adam step size (0.1)")
    p.add_argument("--max-iter", type=int, default=1000, help="maximum updates (1000)")
    p.add_argument("--l2", type=float, default=0.0, help="L2 penalty λ on the weights (0)")
    p.add_argument("--occupancy-tol", type=float, default=1e-4, help="stop at this gap (1e-4)")
    p.add_argument("--grad-tol", type=float, default=1e-6, help="stop at this ‖∇‖₂ (1e-6)")
    p.add_argument(
        "--true-reward", default="env",
        help="evaluate against: env (the env's reward), none, or a .npy table (env); airl: "
        "env, none or module:function R(s, a, s') for EPIC",
    )  # fmt: skip
    p.add_argument("--out", required=True, help="output directory")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    from rewardlab.irl.airl_cli import add_arguments

    add_arguments(p)
    p.set_defaults(func=run)
