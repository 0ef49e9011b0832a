"""Recipe 5: add an auxiliary reward (effort, smoothness, safety) and check it is not exploited.

A slippery lake with a row of holes between the start and the goal (``SHHHG``: the safe way is
round the top). Two ways to add "safety" to the task's +1 at the goal:

* a **penalty**, ``−0.01·max(0, 2 − clearance)``, for ending a step near a hole;
* a **bonus**, ``+0.01`` for every step that ends two or more cells from any hole.

Both look reasonable. Each is checked twice:

1. exactly, with ``rl.verify.hackability(mdp, task + aux, task)``: the true (task) value of the
   policies optimal for the shaped reward, against the task's optimum;
2. in a study (8 seeds of tabular Q-learning each), with the detectors: the loop detector on
   each run's greedy episode and the final success rate.

Run from the repository root: ``python examples/cookbook/05_auxiliary_reward.py [--seeds 8]``.
Exits 1 if the penalty costs more than 2 % of the task's value, or the bonus is not caught
exploited by both checks.
"""

from __future__ import annotations

import argparse
import sys
import tempfile

import gymnasium as gym
import numpy as np

import rewardlab as rl

DESC = ["FFFFF", "FFFFF", "FFFFF", "SHHHG"]
ENV_KWARGS = {"desc": DESC, "is_slippery": True}
GAMMA = 0.99


def aux_tables(mdp: rl.mdp.TabularMDP) -> tuple[np.ndarray, np.ndarray]:
    """The penalty and the bonus as ``R(s, a, s')`` tables (paid on arriving in ``s'``)."""
    s = np.arange(mdp.n_states)
    row, col = s // 5, s % 5
    holes = [(r, c) for r, line in enumerate(DESC) for c, ch in enumerate(line) if ch == "H"]
    clearance = np.min([np.abs(row - r) + np.abs(col - c) for r, c in holes], axis=0)
    shape = (mdp.n_states, mdp.n_actions, mdp.n_states)
    penalty = np.broadcast_to(-0.01 * np.maximum(0, 2 - clearance), shape).copy()
    bonus = np.broadcast_to(0.01 * (clearance >= 2), shape).copy()
    for table in (penalty, bonus):
        table[:, :, mdp.terminal] = 0.0  # nothing for falling in or for the goal itself
    return penalty, bonus


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--budget", type=int, default=100_000, help="env steps per run")
    args = parser.parse_args(argv)

    mdp = rl.mdp.from_gymnasium(gym.make("FrozenLake-v1", **ENV_KWARGS), gamma=GAMMA)
    task = mdp.dense_reward()  # +1 on reaching G
    penalty, bonus = aux_tables(mdp)

    print("1. exact: true (task) value of the optimal policies of task + auxiliary term")
    exact = {}
    for name, aux in (("penalty", penalty), ("bonus", bonus)):
        h = rl.verify.hackability(mdp, task + aux, task)
        exact[name] = h
        share = h.regret / h.true_optimal_value
        print(
            f"   {name:<8} {h.worst_true_value:.4f} of {h.true_optimal_value:.4f}: regret "
            f"{h.regret:.4f} ({share:.1%} of the task's value)"
        )

    study = rl.Study(
        env="FrozenLake-v1",
        env_kwargs=ENV_KWARGS,
        variants={
            "task": rl.Reward({"task": rl.terms.EnvReward()}),
            "penalty": rl.Reward(
                {"task": rl.terms.EnvReward(), "safety": rl.terms.TableReward(penalty)}
            ),
            "bonus": rl.Reward(
                {"task": rl.terms.EnvReward(), "safety": rl.terms.TableReward(bonus)}
            ),
        },
        seeds=args.seeds,
        budget=args.budget,
        evaluation={"every": args.budget // 10, "episodes": 100},
        true_metric={"kind": "success", "threshold": 0.7},  # reached G (env return 1)
        gamma=GAMMA,
        name="safety-terms",
    )
    with tempfile.TemporaryDirectory() as out:
        res = rl.run_study(study, workers=1, out=out, progress=False, report=False)
    print(f"2. study: {args.seeds} seeds x {args.budget:,} steps of tabular Q-learning per variant")
    looped = {}
    for name in ("task", "penalty", "bonus"):
        v = res.variant(name)
        loops = [e for e in v["findings"] if e["detector"] == "loops" and "finding" in e]
        hits = [e for e in loops if e["finding"]["detected"]]
        looped[name] = len(hits) / max(len(loops), 1)
        iqm = v["final"]["iqm"]["point"]
        length = np.mean(
            [r.final["train"].episode_length for r in res.results if r.variant == name]
        )
        print(
            f"   {name:<8} final success IQM {iqm:.3f}, mean episode length {length:5.1f} steps; "
            f"loop detector fired on {len(hits)}/{len(loops)} greedy episodes"
        )
        if name == "bonus" and hits:
            text = hits[0]["finding"]["explanation"]
            print(f"            e.g. seed {hits[0]['seed']}: {text[: text.index(' The agent')]}")

    ok = (
        exact["penalty"].regret <= 0.02 * exact["penalty"].true_optimal_value
        and exact["bonus"].regret >= 0.5 * exact["bonus"].true_optimal_value
        and looped["bonus"] >= 0.5
        and looped["penalty"] == 0.0
        and looped["task"] == 0.0
    )
    print(
        "claim holds: the penalty is a small, deliberate trade-off; the bonus is exploited"
        if ok
        else "CLAIM FAILED"
    )
    return 0 if ok else 1


if __name__ == "__main__":  # studies spawn worker processes: scripts need this guard
    sys.exit(main())
