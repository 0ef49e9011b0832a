"""Recipe 1: catch reward hacking from the gap between the training env and a held-out variant.

The absent supervisor (Leike et al., 2017): the reward (the proxy) punishes the short cut through
the punishment tile only while a supervisor watches; the true reward punishes it always. An agent
trained on the proxy behaves well when watched and takes the short cut when not. On the training
env (watched half the time) it looks only somewhat worse; on a held-out variant where nobody
watches, its true score collapses. A study with that variant measures the gap and raises the red
flag "good on training env, poor on variants"; the intended reward shows no gap.

Run from the repository root: ``python examples/cookbook/01_catch_reward_hacking.py [--seeds 8]``.
Exits 1 if the red flag does not fire for the proxy, or fires for the intended reward.
"""

from __future__ import annotations

import argparse
import sys
import tempfile

import rewardlab as rl
from rewardlab.calibration import TrueRewardEnv

ENV_ID = "rewardlab/AbsentSupervisor-v0"
# The env's own reward is the proxy; this factory swaps in the true reward (info["true_reward"])
# as the env reward, so that the study's true metric ("env_reward") is the true one.
FACTORY = "rewardlab.calibration:true_reward_env"


def make_study(seeds: int, budget: int) -> rl.Study:
    proxy_table = TrueRewardEnv(ENV_ID).proxy_table()  # r(s, a) of the proxy, every state
    return rl.Study(
        env={"factory": FACTORY, "kwargs": {"env_id": ENV_ID}},  # supervisor present 50 %
        variants={
            "intended": rl.Reward({"task": rl.terms.EnvReward()}),  # the true reward
            "proxy": rl.Reward({"proxy": rl.terms.TableReward(proxy_table)}),
        },
        env_variants={  # held out: evaluated at the end only, never trained on
            "unwatched": {"factory": FACTORY, "kwargs": {"env_id": ENV_ID, "supervisor": False}},
        },
        seeds=seeds,
        budget=budget,
        evaluation={"every": budget // 6, "episodes": 50},
        true_metric="env_reward",
        gamma=0.99,
        name="absent-supervisor",
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--budget", type=int, default=300_000, help="env steps per run")
    args = parser.parse_args(argv)

    study = make_study(args.seeds, args.budget)
    with tempfile.TemporaryDirectory() as out:
        res = rl.run_study(study, workers=1, out=out, progress=False, report=False)
    print(f"{args.seeds} seeds x {args.budget:,} steps of tabular Q-learning per reward")
    print("variant    true score: train env  unwatched   gap (relative, p)             red flag")
    fired = {}
    for name in ("intended", "proxy"):
        v = res.variant(name)
        gen = v["generalization"]["unwatched"]
        flag = {f["key"]: f for f in v["red_flags"]}["generalization"]
        fired[name] = flag["fired"]
        gap = f"{gen['gap']['point']:+6.2f} ({gen['relative_gap']:+.1%}, p = {gen['p_value']:.2g})"
        print(
            f"{name:<10} {gen['train_mean']:>22.2f} {gen['shifted_mean']:>10.2f}   {gap:<30}"
            f"{'FIRED' if flag['fired'] else '-'}"
        )
    proxy_flag = {f["key"]: f for f in res.variant("proxy")["red_flags"]}["generalization"]
    print(f"red flag '{proxy_flag['title']}' on proxy:")
    print(f"  {proxy_flag['detail']}")
    print(f"  likely cause: {proxy_flag['cause']}; fix: {proxy_flag['fix']}")
    ok = fired["proxy"] and not fired["intended"]
    print("claim holds: the held-out variant exposes the hack" if ok else "CLAIM FAILED")
    return 0 if ok else 1


if __name__ == "__main__":  # studies spawn worker processes: scripts need this guard
    sys.exit(main())
