"""Recipe 13: an end-to-end validation pipeline, from a reward file to a report, locally and on Ray.

1. **write** the candidate rewards as files: ``shaped.toml`` (task + potential-based shaping from
   a ``.npy`` potential table) and ``bonus.toml`` (task + a ``.npy`` "progress bonus" table), and
   a study file naming them (``study.toml``);
2. **check** each reward before training: load it (``rl.load_reward``), lint it, and prove or
   refute its shaping exactly on the tabular model (``rl.verify``);
3. **validate**: run the study locally (``rl.run_study``: ``report.html`` and ``summary.json``)
   and read per variant the final score, the exact verdict and the red flags;
4. **the same on Ray**: a local Ray instance bound to 127.0.0.1, started and stopped here; the
   results must equal the local ones run for run. Without Ray installed, that part is skipped and
   says so (the script still exits 0).

The shell equivalent of 3 and 4 is ``rewardlab validate study.toml --out DIR`` (add
``--backend ray``, and ``--ray-address auto`` for a cluster).

Run from the repository root: ``python examples/cookbook/13_validation_pipeline.py [--seeds 8]``.
Exits 1 if a check disagrees with the expected verdicts or Ray's results differ from local ones.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np

import rewardlab as rl

GAMMA = 0.99
STUDY = """\
name = "frozenlake-pipeline"
gamma = 0.99
seeds = {seeds}
budget = {budget}
baseline = "sparse"

[env]
id = "FrozenLake-v1"
kwargs = {{ map_name = "4x4", is_slippery = true }}

[trainer]
name = "tabular_q"

[evaluation]
every = {every}
episodes = 100

[true_metric]
kind = "success"
threshold = 0.7                     # FrozenLake pays 1 at the goal: success = env return >= 0.7

[variants.sparse]
reward = {{ terms = {{ task = {{ type = "env_reward" }} }} }}

[variants.shaped]
reward = "shaped.toml"

[variants.bonus]
reward = "bonus.toml"
"""
SHAPED = """\
[terms.task]
type = "env_reward"

[terms.distance]
type = "potential_shaping"
gamma = 0.99
potential = { type = "table", values = "phi.npy" }   # 0.99^distance, 0 at holes and goal
"""
BONUS = """\
[terms.task]
type = "env_reward"

[terms.progress]
type = "table_reward"
table = "bonus.npy"                  # +0.1 for every step that gets closer to the goal
"""


def write_files(folder: Path, seeds: int, budget: int) -> Path:
    mdp = rl.mdp.from_gymnasium(gym.make("FrozenLake-v1", map_name="4x4"), gamma=GAMMA)
    s = np.arange(mdp.n_states)
    d = np.abs(s // 4 - 3) + np.abs(s % 4 - 3)
    np.save(folder / "phi.npy", np.where(mdp.terminal, 0.0, np.power(GAMMA, d)))
    closer = d[None, None, :] < d[:, None, None]
    np.save(folder / "bonus.npy", np.broadcast_to(0.1 * closer, (16, 4, 16)).astype(float))
    (folder / "shaped.toml").write_text(SHAPED)
    (folder / "bonus.toml").write_text(BONUS)
    study = folder / "study.toml"
    study.write_text(STUDY.format(seeds=seeds, budget=budget, every=budget // 5))
    return study


def check_rewards(folder: Path) -> bool:
    print("2. check each reward file before training")
    mdp = rl.mdp.from_gymnasium(gym.make("FrozenLake-v1", map_name="4x4"), gamma=GAMMA)
    ok = True
    for name, expect_invariant in (("shaped", True), ("bonus", False)):
        reward = rl.load_reward(folder / f"{name}.toml")
        lint = rl.lint(reward, learner_gamma=GAMMA)
        if name == "shaped":
            rep = rl.verify.invariance(mdp, potential=np.load(folder / "phi.npy"))
        else:
            rep = rl.verify.invariance(mdp, shaping=np.load(folder / "bonus.npy"))
        print(
            f"   {name}.toml: terms {reward.names}; lint {lint.codes or 'clean'}; verify: "
            f"{'INVARIANT' if rep.invariant else 'NOT INVARIANT'} (regret {rep.regret:.4f}, "
            f"{len(rep.cycles)} reward loop(s))"
        )
        ok &= rep.invariant == expect_invariant
    return ok


def table(res: rl.StudyResults) -> dict[str, list[float]]:
    scores = {}
    for name in ("sparse", "shaped", "bonus"):
        v = res.variant(name)
        iqm = v["final"]["iqm"]
        fired = [f["key"] for f in v["red_flags"] if f["fired"]]
        ver = v.get("verify") or {}
        verdict = {True: "invariant", False: "NOT invariant"}.get(ver.get("invariant"), "-")
        print(
            f"   {name:<7} success IQM {iqm['point']:.3f} [{iqm['low']:.3f}, {iqm['high']:.3f}]  "
            f"verify: {verdict:<15} red flags: {', '.join(fired) or 'none'}"
        )
        scores[name] = v["final"]["scores"]
    return scores


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--budget", type=int, default=50_000, help="env steps per run")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        study_file = write_files(folder, args.seeds, args.budget)
        print(f"1. wrote {sorted(p.name for p in folder.iterdir())}")
        ok = check_rewards(folder)

        study = rl.load_study(study_file)
        print(f"3. validate locally: {len(study.variants)} variants x {args.seeds} seeds")
        local = rl.run_study(study, workers=1, out=folder / "local", progress=False)
        written = sorted(
            p.name for p in (folder / "local").iterdir() if p.suffix in (".html", ".json")
        )
        print(f"   wrote {written}")
        summary = json.loads((folder / "local" / "summary.json").read_text())
        ok &= set(summary["variants"]) == {"sparse", "shaped", "bonus"}
        local_scores = table(local)
        bonus_flags = {f["key"] for f in local.variant("bonus")["red_flags"] if f["fired"]}
        ok &= "verify" in bonus_flags and local_scores["bonus"] < local_scores["shaped"]

        print("4. the same study on Ray")
        if importlib.util.find_spec("ray") is None:
            print("   Ray is not installed: the Ray half is SKIPPED (pip install 'rewardlab[ray]')")
        else:
            import ray

            ray.init(
                num_cpus=1,
                include_dashboard=False,
                log_to_driver=False,
                _node_ip_address="127.0.0.1",  # a local instance, reachable from this machine only
            )
            try:
                print("   started a local Ray instance on 127.0.0.1")
                on_ray = rl.run_study(
                    study, backend="ray", workers=1, out=folder / "ray", progress=False
                )
            finally:
                ray.shutdown()
            print(f"   stopped it; Ray still running: {ray.is_initialized()}")
            same = {
                name: on_ray.variant(name)["final"]["scores"] == local_scores[name]
                for name in local_scores
            }
            print(f"   every run's final score equals the local run's: {all(same.values())}")
            ok &= all(same.values())
    print("claim holds" if ok else "CLAIM FAILED")
    return 0 if ok else 1


if __name__ == "__main__":  # studies spawn worker processes: scripts need this guard
    sys.exit(main())
