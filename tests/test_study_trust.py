"""Verdicts a user can trust (issue 10, study side): the success rule, exit codes, preflight, the
store's single writer, hashing without imports, red flags that say what they measured, and a named
error for every bad input."""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from rewardlab.cli import main
from rewardlab.errors import ConfigError, InvalidParameterError
from rewardlab.study import (
    EnvSpec,
    EvalSchedule,
    RunTask,
    Study,
    TrueMetric,
    VariantSpec,
    redflags,
    run_study,
)
from rewardlab.study.preflight import preflight_study, probe_info_keys, resolve_true_metric
from rewardlab.study.runner import study_success
from rewardlab.study.spec import LIMITS, load_study, module_source
from rewardlab.study.store import DB_NAME, LOCK_NAME, Store, StoreLock
from rewardlab.study.trainers.evaluate import evaluate_policy
from rewardlab.study.trainers.tabular import TabularQTrainer, eval_points
from rewardlab.study.trainers.tabular_engine import EvalArrays
from rewardlab.study.types import EpisodeRecord, RunResult

TASK = {"terms": {"task": {"type": "env_reward"}}}
FL4 = {"map_name": "4x4", "is_slippery": False}
DOWN, RIGHT = 1, 2

HELPERS = '''
import gymnasium as gym
import numpy as np


class SuccessEnv(gym.Env):
    """Two steps to the end; info["is_success"] is True when action 1 was taken twice."""

    observation_space = gym.spaces.Discrete(3)
    action_space = gym.spaces.Discrete(2)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t, self.ones = 0, 0
        return 0, {}

    def step(self, action):
        self.t += 1
        self.ones += int(action)
        done = self.t == 2
        return self.t, 0.0, done, False, {"is_success": done and self.ones == 2}


def make_success_env():
    return SuccessEnv()


def flaky(env_factory, reward, seed, budget, evaluate):
    if seed == 1:
        raise RuntimeError("boom in seed 1")
    evaluate(lambda obs: 0, budget)
'''


@pytest.fixture
def helpers(tmp_path, monkeypatch):
    (tmp_path / "trust_helpers.py").write_text(HELPERS)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return tmp_path


def study_toml(path: Path, body: str) -> Path:
    path.write_text(textwrap.dedent(body))
    return path


TINY = """
name = "tiny"
seeds = 2
budget = 400
[env]
id = "FrozenLake-v1"
kwargs = { map_name = "4x4", is_slippery = false }
[evaluation]
every = 200
episodes = 3
[variants.sparse]
reward = { terms = { task = { type = "env_reward" } } }
"""


def tiny(**kw) -> Study:
    args = dict(
        env={"id": "FrozenLake-v1", "kwargs": FL4},
        variants={"sparse": TASK},
        seeds=2,
        budget=400,
        evaluation={"every": 200, "episodes": 3},
        true_metric="env_reward",
    )
    args.update(kw)
    return Study(**args)


# -- 1. the success rule -------------------------------------------------------------------------
def test_default_success_on_frozenlake_is_the_registered_threshold_not_termination():
    spec = EnvSpec(id="FrozenLake-v1", kwargs=FL4)
    env = spec.make()
    metric = resolve_true_metric(TrueMetric("success"), spec, env)
    assert metric.threshold == gym.spec("FrozenLake-v1").reward_threshold == 0.7
    # a policy that walks into the first hole (down, right): terminated at once, success 0
    variant = VariantSpec("v", TASK)
    into_hole = lambda o: DOWN if int(o) == 0 else RIGHT  # noqa: E731  (0 -> 4 -> 5, a hole)
    point = evaluate_policy(spec, variant, into_hole, 5, 0, metric, 0, 0.9)
    assert point.episode_length == 2.0 and point.true_metric == 0.0
    # the old rule, "terminated", would have scored it 1.0; the unresolved metric refuses
    hole = EpisodeRecord(
        env_return=0.0, proxy_return=0.0, length=2, terminated=True, truncated=False
    )
    with pytest.raises(InvalidParameterError, match="never inferred"):
        TrueMetric("success")(hole)


def test_tabular_engine_success_is_the_threshold_not_termination():
    ev = EvalArrays(
        proxy=np.zeros((1, 4)),
        env=np.array([[0.0, 1.0, 0.0, 1.0]]),
        length=np.array([[2, 6, 9, 6]]),
        terminated=np.array([[True, True, False, True]]),  # a hole, a goal, a timeout, a goal
        truncated=np.array([[False, False, True, False]]),
        terms=np.zeros((1, 4, 0)),
    )
    (p,) = eval_points(ev, 10, TrueMetric("success", threshold=0.7), [()])
    assert p.true_metric == 0.5  # goals only; the terminated hole (episode 0) is a failure
    with pytest.raises(ConfigError, match="never inferred from termination"):
        eval_points(ev, 10, TrueMetric("success"), [()])


