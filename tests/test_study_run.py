"""Running studies end to end: local and Ray backends, resume, kill -9, failures, the CLI."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import rewardlab as rl
from rewardlab.study import Study, run_study
from rewardlab.study.runner import DIAGNOSE_EPISODES
from rewardlab.study.store import Store

TASK = {"type": "env_reward"}
PHI = "rewardlab.study.demo:distance_potential"


def tiny_study(seeds=3, budget=3000, variants=None, **kw):
    shaped = {
        "terms": {
            "task": TASK,
            "d": {
                "type": "potential_shaping",
                "gamma": 0.99,
                "potential": "study_run_helpers:phi4",
            },
        }
    }
    return Study(
        name="tiny",
        env={"id": "FrozenLake-v1", "kwargs": {"map_name": "4x4", "is_slippery": True}},
        variants=variants or {"sparse": {"terms": {"task": TASK}}, "shaped": shaped},
        seeds=seeds,
        budget=budget,
        evaluation={"every": budget // 3, "episodes": 20},
        true_metric="env_reward",
        **kw,
    )


HELPERS = """
import numpy as np

def phi4(obs):
    s = np.asarray(obs)
    return np.power(0.99, np.abs(s // 4 - 3) + np.abs(s % 4 - 3)).astype(float)

def flaky_trainer(env_factory, reward, seed, budget, evaluate):
    if seed == 1:
        raise RuntimeError("boom in seed 1")
    env = env_factory()
    env.reset(seed=seed)
    for _ in range(budget):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            env.reset()
    evaluate(lambda obs: 0, budget)


def sleepy_trainer(env_factory, reward, seed, budget, evaluate):
    import time
    time.sleep(60)
    evaluate(lambda obs: 0, budget)


class NaNTrainer:
    name = "nan"
    batched = False

    def train(self, task):
        from rewardlab.study.types import EvalPoint, RunResult
        value = float("nan") if task.seed == 1 else 0.5
        p = EvalPoint(step=task.budget, true_metric=value, proxy_return=0.0, env_return=0.0,
                      episode_length=1.0, episodes=1)
        return RunResult(task.variant.name, task.seed, "finished", curve=[p], final={"train": p})


nan_trainer = NaNTrainer()
"""


@pytest.fixture(autouse=True)
def helpers_module(tmp_path_factory, monkeypatch):
    d = tmp_path_factory.mktemp("helpers")
    (d / "study_run_helpers.py").write_text(HELPERS)
    monkeypatch.syspath_prepend(str(d))
    monkeypatch.setenv("PYTHONPATH", str(d) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return d


def comparable(results):
    """Everything except timings."""
    out = []
    for r in results:
        d = r.to_dict()
        d.pop("wall_time")
        d["extra"] = {k: v for k, v in d["extra"].items() if "time" not in k}
        out.append(d)
    return out


def test_local_study_end_to_end_and_resume(tmp_path):
    study = tiny_study()
    res = run_study(study, workers=1, out=tmp_path, progress=False)
    assert res.ran == 6 and not res.resumed
    assert {(r.variant, r.seed) for r in res.results} == {
        (v, s) for v in ("sparse", "shaped") for s in range(3)
    }
    assert all(r.status == "finished" for r in res.results)
    assert res.summary["baseline"] == "sparse"
    assert set(res.summary["variants"]) == {"sparse", "shaped"}
    assert res.summary["verify"]["shaped"]["invariant"] is True
    html = (tmp_path / "report.html").read_text()
    sections = ("overview", "results", "learning-curves", "red-flags", "diagnostics", "spec")
    for section in (*sections, "versions"):
        assert f'id="{section}"' in html
    for name in ("sparse", "shaped"):  # rl.diagnose of each variant, computed at study start
        diag = res.summary["variants"][name]["diagnose"]
        assert diag["episodes"] == DIAGNOSE_EPISODES and diag["seed"] == 0
        assert diag["recommendation"] in ("sparse", "dense", "hybrid") and diag["reasons"]
    assert res.summary["variants"]["shaped"]["diagnose"]["signal_terms"] != ["task"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["variants"]["shaped"]["runs"] == res.summary["variants"]["shaped"]["runs"]
    again = run_study(study, workers=1, out=tmp_path, progress=False)
    assert again.resumed and again.ran == 0
    assert comparable(again.results) == comparable(res.results)


def test_two_workers_give_the_same_results_as_one(tmp_path):
    study = tiny_study(seeds=2)
    one = run_study(study, workers=1, out=tmp_path / "one", progress=False, report=False)
    two = run_study(study, workers=2, out=tmp_path / "two", progress=False, report=False)
    assert comparable(one.results) == comparable(two.results)


@pytest.mark.slow
def test_ray_backend_equals_local(tmp_path):
    pytest.importorskip("ray")
    study = tiny_study(seeds=2)
    local = run_study(study, workers=1, out=tmp_path / "local", progress=False, report=False)
    ray_res = run_study(
        study, backend="ray", workers=2, out=tmp_path / "ray", progress=False, report=False
    )
    import ray

    assert not ray.is_initialized()  # the local instance the backend started is stopped
    assert comparable(ray_res.results) == comparable(local.results)


def test_failed_runs_are_recorded_and_retried(tmp_path):
    study = Study(
        env="FrozenLake-v1",
        variants={"sparse": {"terms": {"task": TASK}}},
        trainer="study_run_helpers:flaky_trainer",
        seeds=3,
        budget=50,
        evaluation={"every": 50, "episodes": 2},
        true_metric="env_reward",
    )
    res = run_study(study, workers=1, out=tmp_path, progress=False)
    status = {r.seed: r.status for r in res.results}
    assert status == {0: "finished", 1: "failed", 2: "finished"}
    failed = next(r for r in res.results if r.seed == 1)
    assert "RuntimeError: boom in seed 1" in failed.error
    assert res.summary["failed_runs"][0]["seed"] == 1
    again = run_study(study, workers=1, out=tmp_path, progress=False)
    assert again.ran == 1  # only the failed run is tried again


def test_changed_spec_is_refused(tmp_path):
    run_study(tiny_study(seeds=1), workers=1, out=tmp_path, progress=False, report=False)
    with pytest.raises(rl.errors.ConfigError, match="different study"):
        run_study(tiny_study(seeds=2), workers=1, out=tmp_path, progress=False)


STUDY_TOML = """
name = "killable"
seeds = 4
budget = {budget}
baseline = "v0"
[env]
id = "FrozenLake-v1"
kwargs = {{ map_name = "8x8", is_slippery = true }}
[trainer]
name = "tabular_q"
engine = "numpy"
[evaluation]
every = {every}
episodes = 20
[true_metric]
kind = "env_reward"
{variants}
"""


def killable_study(path: Path, n_variants: int = 8, budget: int = 40000) -> Path:
    variants = "\n".join(
        f"[variants.v{i}]\nreward = {{ terms = {{ task = {{ type = 'env_reward' }}, "
        f"effort = {{ type = 'alive_bonus', bonus = {0.001 * i} }} }} }}"
        for i in range(n_variants)
    )
    path.write_text(STUDY_TOML.format(budget=budget, every=budget // 2, variants=variants))
    return path


def validate_in_subprocess(study_file: Path, out: Path, workers: int) -> subprocess.Popen:
    """``rewardlab validate`` in a child process (stderr captured as text)."""
    cmd = [
        sys.executable,
        "-m",
        "rewardlab",
        "validate",
        str(study_file),
        "--out",
        str(out),
        "--workers",
        str(workers),
        "--no-progress",
    ]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def wait_for_finished_runs(proc: subprocess.Popen, out: Path, n: int) -> None:
    """Wait until the store in ``out`` holds ``n`` finished runs while ``proc`` still runs."""
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and proc.poll() is None:
        if (out / "study.sqlite").exists():
            with Store.open(out) as store:
                if len(store.finished_keys()) >= n:
                    break
        time.sleep(0.05)
    assert proc.poll() is None, "the study finished before it could be stopped"


@pytest.mark.slow
def test_sigkill_mid_study_then_resume_equals_uninterrupted(tmp_path):
    study_file = killable_study(tmp_path / "study.toml")
    out = tmp_path / "killed"
    proc = validate_in_subprocess(study_file, out, workers=1)
    try:
        wait_for_finished_runs(proc, out, 4)  # at least one variant's unit is in, others are not
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    with Store.open(out) as store:
        at_kill = store.finished_keys()
        assert 4 <= len(at_kill) < 32 and store.count().get("failed", 0) == 0
    study = rl.load_study(study_file)
    resumed = run_study(study, workers=1, out=out, progress=False, report=False)
    assert resumed.resumed and resumed.ran == 32 - len(at_kill)
    clean = run_study(study, workers=1, out=tmp_path / "clean", progress=False, report=False)
    assert comparable(resumed.results) == comparable(clean.results)


def test_cli_validate_report_and_json(tmp_path, capsys):
    from rewardlab.cli import main

    study_file = killable_study(tmp_path / "study.toml", n_variants=2, budget=2000)
    out = tmp_path / "out"
    assert (
        main(
            [
                "validate",
                str(study_file),
                "--out",
                str(out),
                "--workers",
                "1",
                "--no-progress",
                "--json",
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert set(summary["variants"]) == {"v0", "v1"}
    assert main(["report", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "report:" in printed and (out / "report.html").exists()
    assert main(["report", str(tmp_path / "nowhere")]) == 2


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_keeps_finished_runs(tmp_path):
    study_file = killable_study(tmp_path / "study.toml")
    out = tmp_path / "interrupted"
    proc = validate_in_subprocess(study_file, out, workers=2)
    try:
        wait_for_finished_runs(proc, out, 4)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
    assert "interrupted:" in err and "run the same command again to resume" in err
    with Store.open(out) as store:
        kept = store.finished_keys()
        assert 4 <= len(kept) < 32 and store.count().get("failed", 0) == 0
    resumed = run_study(rl.load_study(study_file), workers=1, out=out, progress=False, report=False)
    assert resumed.ran == 32 - len(kept)


def test_non_finite_results_become_failed_runs(tmp_path):
    study = Study(
        env="FrozenLake-v1",
        variants={"b": {"terms": {"task": TASK}}, "a": {"terms": {"task": TASK}}},
        trainer="study_run_helpers:nan_trainer",
        seeds=3,
        budget=10,
        evaluation={"every": 10, "episodes": 1},
        true_metric="env_reward",
    )
    res = run_study(study, workers=1, out=tmp_path, progress=False)
    status = {(r.variant, r.seed): r.status for r in res.results}
    assert status == {(v, s): ("failed" if s == 1 else "finished") for v in "ab" for s in range(3)}
    failed = next(r for r in res.results if r.status == "failed")
    assert "curve[0] (step 10).true_metric = nan" in failed.error
    assert list(res.summary["variants"]) == ["b", "a"]  # the study's order, not sorted


@pytest.mark.slow
def test_ctrl_c_kills_the_runs_in_flight(tmp_path):
    study_file = tmp_path / "sleepy.toml"
    study_file.write_text(
        'seeds = 4\nbudget = 10\n[env]\nid = "FrozenLake-v1"\n'
        '[trainer]\nname = "study_run_helpers:sleepy_trainer"\n'
        "[evaluation]\nevery = 10\nepisodes = 1\n"
        '[variants.v]\nreward = { terms = { task = { type = "env_reward" } } }\n'
    )
    proc = validate_in_subprocess(study_file, tmp_path / "out", workers=2)
    try:
        time.sleep(8)  # the workers are spawned and sleeping in their first runs
        assert proc.poll() is None
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        assert time.monotonic() - t0 < 20  # it did not wait for the 60 s runs in flight
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130
