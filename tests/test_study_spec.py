"""Study specs (TOML and Python) and the SQLite store."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import pytest

import rewardlab as rl
from rewardlab.study import EvalSchedule, RunResult, Study, TrueMetric, load_study
from rewardlab.study.store import Store
from rewardlab.study.types import EvalPoint

STUDY = """
name = "tiny"
seeds = 3
budget = 500
baseline = "sparse"

[env]
id = "FrozenLake-v1"
kwargs = { map_name = "4x4", is_slippery = false }

[trainer]
name = "tabular_q"
learning_rate = 0.5

[evaluation]
every = 250
episodes = 10

[true_metric]
kind = "env_reward"

[variants.sparse]
reward = { terms = { task = { type = "env_reward" } } }

[variants.shaped]
reward = "shaped.toml"
clip = [-1.0, 1.0]

[env_variants.slippery]
id = "FrozenLake-v1"
kwargs = { map_name = "4x4", is_slippery = true }
"""

SHAPED = """
[terms.task]
type = "env_reward"
[terms.distance]
type = "potential_shaping"
gamma = 0.99
potential = "tiny_potentials:phi"
"""

POTENTIALS = """
import numpy as np

def phi(obs):
    s = np.asarray(obs)
    return -(np.abs(s // 4 - 3) + np.abs(s % 4 - 3)).astype(float)
"""


@pytest.fixture
def study_dir(tmp_path):
    (tmp_path / "study.toml").write_text(STUDY)
    (tmp_path / "shaped.toml").write_text(SHAPED)
    (tmp_path / "tiny_potentials.py").write_text(POTENTIALS)
    return tmp_path


def test_load_study_from_toml(study_dir):
    study = load_study(study_dir / "study.toml")
    assert study.name == "tiny" and study.seeds == (0, 1, 2) and study.budget == 500
    assert [v.name for v in study.variants] == ["sparse", "shaped"]
    assert study.variant("shaped").clip == (-1.0, 1.0)
    assert study.hyperparams == {"learning_rate": 0.5}
    assert study.schedule == EvalSchedule(every=250, episodes=10)
    assert study.true_metric == TrueMetric("env_reward")
    assert set(study.env_variants) == {"slippery"}
    reward = study.variant("shaped").build_reward()
    assert reward.names == ["task", "distance"]
    tasks = study.tasks()
    assert [(t.variant.name, t.seed) for t in tasks] == [
        ("sparse", 0),
        ("sparse", 1),
        ("sparse", 2),
        ("shaped", 0),
        ("shaped", 1),
        ("shaped", 2),
    ]
    assert study.spec_hash() == load_study(study_dir / "study.toml").spec_hash()


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (("seeds = 3", "seeds = 0"), r"study.toml: seeds: expected a positive count"),
        (("seeds = 3", "seeds = [1, 1]"), r"seeds: duplicate seeds"),
        (("budget = 500", "budget = -5"), r"budget: expected a positive number"),
        (('baseline = "sparse"', 'baseline = "dense"'), r"baseline: 'dense' is not a variant"),
        (("every = 250", "every = 0"), r"evaluation: EvalSchedule: every must be a positive int"),
        (('kind = "env_reward"', 'kind = "reward"'), r"true_metric: TrueMetric: kind must be"),
        (
            (
                'id = "FrozenLake-v1"\nkwargs = { map_name = "4x4", is_slippery = false }',
                'idd = "FrozenLake-v1"',
            ),
            r"env: unknown key\(s\) \['idd'\]",
        ),
        (
            ('reward = "shaped.toml"', 'reward = "missing.toml"'),
            r"variants.shaped: .*missing.toml: no such reward file",
        ),
        (
            ("clip = [-1.0, 1.0]", "clip = [1.0, -1.0]"),
            r"variants.shaped.clip: .*low must be < high",
        ),
        (
            ("clip = [-1.0, 1.0]", 'clip = "abc"'),
            r"study.toml: variants.shaped.clip: expected a pair \(low, high\), got 'abc'",
        ),
        (
            ('name = "tiny"', 'name = "tiny"\nbugdet = 3'),
            r"unknown top-level key\(s\) \['bugdet'\]",
        ),
    ],
)
def test_bad_study_files_name_the_key_path(study_dir, edit, match):
    path = study_dir / "study.toml"
    text = path.read_text()
    assert edit[0] in text
    path.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(rl.errors.ConfigError, match=match) as info:
        load_study(path)
    key_path = match.split(":")[0].split(" ")[-1].replace("\\", "")
    assert str(info.value).count(f"{key_path}:") <= 1, "the key path is named once"


def point(step, metric):
    return EvalPoint(
        step=step,
        true_metric=metric,
        proxy_return=2 * metric,
        env_return=metric,
        episode_length=10.0,
        episodes=5,
        term_returns={"task": metric},
    )


def test_store_records_atomically_and_refuses_duplicates(tmp_path):
    study = Study(
        env="FrozenLake-v1",
        variants={"a": {"terms": {"t": {"type": "env_reward"}}}},
        seeds=2,
        budget=100,
    )
    store, resumed = Store.open_or_create(tmp_path, study.to_dict(), study.spec_hash(), {})
    assert not resumed
    r0 = RunResult(
        "a",
        0,
        "finished",
        curve=[point(50, 0.1), point(100, 0.5)],
        final={"train": point(100, 0.5)},
        wall_time=1.5,
    )
    store.record([r0, RunResult("a", 1, "failed", error="Traceback ... boom")])
    assert store.finished_keys() == {("a", 0)}
    assert store.count() == {"finished": 1, "failed": 1}
    with pytest.raises(sqlite3.IntegrityError):
        store.record([r0])  # a finished run cannot be recorded twice
    assert store.count() == {"finished": 1, "failed": 1}  # and the failed write left nothing
    store.record([RunResult("a", 1, "finished", final={"train": point(100, 0.7)})])  # retry
    assert store.count() == {"finished": 2}
    assert store.results()[0].to_dict() == r0.to_dict()
    rows = store._conn.execute(
        "SELECT variant, seed, env_variant, true_metric FROM evaluations ORDER BY seed"
    ).fetchall()
    assert rows == [("a", 0, "train", 0.5), ("a", 1, "train", 0.7)]
    store.close()
    store, resumed = Store.open_or_create(tmp_path, study.to_dict(), study.spec_hash(), {})
    assert resumed and len(store.results()) == 2
    store.close()
    other = Study(
        env="FrozenLake-v1",
        variants={"a": {"terms": {"t": {"type": "env_reward"}}}},
        seeds=3,
        budget=100,
    )
    with pytest.raises(rl.errors.ConfigError, match=r"different study.*--force-new"):
        Store.open_or_create(tmp_path, other.to_dict(), other.spec_hash(), {})
    store, resumed = Store.open_or_create(
        tmp_path, other.to_dict(), other.spec_hash(), {}, force_new=True
    )
    assert not resumed and store.results() == []
    assert json.loads(store.meta("spec"))["seeds"] == [0, 1, 2]
    store.close()


def test_store_open_missing_dir_explains(tmp_path):
    with pytest.raises(rl.errors.ConfigError, match="no study store here"):
        Store.open(tmp_path)


def test_python_study_accepts_reward_objects():
    reward = rl.Reward({"task": rl.terms.EnvReward()})
    study = Study(
        env="CartPole-v1",
        variants={"r": reward, "clipped": {"reward": reward, "clip": [0.0, 1.0]}},
        trainer="sb3",
        seeds=[3, 5],
        budget=64,
    )
    assert study.seeds == (3, 5) and study.variant("clipped").clip == (0.0, 1.0)
    assert study.variant("r").build_reward() is reward
    assert "EnvReward" in json.dumps(study.to_dict())
    with pytest.raises(rl.errors.ConfigError, match="reserved"):
        Study(env="CartPole-v1", variants={"r": reward}, env_variants={"train": "CartPole-v1"})


EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.parametrize(
    "name", ["demo_study.toml", "frozenlake_study.toml", "mountaincar_sb3_study.toml"]
)
def test_example_studies_load(name):
    study = load_study(EXAMPLES / name)
    assert len(study.variants) >= 2 and study.baseline == study.variants[0].name
    for v in study.variants:
        v.build_reward()


def test_demo_toml_is_the_builtin_demo():
    from rewardlab.study.demo import demo_study

    toml = load_study(EXAMPLES / "demo_study.toml").to_dict()
    builtin = demo_study().to_dict()
    assert toml == builtin


def test_spec_hash_follows_the_content_of_files_and_modules(study_dir):
    # a module name of its own: "tiny_potentials" may already be imported from another test's dir
    (study_dir / "hash_potentials.py").write_text(POTENTIALS)
    shaped = study_dir / "shaped.toml"
    shaped.write_text(SHAPED.replace("tiny_potentials:phi", "hash_potentials:phi"))
    path = study_dir / "study.toml"
    h0 = load_study(path).spec_hash()
    assert load_study(path).spec_hash() == h0
    shaped.write_text(shaped.read_text().replace("gamma = 0.99", "gamma = 0.99\n"))
    h1 = load_study(path).spec_hash()
    assert h1 != h0  # the reward file's text changed
    pots = study_dir / "hash_potentials.py"
    pots.write_text(pots.read_text().replace("-(np.abs", "-2 * (np.abs"))
    assert load_study(path).spec_hash() != h1  # the potential's source changed


def test_spec_hash_follows_reward_objects():
    import numpy as np

    def study(fill):
        reward = rl.Reward({"t": rl.terms.TableReward(np.full(16, fill))})
        return Study(env="FrozenLake-v1", variants={"a": reward}, seeds=1, budget=10)

    assert study(0.0).spec_hash() == study(0.0).spec_hash()
    assert study(0.0).spec_hash() != study(100.0).spec_hash()


def test_success_by_threshold_counts_the_goal_reached_on_the_last_allowed_step():
    from rewardlab.study.types import EpisodeRecord

    both = EpisodeRecord(
        env_return=1.0, proxy_return=1.0, length=6, terminated=True, truncated=True
    )
    timeout = EpisodeRecord(
        env_return=0.0, proxy_return=0.0, length=6, terminated=False, truncated=True
    )
    hole = EpisodeRecord(
        env_return=0.0, proxy_return=0.0, length=2, terminated=True, truncated=False
    )
    metric = TrueMetric("success", threshold=0.7)
    assert metric(both) == 1.0 and metric(timeout) == 0.0 and metric(hole) == 0.0