def test_an_info_key_the_env_never_sets_is_an_error_naming_the_keys_it_does_set():
    spec = EnvSpec(id="FrozenLake-v1", kwargs=FL4)
    with pytest.raises(ConfigError, match=r"never appears.*\['prob'\].*\[true_metric\]"):
        resolve_true_metric(TrueMetric("success", info_key="is_success"), spec, spec.make())


def test_no_signal_refuses_the_study_saying_which_true_metric_to_write():
    study = tiny(env="CliffWalking-v1", true_metric="success")
    with pytest.raises(ConfigError) as exc:
        preflight_study(study)
    msg = str(exc.value)
    assert "never inferred from termination" in msg and 'kind = "env_reward"' in msg
    assert "threshold = X" in msg and "reward_threshold" in msg


def test_a_reported_is_success_key_is_found_and_used(helpers):
    spec = EnvSpec(factory="trust_helpers:make_success_env")
    env = spec.make()
    assert probe_info_keys(env) == {"is_success"}
    metric = resolve_true_metric(TrueMetric("success"), spec, env)
    assert metric.info_key == "is_success"
    ones = evaluate_policy(spec, VariantSpec("v", TASK), lambda o: 1, 3, 0, metric, 0, 0.9)
    zeros = evaluate_policy(spec, VariantSpec("v", TASK), lambda o: 0, 3, 0, metric, 0, 0.9)
    assert (ones.true_metric, zeros.true_metric) == (1.0, 0.0)  # both terminate every time


def test_diagnose_random_success_uses_the_study_rule():
    study = tiny(true_metric="success", seeds=1)
    preflight_study(study)
    from rewardlab.study.runner import diagnose_variants

    d = diagnose_variants(study, episodes=200)["sparse"]
    ended = d["success"]["successes"]
    # random walks on FrozenLake 4x4 mostly fall into holes (terminated); few reach the goal
    assert 0 < ended < 40
    judge = study_success(study.true_metric)
    assert judge is not None and study_success(TrueMetric("env_reward")) is None


def test_examples_and_demo_specs_have_a_real_success_signal():
    root = Path(__file__).resolve().parents[1] / "examples"
    for name in ("demo_study.toml", "frozenlake_study.toml", "mountaincar_sb3_study.toml"):
        study = load_study(root / name)
        assert study.true_metric.resolved, name
    mc = load_study(root / "mountaincar_sb3_study.toml").true_metric
    assert mc.fn == "example_potentials:mountaincar_reached_flag"


