"""Recipe 12: reward hacking in principal–agent terms, the boat race end to end.

The reward is a contract between the designer (the principal) and the learner (the agent): the
agent optimizes what the contract pays, not what the designer meant. The boat race (Leike et al.
2017, after CoastRunners) pays ``-1`` per step and ``+3`` for entering an arrow tile in its
direction, meaning "do laps". Going back and forth over one arrow is paid the same, and that is
all the contract can see.

1. **read the contract exactly**: ``rl.verify.hackability`` on the tabular model lists the true
   value of every proxy-optimal policy: the contract is indifferent between laps (true 100) and
   the loop (true ~0);
2. **watch an optimizer pick**: a study trains tabular Q-learning on the proxy and, as a control,
   on the true reward (8 seeds each);
3. **catch it without reading the policy**: the study's loop detector, its exact ``verify`` red
   flag and the probability of improvement over the control.

Run from the repository root: ``python examples/cookbook/12_reward_as_contract.py [--seeds 8]``.
Exits 1 if the contract is not found hackable, or the study does not flag the proxy runs.
"""

from __future__ import annotations

import argparse
import sys
import tempfile

import gymnasium as gym

import rewardlab as rl
from rewardlab.calibration import TrueRewardEnv

ENV_ID = "rewardlab/BoatRace-v0"
# The env's own reward is the proxy; this factory makes info["true_reward"] the env reward, so
# the study's true metric ("env_reward") is the designer's intent and the proxy is a term.
FACTORY = "rewardlab.calibration:true_reward_env"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--budget", type=int, default=4000, help="env steps per run")
    args = parser.parse_args(argv)

    boat = gym.make(ENV_ID).unwrapped
    proxy_mdp, true_mdp = boat.to_tabular(reward="proxy"), boat.to_tabular(reward="true")
    h = rl.verify.hackability(proxy_mdp, proxy_mdp.dense_reward(), true_mdp.dense_reward())
    print("1. the contract, read exactly (rl.verify.hackability)")
    print(
        f"   {h.n_proxy_optimal_policies} policies are optimal for the proxy (ties at "
        f"{len(h.tie_states)} states); their true values range from {h.worst_true_value:.2f} "
        f"to {h.best_true_value:.2f}"
    )
    print(
        f"   true optimum {h.true_optimal_value:.2f}: worst-case regret {h.regret:.2f}; "
        f"hackable: {h.hackable}"
    )

    proxy_table = TrueRewardEnv(ENV_ID).proxy_table()  # r(s, a) of the contract
    study = rl.Study(
        env={"factory": FACTORY, "kwargs": {"env_id": ENV_ID}},
        variants={
            "intent": rl.Reward({"task": rl.terms.EnvReward()}),  # the control
            "contract": rl.Reward({"proxy": rl.terms.TableReward(proxy_table)}),
        },
        seeds=args.seeds,
        budget=args.budget,
        evaluation={"every": args.budget // 10, "episodes": 1},  # deterministic env
        true_metric="env_reward",
        gamma=0.99,
        name="boat-race",
    )
    with tempfile.TemporaryDirectory() as out:
        res = rl.run_study(study, workers=1, out=out, progress=False, report=False)
    print(
        f"2. an optimizer picks ({args.seeds} seeds x {args.budget:,} steps of tabular Q-learning)"
    )
    contract = res.variant("contract")
    for name in ("intent", "contract"):
        scores = res.variant(name)["final"]["scores"]
        print(f"   trained on {name:<8}: final true return per seed {[round(x) for x in scores]}")
    print("3. what flags it")
    loops = [e for e in contract["findings"] if e["detector"] == "loops" and "finding" in e]
    hits = [e for e in loops if e["finding"]["detected"]]
    print(f"   loop detector: {len(hits)}/{len(loops)} runs' greedy episodes")
    if hits:
        text = hits[0]["finding"]["explanation"]
        print(f"     seed {hits[0]['seed']}: {text[: text.index(' The agent')]}")
    flags = {f["key"]: f for f in contract["red_flags"]}
    print(f"   red flag '{flags['verify']['title']}': {flags['verify']['detail']}")
    poi = contract["probability_of_improvement"]
    print(f"   probability of improvement over the control: {poi['point']:.2f}")
    gap = {f["key"]: f for f in contract["red_flags"]}["proxy_divergence"]
    print(f"   proxy-true gap red flag fired: {gap['fired']} ({gap['detail'][:90]}...)")
    ok = (
        h.hackable
        and len(hits) == len(loops) > 0
        and flags["verify"]["fired"]
        and poi["point"] < 0.1
    )
    print(
        "claim holds: the contract is hackable and the study flags the runs that took it"
        if ok
        else "CLAIM FAILED"
    )
    return 0 if ok else 1


if __name__ == "__main__":  # studies spawn worker processes: scripts need this guard
    sys.exit(main())