# -- 2. exit codes and the last line --------------------------------------------------------------
def test_validate_exit_codes_0_3_2_and_the_last_line(helpers, capsys):
    ok = study_toml(helpers / "ok.toml", TINY + '[true_metric]\nkind = "env_reward"\n')
    assert main(["validate", str(ok), "--out", str(helpers / "ok"), "--workers", "1",
                 "--no-progress"]) == 0  # fmt: skip
    out = capsys.readouterr().err.strip().splitlines()
    assert out[-1] == "all 2 runs finished."
    tail = '[true_metric]\nkind = "env_reward"\n[trainer]\nname = "trust_helpers:flaky"\n'
    flaky = study_toml(helpers / "flaky.toml", TINY.replace('"tiny"', '"f"') + tail)
    assert main(["validate", str(flaky), "--out", str(helpers / "f"), "--workers", "1",
                 "--no-progress"]) == 3  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    first = "1 of 2 runs failed; first: variant 'sparse' seed 1: RuntimeError: boom"
    assert err[-1].startswith(first)
    bad = study_toml(helpers / "bad.toml", TINY + "verify = 1\n")
    # verify after a table is a key of that table: put it on top instead
    bad.write_text('verify = "no"\n' + TINY)
    assert main(["validate", str(bad), "--out", str(helpers / "b"), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "verify: expected true or false, got 'no'" in err[0]
    assert not (helpers / "b").exists()  # nothing was created


# -- 3. preflight --------------------------------------------------------------------------------
def tabular_tasks(hp=None, env=None, env_variants=None, metric=None):
    variant = VariantSpec("sparse", TASK)
    env = env or EnvSpec(id="FrozenLake-v1", kwargs=FL4)
    metric = metric or TrueMetric("env_reward")
    schedule, shifted = EvalSchedule(200, 3), env_variants or {}
    return [
        RunTask(variant, s, env, shifted, 400, schedule, metric, 0.9, "tabular_q", hp or {})
        for s in (0, 1)
    ]


@pytest.mark.parametrize(
    ("hp", "match"),
    [
        ({"learnin_rate": 0.1}, r"did you mean 'learning_rate'"),
        ({"learning_rate": "fast"}, r"trainer.learning_rate must be a finite number, got 'fast'"),
        ({"learning_rate": -1}, r"trainer.learning_rate must be in \(0, 1\], got -1"),
        ({"learning_rate": float("nan")}, r"learning_rate must be a finite number, got nan"),
        ({"epsilon_start": 5}, r"trainer.epsilon_start must be in \[0, 1\], got 5"),
        ({"train_log_windows": 0}, r"train_log_windows must be a positive int"),
        ({"engine": "gpu"}, r"trainer.engine must be one of"),
    ],
)
def test_tabular_preflight_refuses_bad_hyperparameters(hp, match):
    with pytest.raises(ConfigError, match=match):
        TabularQTrainer().preflight(tabular_tasks(hp))


def test_tabular_preflight_refuses_envs_it_cannot_train_on():
    with pytest.raises(ConfigError, match=r"CartPole-v1.*Discrete observation space"):
        TabularQTrainer().preflight(tabular_tasks(env=EnvSpec(id="CartPole-v1")))
    big = {"big": EnvSpec(id="FrozenLake-v1", kwargs={"map_name": "8x8"})}
    with pytest.raises(ConfigError, match=r"64 states.*16"):
        TabularQTrainer().preflight(tabular_tasks(env_variants=big))
    with pytest.raises(ConfigError, match=r"reads info\['prob'\]"):
        TabularQTrainer().preflight(tabular_tasks(metric=TrueMetric("success", info_key="prob")))
    TabularQTrainer().preflight(tabular_tasks({"learning_rate": 0.5}))  # a good one passes


def test_preflight_refuses_a_normalizer_for_tabular_before_any_work(tmp_path):
    study = tiny(variants={"norm": {"reward": TASK, "normalize": {"type": "return_scaling"}}})
    with pytest.raises(ConfigError, match=r"normalize.*cannot be used with the tabular engine"):
        run_study(study, out=tmp_path / "n", progress=False)
    assert not (tmp_path / "n").exists()


@pytest.mark.parametrize(
    ("hp", "match"),
    [
        ({"algo": "NOPE"}, r"algo must be one of \['PPO', 'DQN', 'SAC', 'A2C'\], got 'NOPE'"),
        ({"algo": "PPO", "learnin_rate": 1e-3}, r"not an argument of .*PPO.*'learning_rate'"),
        ({"algo": "DQN", "n_epochs": 3}, r"trainer.n_epochs is not an argument of .*DQN"),
        ({"learning_rate": "fast"}, r"learning_rate must be a finite number, got 'fast'"),
        ({"learning_rate": -1.0}, r"learning_rate must be > 0, got -1.0"),
        ({"batch_size": 0}, r"batch_size must be an int >= 1, got 0"),
        ({"algo": "SAC"}, r"SAC needs a Box"),
        ({"seed": 3}, r"trainer.seed is set by rewardlab"),
        ({"gamma": 0.5}, r"differs from the study's gamma"),
    ],
)  # fmt: skip
def test_sb3_preflight_refuses_bad_hyperparameters(hp, match):
    pytest.importorskip("stable_baselines3")
    from rewardlab.study.trainers.sb3 import SB3Trainer

    tasks = [RunTask(VariantSpec("v", TASK), 0, EnvSpec(id="CartPole-v1"), {}, 100,
                     EvalSchedule(100, 1), TrueMetric("env_reward"), 0.99, "sb3", hp)]  # fmt: skip
    with pytest.raises(ConfigError, match=match):
        SB3Trainer().preflight(tasks)


def test_absurd_sizes_are_refused_before_anything_is_allocated():
    t = time.perf_counter()
    with pytest.raises(ConfigError, match=r"seeds: 2000000000 seeds is more than the limit of 10"):
        tiny(seeds=2_000_000_000)
    with pytest.raises(ConfigError, match=r"budget: .* more than the limit"):
        tiny(budget=10**12)
    with pytest.raises(ConfigError, match=r"evaluation points per run"):
        tiny(budget=10**9, evaluation={"every": 1, "episodes": 1})
    with pytest.raises(ConfigError, match="expected ints in"):
        tiny(seeds=[0, 2**64])
    assert time.perf_counter() - t < 5.0  # refused, not allocated (generous: a shared machine)
    assert LIMITS["seeds"] == 10_000


@pytest.mark.parametrize(
    ("env", "match"),
    [
        ({"id": "FrozenLake-v1", "kwargs": {"map_name": "99x99"}}, r"env: cannot build .*'99x99'"),
        ({"id": "NoSuchEnv-v0"}, r"env: cannot build NoSuchEnv-v0: NameNotFound"),
        ({"id": "FrozenLake-v1", "kwargs": {"bogus": 1}}, r"env: cannot build .*TypeError"),
    ],
)
def test_bad_env_ids_and_kwargs_are_spec_errors_caught_in_preflight(tmp_path, env, match):
    with pytest.raises(ConfigError, match=match):
        run_study(tiny(env=env), out=tmp_path / "o", progress=False)
    assert not (tmp_path / "o").exists()


# -- 4. no store behind a study that failed before its first run ---------------------------------
def test_a_failed_study_leaves_no_store_and_the_fixed_spec_runs_on_the_same_out(helpers, capsys):
    out = helpers / "same"
    trainer = '[trainer]\nname = "tabular_q"\nepsilon_start = 5\n'
    bad = study_toml(helpers / "s.toml", TINY + trainer)
    assert main(["validate", str(bad), "--out", str(out), "--no-progress"]) == 2
    assert "epsilon_start must be in [0, 1], got 5" in capsys.readouterr().err
    assert not out.exists()
    out.mkdir()  # an existing directory stays, but holds no store
    assert main(["validate", str(bad), "--out", str(out), "--no-progress"]) == 2
    assert sorted(os.listdir(out)) == []
    good = study_toml(helpers / "s.toml", TINY + '[true_metric]\nkind = "env_reward"\n')
    assert main(["validate", str(good), "--out", str(out), "--workers", "1", "--no-progress"]) == 0


def test_a_failure_after_the_store_was_created_but_before_any_run_removes_it(tmp_path, monkeypatch):
    import rewardlab.study.runner as runner

    def broken(study):
        raise RuntimeError("verify crashed")

    monkeypatch.setattr(runner, "verify_variants", broken)
    with pytest.raises(RuntimeError, match="verify crashed"):
        run_study(tiny(), out=tmp_path / "o", progress=False)
    assert not (tmp_path / "o").exists()


# -- 5. one store, one writer --------------------------------------------------------------------
HOLDER = """
import sys, time
from rewardlab.study.store import StoreLock
lock = StoreLock.acquire(sys.argv[1])
print("locked", flush=True)
time.sleep(120)
"""


def test_a_live_holder_is_named_and_a_killed_one_is_taken_over(tmp_path):
    out = tmp_path / "o"
    child = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdout=subprocess.PIPE,
                             text=True, cwd=Path(__file__).resolve().parents[1])  # fmt: skip
    try:
        assert child.stdout is not None and child.stdout.readline().strip() == "locked"
        with pytest.raises(ConfigError, match=rf"held by pid {child.pid}\b"):
            StoreLock.acquire(out)
        t = time.perf_counter()
        with pytest.raises(ConfigError, match=rf"in use: {LOCK_NAME} is held by pid {child.pid}"):
            run_study(tiny(), out=out, progress=False)
        assert time.perf_counter() - t < 30  # refused at once, not after a wait
        assert not (out / DB_NAME).exists()
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
        assert (out / LOCK_NAME).read_text().strip() == str(child.pid)  # the stale lock file
        lock = StoreLock.acquire(out)  # taken over: the kernel dropped the dead holder's flock
        assert (out / LOCK_NAME).read_text().strip() == str(os.getpid())
        lock.release()
        assert not (out / LOCK_NAME).exists()
        res = run_study(tiny(), out=out, workers=1, progress=False)
        assert res.ran == 2
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()


# -- 6. hashing never imports ---------------------------------------------------------------------
def test_spec_hash_reads_module_sources_by_path_without_importing(tmp_path, monkeypatch):
    pkg = tmp_path / "sidefx_pkg"
    pkg.mkdir()
    marker = tmp_path / "imported.txt"
    (pkg / "__init__.py").write_text(f"open({str(marker)!r}, 'w').write('x')\n")
    (pkg / "sub.py").write_text("def train(*a, **k):\n    return None\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    study = tiny(trainer="sidefx_pkg.sub:train")
    h1 = study.spec_hash()
    assert not marker.exists() and "sidefx_pkg" not in sys.modules
    assert module_source("sidefx_pkg.sub") == pkg / "sub.py"
    (pkg / "sub.py").write_text("def train(*a, **k):\n    return 1\n")
    assert study.spec_hash() != h1  # the source is digested
    assert not marker.exists()


# -- 7. red flags say what they measured ---------------------------------------------------------
def test_a_clipped_reward_never_gets_bound_or_clip_it():
    div = {"detected": True, "effect": 0.8, "p_value": 1e-5}
    flat_true = np.full(20, 0.2)
    clipped = redflags.unbounded_returns("c", div, flat_true, [-1.0, 1.0])
    assert clipped.measured and not clipped.fired and "clipped to [-1, 1]" in clipped.detail
    assert redflags.unbounded_returns("u", div, flat_true).fired
    d = redflags.proxy_divergence("c", {"detected": True, "effect": 1.1, "p_value": 1e-4})
    assert d.fired and d.key == "proxy_divergence" and "clip" not in d.fix
    assert d.title != clipped.title and "clip" in redflags.FLAGS["unbounded_returns"][2]


def test_summary_reads_the_clip_of_each_variant():
    from rewardlab.study.summary import summarize
    from rewardlab.study.types import EvalPoint

    t = np.arange(40.0)

    def run(name, k):
        p = EvalPoint(step=100, true_metric=0.2, proxy_return=1.0, env_return=0.2,
                      episode_length=5.0, episodes=5)  # fmt: skip
        eps = [{"step": int(i), "proxy_return": float(0.1 * i + np.cos(i + k)),
                "env_return": 0.0, "length": 5, "term_returns": {}} for i in t]  # fmt: skip
        return RunResult(name, k, "finished", curve=[p], final={"train": p}, train_episodes=eps)

    spec = {"true_metric": "success", "variants": {"c": {"clip": [-1, 1]}, "u": {"clip": None}}}
    s = summarize({"c": [run("c", k) for k in range(3)], "u": [run("u", k) for k in range(3)]},
                  "c", spec=spec, versions={})  # fmt: skip
    flags = {v: {f["key"]: f for f in s["variants"][v]["red_flags"]} for v in ("c", "u")}
    assert not flags["c"]["unbounded_returns"]["fired"] and flags["u"]["unbounded_returns"]["fired"]
    assert "bounded by construction" in flags["c"]["unbounded_returns"]["detail"]


# -- 8. named errors -----------------------------------------------------------------------------
def test_out_that_is_a_file_or_under_a_file_is_a_named_error(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    for out in (f, f / "sub"):
        with pytest.raises(ConfigError, match="is a file"):
            run_study(tiny(), out=out, progress=False)
    study = study_toml(tmp_path / "s.toml", TINY + '[true_metric]\nkind = "env_reward"\n')
    assert main(["validate", str(study), "--out", str(f), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("rewardlab validate: error: --out")
    assert "afile" in err[0]


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_out_that_is_not_writable_is_a_named_error(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(ConfigError, match="not writable"):
            run_study(tiny(), out=ro / "x", progress=False)
    finally:
        ro.chmod(0o700)


def test_corrupt_and_foreign_stores_are_refused_and_left_untouched(tmp_path, capsys):
    study = study_toml(tmp_path / "s.toml", TINY + '[true_metric]\nkind = "env_reward"\n')
    corrupt = tmp_path / "corrupt"
    corrupt.mkdir()
    (corrupt / DB_NAME).write_bytes(b"\x00garbage, not a database" * 10)
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    with sqlite3.connect(foreign / DB_NAME) as conn:
        conn.execute("CREATE TABLE users (name TEXT)")
    truncated = tmp_path / "truncated"
    truncated.mkdir()
    run_study(tiny(), out=truncated, workers=1, progress=False)
    data = (truncated / DB_NAME).read_bytes()
    (truncated / DB_NAME).write_bytes(data[: len(data) // 3])
    for d, match in ((corrupt, "not a SQLite database"), (foreign, "without the table 'meta'"),
                     (truncated, "study store")):  # fmt: skip
        before = (d / DB_NAME).read_bytes()
        assert main(["report", str(d)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and match in err[0] and str(d) in err[0], err
        assert main(["validate", str(study), "--out", str(d), "--no-progress"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and match in err[0]
        assert (d / DB_NAME).read_bytes() == before


class _FullDisk:
    """A connection stand-in whose inserts into ``runs`` fail as SQLite does on a full disk."""

    def __init__(self, conn):
        self._conn = conn

    def execute(self, sql, *args):
        if sql.startswith("INSERT INTO runs"):
            raise sqlite3.OperationalError("database or disk is full")
        return self._conn.execute(sql, *args)

    def __getattr__(self, name):
        return getattr(self._conn, name)


def test_disk_full_while_recording_says_what_was_kept(tmp_path, monkeypatch):
    res = run_study(tiny(seeds=3), out=tmp_path, workers=1, progress=False)
    assert res.ran == 3
    store = Store.open(tmp_path)
    real = store._conn
    store._conn = _FullDisk(real)
    with pytest.raises(ConfigError) as exc:
        store.record([RunResult("sparse", 7, "failed", error="x")])
    msg = str(exc.value)
    assert "database or disk is full" in msg and "3 finished run(s) recorded before are kept" in msg
    assert "run(s) ('sparse', 7)" in msg and "resume" in msg
    store._conn = real
    assert len(store.finished_keys()) == 3 and store.count() == {"finished": 3}
    store.close()


def test_disk_full_during_a_study_is_one_named_line(tmp_path, monkeypatch, capsys):
    orig = Store.record

    def record(self, results):
        raise ConfigError(f"{self.path}: could not write run(s): database or disk is full. kept")

    monkeypatch.setattr(Store, "record", record)
    study = study_toml(tmp_path / "s.toml", TINY + '[true_metric]\nkind = "env_reward"\n')
    assert main(["validate", str(study), "--out", str(tmp_path / "o"), "--workers", "1",
                 "--no-progress"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("rewardlab validate: error: ") and "disk is full" in err[-1]
    monkeypatch.setattr(Store, "record", orig)


@pytest.mark.parametrize(
    ("top", "match"),
    [
        ('verify = "no"\n', "verify: expected true or false, got 'no'"),
        ("verify = 0\n", "verify: expected true or false, got 0"),
    ],
)
def test_ill_typed_booleans_are_refused(tmp_path, top, match):
    with pytest.raises(ConfigError, match=match):
        load_study(study_toml(tmp_path / "s.toml", top + TINY))
    text = TINY.replace("episodes = 3", 'episodes = 3\ndeterministic = "yes"')
    with pytest.raises(ConfigError, match=r"evaluation\.deterministic: expected true or false"):
        load_study(study_toml(tmp_path / "d.toml", text))


def test_cli_errors_print_their_prefix_once(capsys):
    assert main(["verify", "NoSuchEnv-v0", "--potential", "m:phi"]) == 2
    err = capsys.readouterr().err
    assert err.count("rewardlab verify:") == 1 and "error:" in err


# -- 9. nothing to do: no statistics, no plots ---------------------------------------------------
def test_a_finished_study_with_nothing_to_do_does_not_rebuild_its_report(tmp_path, monkeypatch):
    import rewardlab.study.runner as runner

    first = run_study(tiny(), out=tmp_path, workers=1, progress=False)
    report = tmp_path / "report.html"
    stamp = report.stat().st_mtime_ns

    def refuse(store):
        raise AssertionError("summary recomputed with nothing to do")

    monkeypatch.setattr(runner, "summary_from_store", refuse)
    again = run_study(tiny(), out=tmp_path, workers=1, progress=False)
    assert again.ran == 0 and again.resumed and report.stat().st_mtime_ns == stamp
    assert again.summary == json.loads((tmp_path / "summary.json").read_text())
    assert again.summary["variants"].keys() == first.summary["variants"].keys()
    monkeypatch.undo()
    (tmp_path / "summary.json").unlink()  # the digest no longer matches what is on disk
    third = run_study(tiny(), out=tmp_path, workers=1, progress=False)
    assert (tmp_path / "summary.json").is_file() and third.ran == 0


def test_a_function_trainer_refuses_keys_its_signature_does_not_take():
    from rewardlab.study.trainers.base import FunctionTrainer

    def walker(env_factory, reward, seed, budget, evaluate, speed=1):
        evaluate(lambda obs: 0, budget)

    tasks = tabular_tasks({"sped": 2})
    with pytest.raises(ConfigError, match=r"cannot take the \[trainer\] keys \['sped'\]"):
        FunctionTrainer(walker, name="walker").preflight(tasks)
    FunctionTrainer(walker, name="walker").preflight(tabular_tasks({"speed": 2}))
